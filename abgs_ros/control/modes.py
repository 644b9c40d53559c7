"""The four controller modes of docs/model.md section 7.1."""

from __future__ import annotations

from dataclasses import dataclass

from ..model.params import MODES, ConfigError


@dataclass(frozen=True)
class Mode:
    """``none``: the driver's torque straight to the actuators; ``abs``: slip control;
    ``steer``: yaw-rate steering correction; ``integrated``: both, coordinated (AB-GS)."""

    name: str

    def __post_init__(self):
        if self.name not in MODES:
            raise ConfigError("mode", f"unknown mode {self.name!r}; allowed: {', '.join(MODES)}")

    @property
    def abs(self) -> bool:
        return self.name in ("abs", "integrated")

    @property
    def steer(self) -> bool:
        return self.name in ("steer", "integrated")

    @property
    def integrated(self) -> bool:
        return self.name == "integrated"
