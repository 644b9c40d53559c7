"""The roller bench of ``abgs tune``: one wheel of the configured car on a drum.

The drum holds the wheel-centre speed v constant (body speed, normal load and heading
held, so nothing but the wheel spin and its brake actuator moves).  The wheel, its tyre
(combined-slip Burckhardt at alpha = 0, i.e. Eq. 26) and the brake actuator (lag tau_b,
rate limit, saturation) are the plant's own equations
(:meth:`abgs_ros.model.vehicle.VehicleModel.derivative`), integrated with the plant's
own method and substeps, and the controller is sampled with the lockstep period h and a
zero-order hold, as in a run.  :mod:`.ultimate` runs the tuning experiments on it;
:mod:`.tuning` holds the linearised loop and the command.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from ..model.params import Config, ConfigError
from ..model.tyre import Surface
from ..model.vehicle import OMEGA, TORQUE, Road, VehicleModel


@dataclass(frozen=True)
class BenchPoint:
    """The operating point of the bench experiment."""

    surface: Surface
    wheel: int
    speed_mps: float
    slip: float
    normal_load_n: float
    slope: float  # dmu/dlambda at (slip, speed)
    equilibrium_torque_nm: float


def static_normal_load(config: Config, wheel: int) -> float:
    v = config.vehicle
    axle = v.cg_to_rear_axle_m if wheel < 2 else v.cg_to_front_axle_m
    return v.mass_kg * v.gravity_mps2 * axle / v.wheelbase_m / 2.0


def bench_point(
    config: Config,
    surface_name: str | None = None,
    speed_mps: float | None = None,
    slip: float | None = None,
    wheel: int | None = None,
) -> BenchPoint:
    """The bench's operating point; every argument left out comes from ``slip.tune_*``.
    ``slip`` 0 (the default) means the surface's peak slip lambda*(v)."""
    p = config.slip
    name = p.tune_surface if surface_name is None else surface_name
    if name not in config.surfaces:
        raise ConfigError(
            "--surface", f"unknown surface {name!r}; allowed: {', '.join(sorted(config.surfaces))}"
        )
    surface = Surface.from_params(config.surfaces[name])
    v = p.tune_speed_mps if speed_mps is None else float(speed_mps)
    if not v > 0.0:
        raise ConfigError("--speed", f"got {v!r}; allowed: a speed > 0 (m/s)")
    wheel = int(p.tune_wheel if wheel is None else wheel)
    if wheel not in range(4):
        raise ConfigError("--wheel", f"got {wheel!r}; allowed: 0 (FL), 1 (FR), 2 (RL) or 3 (RR)")
    lam = p.tune_slip if slip is None else float(slip)
    if lam == 0.0:
        lam = surface.peak(v)[0]
    if not 0.0 < lam < 1.0:
        raise ConfigError(
            "--slip", f"got {lam!r}; allowed: a slip in (0, 1), or 0 for the surface's peak"
        )
    fz = static_normal_load(config, wheel)
    d = 1e-6
    slope = (surface.mu(lam + d, v) - surface.mu(lam - d, v)) / (2.0 * d)
    torque = surface.mu(lam, v) * fz * config.vehicle.wheel_radius_m
    return BenchPoint(surface, wheel, v, lam, fz, slope, torque)


class RollerBench:
    """One wheel at constant centre speed, stepped once per control period."""

    def __init__(self, config: Config, point: BenchPoint):
        self.config = config
        self.point = point
        road = Road(point.surface, point.surface, None, 0.0, 0.0, 0.0)
        # the tyre without relaxation: the bench measures the slip loop that the sampled
        # model of tuning.py (LinearLoop) describes, whose force follows the slip at once;
        # the relaxation lag is the plant's, not the loop the tuning rules are for
        instant = dataclasses.replace(
            config.tyre, relaxation_length_x_m=0.0, relaxation_length_y_m=0.0
        )
        self.model = VehicleModel(dataclasses.replace(config, tyre=instant), road, "quasi_static")
        self.period_s = config.sim.control_period_s
        self.radius = config.vehicle.wheel_radius_m
        self.t_max = config.actuator.max_torque_nm
        y = self.model.initial_state(point.speed_mps)
        self.wheel = point.wheel
        y[OMEGA + self.wheel] = point.speed_mps * (1.0 - point.slip) / self.radius
        y[TORQUE + self.wheel] = point.equilibrium_torque_nm
        self.y = y
        self.substeps = self.model.substeps(y, self.period_s)
        self.heun = config.sim.integrator == "heun"

    @property
    def slip(self) -> float:
        v = self.point.speed_mps
        return (v - self.y[OMEGA + self.wheel] * self.radius) / v

    @property
    def torque(self) -> float:
        return self.y[TORQUE + self.wheel]

    def _rates(self, omega: float, torque: float, command: list[float]) -> tuple[float, float]:
        y = self.y
        y[OMEGA + self.wheel], y[TORQUE + self.wheel] = omega, torque
        d = self.model.derivative(y, command, 0.0)
        return d[OMEGA + self.wheel], d[TORQUE + self.wheel]

    def step(self, command_nm: float) -> None:
        """Hold ``command_nm`` for one control period (ZOH), integrating the wheel only."""
        command = [0.0] * 4
        command[self.wheel] = min(max(command_nm, 0.0), self.t_max)
        h = self.period_s / self.substeps
        w, t = self.y[OMEGA + self.wheel], self.y[TORQUE + self.wheel]
        for _ in range(self.substeps):
            k1 = self._rates(w, t, command)
            if self.heun:
                k2 = self._rates(w + h * k1[0], t + h * k1[1], command)
                w, t = w + 0.5 * h * (k1[0] + k2[0]), t + 0.5 * h * (k1[1] + k2[1])
            else:
                k2 = self._rates(w + 0.5 * h * k1[0], t + 0.5 * h * k1[1], command)
                k3 = self._rates(w + 0.5 * h * k2[0], t + 0.5 * h * k2[1], command)
                k4 = self._rates(w + h * k3[0], t + h * k3[1], command)
                w = w + h / 6.0 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
                t = t + h / 6.0 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
            w = max(w, 0.0)
        self.y[OMEGA + self.wheel], self.y[TORQUE + self.wheel] = w, t

    def run(
        self, law: Callable[[float], float], steps: int, start_offset_nm: float = 0.0
    ) -> list[float]:
        """Slip error e_k = lambda_0 - lambda_k of ``steps`` samples under ``law(e) -> T_cmd``;
        the actuator starts ``start_offset_nm`` above the equilibrium torque (the disturbance)."""
        self.y[TORQUE + self.wheel] += start_offset_nm
        errors = []
        for _ in range(steps):
            e = self.point.slip - self.slip
            errors.append(e)
            self.step(law(e))
        return errors
