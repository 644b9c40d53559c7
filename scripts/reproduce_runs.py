"""The paper's numbers, the runs that reproduce them, and what every part of
``scripts/reproduce.py`` shares: the :class:`Context` of one build (configuration, runs,
figure list), the :class:`Numbers` quoted in more than one place, and the formatting.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from abgs_ros.io import figures as F
from abgs_ros.io.report import run_from_series
from abgs_ros.model.params import MODES, Config, load_config
from abgs_ros.model.tyre import Surface

COMMAND = "python scripts/reproduce.py --out docs"

# The paper's section 4 and abstract, value by value (what it states, nothing derived).
PAPER_TEXT = {
    "fig8_distance_m": "135",
    "fig8_time_s": "10",
    "fig8_accel_mps2": "-3.2",
    "fig9_time_s": "2.4",
    "fig9_force_n": "12000",
    "fig9_decel_mps2": "7.85",
    "fig10_time_s": "4.6",
    "fig10_force_n": "8000",
    "fig10_decel_mps2": "3.92",
    "fig11_vel_settle_s": "2.0",
    "fig11_vel_overshoot": "1.68",
    "fig11_disp_settle_s": "1.6",
    "fig11_disp_overshoot": "0.29",
    "fig12_vel_settle_s": "0.2",
    "fig12_vel_overshoot": "6.27",
    "fig12_disp_settle_s": "0.06",
    "fig12_disp_overshoot": "0.24",
    "fig13_angle_rad": "-3.2",
    "fig13_time_s": "1.57",
    "table4_mu_dry": "0.8",
    "table4_mu_wet": "0.4",
}
PAPER = {k: float(v) for k, v in PAPER_TEXT.items()}

RUNS: tuple[tuple[str, str], ...] = (
    ("straight_dry", "none"),
    ("straight_dry", "abs"),
    ("straight_dry", "integrated"),
    ("straight_wet", "abs"),
    ("straight_dry_mu08", "abs"),
    ("straight_wet_mu04", "abs"),
    ("bump", "integrated"),
    *(("brake_in_turn_dry", m) for m in MODES),
    *(("split_mu", m) for m in MODES),
)

#: the paper assumes perfect sensors: its rows use ideal sensing; every run is repeated
#: with the default, realistic sensing for the last table
PAPER_SENSING = "ideal"
SENSING_MODELS = (PAPER_SENSING, "realistic")


def paper_config() -> Config:
    """The default configuration with the paper's ideal sensing."""
    return load_config(overrides={"sensing.model": PAPER_SENSING})


# a stop counts as "under control" when the body never slid sideways more than this
CONTROL_SIDESLIP_DEG = 10.0


# ---------------------------------------------------------------------- runs
def _job(job):
    scenario, mode, sensing = job
    from abgs_ros.sim.engine import run_inprocess
    from abgs_ros.sim.metrics import compute_metrics

    config = load_config(overrides={"sensing.model": sensing})
    result = run_inprocess(config, scenario, mode)
    metrics = compute_metrics(
        config, scenario, mode, "inprocess", result.series, result.wall_time_s
    )
    metrics["fallbacks"] = result.fallbacks
    metrics["messages"] = {}
    return scenario, mode, sensing, metrics, result.series.rows


def run_all(
    runs: Sequence[tuple[str, str]], jobs: int, keep: Path | None = None, say=print
) -> dict:
    """{sensing: {(scenario, mode): (metrics, TimeSeries)}} for every sensing model of
    SENSING_MODELS; in ``jobs`` processes."""
    from abgs_ros.sim.timeseries import TimeSeries

    out: dict = {sensing: {} for sensing in SENSING_MODELS}
    work = [(sc, mode, sensing) for sensing in SENSING_MODELS for sc, mode in runs]
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(_job, work))
    else:
        results = [_job(r) for r in work]
    for scenario, mode, sensing, metrics, rows in results:
        series = TimeSeries()
        series.rows = rows
        out[sensing][(scenario, mode)] = (metrics, series)
        if keep is not None:
            d = keep / f"{scenario}-{mode}-{sensing}"
            d.mkdir(parents=True, exist_ok=True)
            (d / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
            series.write_csv(d / "timeseries.csv")
    say(f"  {len(results)} runs done")
    return out


@dataclass
class Context:
    """One build: the configuration, the runs, where the figures go and which were drawn."""

    config: Config
    results: dict  # the paper's sensing (ideal)
    figdir: Path
    say: Callable[[str], Any] = print
    figures: list[tuple[str, str, str]] = field(default_factory=list)  # file, heading, caption
    realistic: dict = field(default_factory=dict)  # the same runs with realistic sensing

    def metrics(self, sc: str, mode: str) -> dict:
        return self.results[(sc, mode)][0]

    def run(self, sc: str, mode: str, label: str | None = None, colour: str | None = None):
        """The run of (sc, mode) as :mod:`abgs_ros.io.figures` draws it."""
        metrics, series = self.results[(sc, mode)]
        run = run_from_series(series, metrics, self.config, label or f"{sc} / {mode}")
        run.colour = colour
        return run

    def put(self, fig, name: str, caption: str, heading: str | None = None) -> None:
        """Save ``fig`` as figures/NAME.png and list it for the document's Figures section."""
        F.save(fig, self.figdir / f"{name}.png")
        self.figures.append((f"figures/{name}.png", heading or caption.split(":")[0], caption))
        self.say(f"  wrote {self.figdir / name}.png")

    def surface(self, name: str) -> Surface:
        return Surface.from_params(self.config.surfaces[name])


# -------------------------------------------------------------------- limits
def locked_stop(surface: Surface, v0: float, g: float) -> tuple[float, float]:
    """(distance, time) with all four wheels locked from the first instant: mu(1, v)."""
    v = np.linspace(0.0, v0, 20001)
    mu = np.array([surface.mu(1.0, float(x)) for x in v])
    decel = g * mu
    return float(np.trapezoid(v / decel, v)), float(np.trapezoid(1.0 / decel, v))


@dataclass
class Numbers:
    """The runs the figures show and the limits, which the table and the text both quote."""

    ctx: Context
    none: Any  # straight_dry / none (Fig. 8)
    dry_runs: list  # straight_dry, straight_dry_mu08 / abs (Fig. 9)
    wet_runs: list  # straight_wet, straight_wet_mu04 / abs (Fig. 10)
    bump: Any  # bump / integrated (Fig. 11, 12)
    steer_split: Any  # split_mu / integrated (Fig. 13)
    steer_turn: Any  # brake_in_turn_dry / integrated (Fig. 13)

    def __post_init__(self):
        c = self.ctx
        self.config = c.config
        self.g = c.config.vehicle.gravity_mps2
        self.mass = c.config.vehicle.mass_kg
        self.ratio = c.config.vehicle.steering_ratio
        self.dry, self.wet = c.surface("asphalt_dry"), c.surface("asphalt_wet")
        self.dry08, self.wet04 = c.surface("asphalt_dry_mu08"), c.surface("asphalt_wet_mu04")
        self.v0 = c.config.scenario("straight_dry").initial_speed_mps
        self.V0 = f"{self.v0:g}"
        self.lock_d, self.lock_t = locked_stop(self.dry, self.v0, self.g)
        self.lock_wet_d, self.lock_wet_t = locked_stop(self.wet, self.v0, self.g)
        self.m8 = self.none.metrics
        self.acc8 = -self.m8["mean_decel_mps2"]
        self.md9, self.md9b = self.dry_runs[0].metrics, self.dry_runs[1].metrics
        self.md10, self.md10b = self.wet_runs[0].metrics, self.wet_runs[1].metrics
        self.t9_implied = self.v0 / PAPER["fig9_decel_mps2"]
        self.t10_implied = self.v0 / PAPER["fig10_decel_mps2"]
        self.a9_from_force = PAPER["fig9_force_n"] / self.mass
        self.a10_from_force = PAPER["fig10_force_n"] / self.mass
        self.wet_peak0 = self.wet.peak(0.0)[1]
        self.dry_peak0, self.dry_peak25 = self.dry.peak(0.0)[1], self.dry.peak(self.v0)[1]
        self.road13 = PAPER["fig13_angle_rad"] / self.ratio
        self.c_split, self.t_split = F.steering_peak(self.steer_split)


# --------------------------------------------------------------- formatting
def f(v, d=2):
    return "-" if v is None else f"{v:.{d}f}"


def pct(a, b):
    return 100.0 * (a - b) / b


def near(ours, paper, tol=0.1):
    """'agrees' when within ``tol`` (relative) of the paper's value, else 'differs'."""
    return "agrees" if abs(ours - paper) <= tol * abs(paper) else "differs"
