"""Ziegler-Nichols closed-loop and Astrom-Hagglund relay tuning of the wheel-slip loop.

The experiment is a roller bench: one wheel of the configured car on a drum that
holds the wheel-centre speed v constant (body speed, normal load and heading held,
so nothing but the wheel spin and its brake actuator moves).  The wheel, its tyre
(combined-slip Burckhardt at alpha = 0, i.e. Eq. 26) and the brake actuator (lag
tau_b, rate limit, saturation) are the plant's own equations
(:meth:`abgs_ros.model.vehicle.VehicleModel.derivative`), integrated with the
plant's own method and substeps, and the controller is sampled with the lockstep
period h and a zero-order hold, as in a run.

Around the operating slip lambda_0 the loop is (docs/model.md section 7.7)::

    lambda' = b (T - mu(lambda, v) F_z r_w),   b = r_w / (I_w v)
    T'      = (T_cmd - T) / tau_b
    T_cmd   = T_0 + K (lambda_ref - lambda)                      (P-only)

so, linearised, G(s) = b / ((s + a)(tau_b s + 1)) with a = b r_w F_z dmu/dlambda.
With the ZOH at period h its discrete form is second order,
G(z) = (n1 z + n0) / ((z - alpha)(z - beta)), alpha = e^(-a h), beta = e^(-h/tau_b),
and the closed loop z^2 + (K n1 - alpha - beta) z + (alpha beta + K n0) has a complex
pair on the unit circle when alpha beta + K n0 = 1: that is the ultimate gain
K_cr = (1 - alpha beta) / n0, and the pair's angle omega h with
cos(omega h) = (alpha + beta - K_cr n1) / 2 gives P_cr = 2 pi / omega
(:func:`analytic_ultimate`).

* ``zn``: P-only gain raised geometrically from a small value until the oscillation
  that a small torque disturbance starts no longer decays, then bisected on the
  measured growth rate; P_cr is the mean period at K_cr (zero crossings).
* ``relay``: T_cmd = T_0 +- d switched on the sign of the slip error (optional
  hysteresis eps); the limit cycle's period is P_cr and its amplitude a (the
  fundamental of the slip over whole cycles) gives K_cr = 4 d / (pi sqrt(a^2 - eps^2)).

Both experiments run at the lockstep period, so what they find is the sampled loop's
ultimate point (the ZOH's half-period delay and the actuator lag are what make it
finite).  With the plant's Heun integrator the bench's ZN figures sit about 2 % off the
ZOH loop (its phase error; with ``sim.integrator=rk4`` they agree to 0.1 %).  A sampled
relay can only switch on sample instants: its period comes in steps of 2 h and the
switching phase is uncertain by pi / N for N samples per half cycle.  At the friction
peak, where the ABS works and the bench runs by default, P_cr is close to 20 h and the
relay agrees with the linearised loop to about 1 %; well below the peak (slip 0.08 on
the dry curve, P_cr = 15.5 h) it overstates K_cr by tens of per cent.

Table 3: K_p = 0.6 K_cr, T_i = 0.5 P_cr, T_d = 0.125 P_cr, K_i = K_p / T_i, K_d = K_p T_d
(``--rule tyreus-luyben``: K_p = K_cr / 3.2, T_i = 2.2 P_cr, T_d = P_cr / 6.3), written as a
parameter file (``slip.kp_nm`` ... at ``slip.gain_reference_speed_mps`` = the
bench speed) that ``--params-file`` lays over config/.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..exit_status import BAD_INPUT, FAILED
from ..jit import njit
from ..model.params import Config, ConfigError, load_config, parse_override
from ..model.tyre import Surface
from ..model.vehicle import OMEGA, TORQUE, Road, VehicleModel


# ----------------------------------------------------------------- bench
@dataclass(frozen=True)
class BenchPoint:
    """The operating point of the bench experiment."""

    surface: Surface
    wheel: int
    speed_mps: float
    slip: float
    normal_load_n: float
    slope: float              # dmu/dlambda at (slip, speed)
    equilibrium_torque_nm: float


def static_normal_load(config: Config, wheel: int) -> float:
    v = config.vehicle
    axle = v.cg_to_rear_axle_m if wheel < 2 else v.cg_to_front_axle_m
    return v.mass_kg * v.gravity_mps2 * axle / v.wheelbase_m / 2.0


def bench_point(config: Config, surface_name: str | None = None, speed_mps: float | None = None,
                slip: float | None = None, wheel: int | None = None) -> BenchPoint:
    """The bench's operating point; every argument left out comes from ``slip.tune_*``.
    ``slip`` 0 (the default) means the surface's peak slip lambda*(v)."""
    p = config.slip
    name = p.tune_surface if surface_name is None else surface_name
    if name not in config.surfaces:
        raise ConfigError("--surface", f"unknown surface {name!r}; allowed: {', '.join(sorted(config.surfaces))}")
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
        raise ConfigError("--slip", f"got {lam!r}; allowed: a slip in (0, 1), or 0 for the surface's peak")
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
        self.model = VehicleModel(config, road, "quasi_static")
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

    def run(self, law: Callable[[float], float], steps: int, start_offset_nm: float = 0.0) -> list[float]:
        """Slip error e_k = lambda_0 - lambda_k of ``steps`` samples under ``law(e) -> T_cmd``;
        the actuator starts ``start_offset_nm`` above the equilibrium torque (the disturbance)."""
        self.y[TORQUE + self.wheel] += start_offset_nm
        errors = []
        for _ in range(steps):
            e = self.point.slip - self.slip
            errors.append(e)
            self.step(law(e))
        return errors


# ----------------------------------------------------------- linear loop
@dataclass(frozen=True)
class LinearLoop:
    """G(s) = b / ((s + a)(tau s + 1)) sampled with ZOH at period h."""

    b: float
    a: float
    tau: float
    h: float

    @classmethod
    def at(cls, config: Config, point: BenchPoint) -> "LinearLoop":
        v = config.vehicle
        b = v.wheel_radius_m / (v.wheel_inertia_kgm2 * point.speed_mps)
        a = b * v.wheel_radius_m * point.normal_load_n * point.slope
        return cls(b, a, config.actuator.time_constant_s, config.sim.control_period_s)

    def discrete(self) -> tuple[float, float, float, float]:
        """(n1, n0, alpha, beta) of G(z) = (n1 z + n0) / ((z - alpha)(z - beta))."""
        return loop_discrete(self.b, self.a, self.tau, self.h)

    def ultimate(self) -> tuple[float, float]:
        """(K_cr, P_cr) of the P-only loop: the smallest gain putting a closed-loop pole on
        the unit circle (complex pair, or z = -1 with period 2 h)."""
        k_cr, p_cr = loop_ultimate(self.b, self.a, self.tau, self.h)
        if not math.isfinite(k_cr):
            raise RuntimeError("the linearised slip loop has no finite ultimate gain")
        return k_cr, p_cr


@njit(cache=True)
def _phi(q, h):
    """(1 - e^(-q h)) / q, -> h as q -> 0."""
    return h if abs(q * h) < 1e-12 else -math.expm1(-q * h) / q


@njit(cache=True)
def loop_discrete(b, a, tau, h):
    """:meth:`LinearLoop.discrete`, compiled: the slip controller schedules its gains with it."""
    p = 1.0 / tau
    if abs(p - a) < 1e-6 * p:  # double pole: step off it (the partial fractions need p != a)
        a = p * (1.0 - 1e-6)
    alpha, beta = math.exp(-a * h), math.exp(-p * h)
    c = b / tau
    n1 = c / (p - a) * (_phi(a, h) - _phi(p, h))
    n0 = c / (p - a) * (_phi(p, h) * alpha - _phi(a, h) * beta)
    return n1, n0, alpha, beta


@njit(cache=True)
def loop_ultimate(b, a, tau, h):
    """:meth:`LinearLoop.ultimate`, compiled; (nan, nan) when there is no finite K_cr."""
    n1, n0, alpha, beta = loop_discrete(b, a, tau, h)
    best_k, best_p = math.inf, math.inf
    if n0 > 0.0:
        k = (1.0 - alpha * beta) / n0
        c = (alpha + beta - k * n1) / 2.0
        if k > 0.0 and abs(c) < 1.0:
            best_k, best_p = k, 2.0 * math.pi * h / math.acos(c)
    if n1 > n0:
        k = (1.0 + alpha) * (1.0 + beta) / (n1 - n0)
        if k > 0.0 and (k < best_k or (k == best_k and 2.0 * h < best_p)):
            best_k, best_p = k, 2.0 * h
    if not math.isfinite(best_k):
        return math.nan, math.nan
    return best_k, best_p


def analytic_ultimate(config: Config, point: BenchPoint) -> tuple[float, float]:
    return LinearLoop.at(config, point).ultimate()


# ------------------------------------------------------------ experiments
@dataclass
class Ultimate:
    method: str
    k_cr: float
    p_cr: float
    trials: list = field(default_factory=list)   # zn: (K, growth 1/s); relay: (d, a, P)
    note: str = ""


def _peaks(errors: list[float]) -> list[tuple[int, float]]:
    """(index, |e|) at each local extremum of e."""
    out = []
    for k in range(1, len(errors) - 1):
        a, b, c = errors[k - 1], errors[k], errors[k + 1]
        if (b > a and b >= c) or (b < a and b <= c):
            out.append((k, abs(b)))
    return out


def _crossings(errors: list[float], period_s: float) -> list[float]:
    """Times of the zero crossings of e (linear interpolation between samples)."""
    out = []
    for k in range(1, len(errors)):
        a, b = errors[k - 1], errors[k]
        if (a < 0.0 <= b) or (a > 0.0 >= b):
            out.append((k - 1 + a / (a - b)) * period_s)
    return out


def growth_rate(errors: list[float], period_s: float, settle: int) -> float:
    """Least-squares slope of ln |peak| over time (1/s), peaks after ``settle`` samples,
    stopping where the oscillation has grown 100-fold (the rate limit would bend it)."""
    peaks = [(k, a) for k, a in _peaks(errors) if k >= settle and a > 0.0]
    if len(peaks) < 4:
        return float("-inf")
    first = peaks[0][1]
    peaks = [pk for pk in peaks if pk[1] < 100.0 * first] or peaks[:4]
    if len(peaks) < 4:
        peaks = _peaks(errors)[:4]
    ts = [k * period_s for k, _ in peaks]
    ls = [math.log(a) for _, a in peaks]
    n = len(ts)
    mt, ml = sum(ts) / n, sum(ls) / n
    den = sum((t - mt) ** 2 for t in ts)
    return sum((t - mt) * (l - ml) for t, l in zip(ts, ls)) / den if den > 0 else 0.0


def ziegler_nichols(config: Config, point: BenchPoint) -> Ultimate:
    """Raise a P-only gain until the oscillation is sustained; K_cr, P_cr on the bench."""
    p = config.slip
    h = config.sim.control_period_s
    steps = int(round(p.tune_duration_s / h))
    settle = int(round(p.tune_settle_s / h))
    trials = []

    def growth(k: float) -> tuple[float, list[float]]:
        bench = RollerBench(config, point)
        t0 = point.equilibrium_torque_nm
        errors = bench.run(lambda e: t0 + k * e, steps, p.tune_disturbance_nm)
        g = growth_rate(errors, h, settle)
        trials.append((k, g))
        return g, errors

    k = p.tune_start_gain_nm
    g, _ = growth(k)
    low = high = None
    for _ in range(200):
        if g >= 0.0:
            high, g_high = k, g
            break
        low, g_low = k, g
        k *= p.tune_gain_factor
        g, _ = growth(k)
    if high is None:
        raise RuntimeError("no sustained oscillation up to the largest gain tried")
    if low is None:
        raise RuntimeError("the loop oscillates at the starting gain; lower slip.tune_start_gain_nm")
    while high / low - 1.0 > p.tune_tolerance:
        # secant on the growth rate, kept inside the bracket (bisection if it is not)
        k = low + (high - low) * (-g_low) / (g_high - g_low) if g_high > g_low else 0.5 * (low + high)
        if not (low < k < high) or min(k - low, high - k) < 0.05 * (high - low):
            k = 0.5 * (low + high)
        g, _ = growth(k)
        if g >= 0.0:
            high, g_high = k, g
        else:
            low, g_low = k, g
    k_cr = low + (high - low) * (-g_low) / (g_high - g_low) if g_high > g_low else 0.5 * (low + high)
    _, errors = growth(k_cr)
    crossings = [t for t in _crossings(errors, h) if t >= settle * h]
    if len(crossings) < 3:
        raise RuntimeError("too few oscillation cycles at K_cr; raise slip.tune_duration_s")
    p_cr = 2.0 * (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    return Ultimate("zn", k_cr, p_cr, trials)


def relay(config: Config, point: BenchPoint) -> Ultimate:
    """Astrom-Hagglund relay experiment on the bench; K_cr = 4 d / (pi a), P_cr = cycle period."""
    p = config.slip
    h = config.sim.control_period_s
    steps = int(round(p.tune_duration_s / h))
    settle = int(round(p.tune_settle_s / h))
    d, eps = p.tune_relay_amplitude_nm, p.tune_relay_hysteresis
    t0 = point.equilibrium_torque_nm
    state = {"u": 1.0}

    def law(e: float) -> float:
        if e > eps:
            state["u"] = 1.0
        elif e < -eps:
            state["u"] = -1.0
        return t0 + d * state["u"]

    bench = RollerBench(config, point)
    errors = bench.run(law, steps, 0.0)
    # whole cycles after the settling time, from upward zero crossings of the error
    ups = []
    for k in range(max(settle, 1), len(errors)):
        a, b = errors[k - 1], errors[k]
        if a < 0.0 <= b:
            ups.append(k - 1 + a / (a - b))
    if len(ups) < 3:
        raise RuntimeError("no relay limit cycle; raise slip.tune_duration_s")
    p_cr = (ups[-1] - ups[0]) / (len(ups) - 1) * h
    # fundamental of the slip over the whole cycles (DFT at the cycle frequency)
    first, last = int(math.ceil(ups[0])), int(math.floor(ups[-1]))
    w = 2.0 * math.pi / (p_cr / h)
    n = last - first
    mean = sum(errors[first:last]) / n
    cs = sum((errors[k] - mean) * math.cos(w * k) for k in range(first, last)) * 2.0 / n
    sn = sum((errors[k] - mean) * math.sin(w * k) for k in range(first, last)) * 2.0 / n
    amplitude = math.hypot(cs, sn)
    if amplitude <= eps:
        raise RuntimeError("relay limit cycle smaller than the hysteresis")
    k_cr = 4.0 * d / (math.pi * math.sqrt(amplitude * amplitude - eps * eps))
    peak = 0.5 * (max(errors[first:last]) - min(errors[first:last]))
    return Ultimate("relay", k_cr, p_cr, [(d, amplitude, p_cr)],
                    note=f"limit cycle: fundamental {amplitude:.3e}, peak {peak:.3e} (slip), {len(ups) - 1} cycles")


#: closed-loop tuning rules: (K_p / K_cr, T_i / P_cr, T_d / P_cr)
RULES = {
    "zn": (0.6, 0.5, 0.125),                   # Ziegler-Nichols, paper Table 3
    "tyreus-luyben": (1.0 / 3.2, 2.2, 1.0 / 6.3),  # Tyreus & Luyben (1992): the robust variant
}


def table3(k_cr: float, p_cr: float, rule: str = "zn") -> dict[str, float]:
    """PID gains from the ultimate gain and period: Ziegler-Nichols closed-loop rule (paper
    Table 3) by default, or another rule of :data:`RULES`."""
    fp, fi, fd = RULES[rule]
    kp = fp * k_cr
    ti, td = fi * p_cr, fd * p_cr
    return {"kp_nm": kp, "ti_s": ti, "td_s": td, "ki_nmps": kp / ti, "kd_nms": kp * td}


def parameter_file_text(result: Ultimate, point: BenchPoint, gains: dict, analytic: tuple[float, float],
                        loop_pole: float = 0.0, rule: str = "zn") -> str:
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    return (
        f"# abgs tune --method {result.method} --rule {rule} ({stamp}): wheel-slip PID from the ultimate gain\n"
        f"# bench: surface {point.surface.name}, wheel {point.wheel}, v = {point.speed_mps:g} m/s, "
        f"slip {point.slip:.4f}, F_z = {point.normal_load_n:.1f} N\n"
        f"# K_cr = {result.k_cr:.6g} N m per unit slip, P_cr = {result.p_cr * 1e3:.4g} ms "
        f"(linearised loop: {analytic[0]:.6g}, {analytic[1] * 1e3:.4g} ms)\n"
        f"# T_i = {gains['ti_s'] * 1e3:.4g} ms, T_d = {gains['td_s'] * 1e3:.4g} ms; "
        f"load with: abgs run ... --params-file THIS_FILE\n"
        "/**:\n  ros__parameters:\n    slip:\n"
        f"      kp_nm: {_float(gains['kp_nm'])}\n"
        f"      ki_nmps: {_float(gains['ki_nmps'])}\n"
        f"      kd_nms: {_float(gains['kd_nms'])}\n"
        f"      gain_reference_speed_mps: {_float(point.speed_mps)}\n"
        f"      gain_reference_pole_per_s: {_float(loop_pole)}\n")


def _float(x: float) -> str:
    """Six significant digits, always written as a float (ROS 2 parameter files type by form)."""
    return repr(float(f"{x:.6g}"))


# --------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    from ..cliargs import Parser, number

    parser = Parser(prog="abgs tune", description=(
        "Find the ultimate gain and period of the wheel-slip loop on a roller bench (constant "
        "wheel-centre speed) and write Ziegler-Nichols PID gains (paper Table 3)."))
    parser.add_argument("--method", choices=("zn", "relay"), default="zn",
                        help="zn: P-only gain raised to sustained oscillation; relay: Astrom-Hagglund")
    parser.add_argument("--rule", choices=tuple(RULES), default="zn",
                        help="gains from K_cr, P_cr: zn = paper Table 3 (default); tyreus-luyben = the robust "
                             "rule config/controllers.yaml uses")
    parser.add_argument("--surface", help="bench surface (default slip.tune_surface)")
    # the ranges of slip.tune_speed_mps, slip.tune_slip and slip.tune_wheel
    parser.add_argument("--speed", type=number(0.0, 100.0, exclusive_minimum=True),
                        help="wheel-centre speed, m/s (default slip.tune_speed_mps)")
    parser.add_argument("--slip", type=number(0.0, 0.99),
                        help="operating slip (default slip.tune_slip; 0 = the peak)")
    parser.add_argument("--wheel", type=number(0, 3, kind=int),
                        help="0 FL, 1 FR, 2 RL, 3 RR (default slip.tune_wheel)")
    parser.add_argument("--out", help="parameter file to write (default runs/tune-<method>-<surface>.yaml)")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter")
    parser.add_argument("--params-file", action="append", metavar="FILE", help="parameter file over config/")
    return parser


def main(argv: list[str] | None = None) -> int:
    from ..errors import BadInput, RunFailed
    from ..outputs import check_writable_file, write_text_atomic

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--"]:  # `abgs tune -- --method relay`: the separator is not an argument
        argv = argv[1:]
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # the parser printed its one line (or --help); keep the status
        return exc.code if isinstance(exc.code, int) else BAD_INPUT
    try:
        overrides = dict(parse_override(s) for s in (args.set or []))
        files = [Path(f) for f in args.params_file] if args.params_file else None
        config = load_config(files, overrides)
        point = bench_point(config, args.surface, args.speed, args.slip, args.wheel)
        default = Path("runs") / f"tune-{args.method}-{point.surface.name}.yaml"
        out = Path(args.out) if args.out else default
        check_writable_file(out)  # before the trials: a bad --out must not cost the bench run
        analytic = analytic_ultimate(config, point)
        result = ziegler_nichols(config, point) if args.method == "zn" else relay(config, point)
    except (BadInput, RunFailed) as exc:  # Interrupted goes on to abgs's own report
        print(f"abgs: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except RuntimeError as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return FAILED
    gains = table3(result.k_cr, result.p_cr, args.rule)
    text = parameter_file_text(result, point, gains, analytic, LinearLoop.at(config, point).a, args.rule)
    try:
        write_text_atomic(out, text)
    except RunFailed as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return exc.exit_status
    dev_k = result.k_cr / analytic[0] - 1.0
    dev_p = result.p_cr / analytic[1] - 1.0
    print(f"bench: {point.surface.name}, wheel {point.wheel}, v = {point.speed_mps:g} m/s, slip {point.slip:.4f}, "
          f"F_z = {point.normal_load_n:.1f} N, dmu/dslip = {point.slope:.4g}")
    trials = f"; {len(result.trials)} trials" if args.method == "zn" else ""
    print(f"{args.method}: K_cr = {result.k_cr:.6g} N m/unit slip, P_cr = {result.p_cr * 1e3:.4g} ms"
          + (f" ({result.note})" if result.note else "") + trials)
    print(f"linearised loop: K_cr = {analytic[0]:.6g} N m/unit slip, P_cr = {analytic[1] * 1e3:.4g} ms "
          f"(experiment {dev_k:+.1%}, {dev_p:+.1%})")
    rule = "Table 3" if args.rule == "zn" else args.rule
    print(f"{rule}: K_p = {gains['kp_nm']:.6g} N m, T_i = {gains['ti_s'] * 1e3:.4g} ms, "
          f"T_d = {gains['td_s'] * 1e3:.4g} ms -> K_i = {gains['ki_nmps']:.6g} N m/s, K_d = {gains['kd_nms']:.6g} N m s (per unit slip, at "
          f"{point.speed_mps:g} m/s)")
    if args.rule == "zn":
        print("note: Table 3 aims at quarter-amplitude decay of the linear loop; in the car the brake "
              "actuator's rate limit makes these gains limit-cycle (--rule tyreus-luyben gives the defaults)")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
