"""Ziegler-Nichols closed-loop and Astrom-Hagglund relay tuning of the wheel-slip loop:
the ``abgs tune`` command, the linearised loop it checks the experiments against, and the
tuning rules that turn the ultimate point into PID gains.

The experiment is a roller bench, one wheel of the configured car on a drum at constant
wheel-centre speed (:mod:`.roller_bench`); :mod:`.ultimate` runs the ``zn`` and ``relay``
experiments on it.  Their names are importable from here too.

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

The two experiments (:mod:`.ultimate`) find the ultimate point on the bench: ``zn``
raises a P-only gain until the oscillation no longer decays, ``relay`` measures the
limit cycle of a relay with amplitude d about the equilibrium torque.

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
from dataclasses import dataclass
from pathlib import Path

from ..exit_status import BAD_INPUT, FAILED
from ..jit import njit
from ..model.params import Config, load_config, parse_override

# the bench and the experiments, re-exported: ``tuning.relay`` etc. are the public names
from .roller_bench import BenchPoint, RollerBench, bench_point, static_normal_load
from .ultimate import Ultimate, growth_rate, relay, ziegler_nichols

__all__ = [
    "RULES",
    "BenchPoint",
    "LinearLoop",
    "RollerBench",
    "Ultimate",
    "analytic_ultimate",
    "bench_point",
    "build_parser",
    "growth_rate",
    "loop_discrete",
    "loop_ultimate",
    "main",
    "parameter_file_text",
    "relay",
    "static_normal_load",
    "table3",
    "ziegler_nichols",
]


# ----------------------------------------------------------- linear loop
# The compiled functions below stay in this file: jit.KERNEL_SOURCES names it, so that an
# edit here invalidates numba's cache of slip_kernel.py, which calls loop_ultimate.
@dataclass(frozen=True)
class LinearLoop:
    """G(s) = b / ((s + a)(tau s + 1)) sampled with ZOH at period h."""

    b: float
    a: float
    tau: float
    h: float

    @classmethod
    def at(cls, config: Config, point: BenchPoint) -> LinearLoop:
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


# ---------------------------------------------------------- gains
#: closed-loop tuning rules: (K_p / K_cr, T_i / P_cr, T_d / P_cr)
RULES = {
    "zn": (0.6, 0.5, 0.125),  # Ziegler-Nichols, paper Table 3
    "tyreus-luyben": (1.0 / 3.2, 2.2, 1.0 / 6.3),  # Tyreus & Luyben (1992): the robust variant
}


def table3(k_cr: float, p_cr: float, rule: str = "zn") -> dict[str, float]:
    """PID gains from the ultimate gain and period: Ziegler-Nichols closed-loop rule (paper
    Table 3) by default, or another rule of :data:`RULES`."""
    fp, fi, fd = RULES[rule]
    kp = fp * k_cr
    ti, td = fi * p_cr, fd * p_cr
    return {"kp_nm": kp, "ti_s": ti, "td_s": td, "ki_nmps": kp / ti, "kd_nms": kp * td}


def parameter_file_text(
    result: Ultimate,
    point: BenchPoint,
    gains: dict,
    analytic: tuple[float, float],
    loop_pole: float = 0.0,
    rule: str = "zn",
) -> str:
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    return (
        f"# abgs tune --method {result.method} --rule {rule} ({stamp}): "
        "wheel-slip PID from the ultimate gain\n"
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
        f"      gain_reference_pole_per_s: {_float(loop_pole)}\n"
    )


def _float(x: float) -> str:
    """Six significant digits, always written as a float (ROS 2 parameter files type by form)."""
    return repr(float(f"{x:.6g}"))


# --------------------------------------------------------------------- CLI
# main() stays here: cli.py runs ``abgs tune`` as this module, and it calls the experiments
# by this module's names (test_faults.py replaces them with tripwires)
def build_parser() -> argparse.ArgumentParser:
    from ..cliargs import Parser, number

    parser = Parser(
        prog="abgs tune",
        description=(
            "Find the ultimate gain and period of the wheel-slip loop on a roller bench (constant "
            "wheel-centre speed) and write Ziegler-Nichols PID gains (paper Table 3)."
        ),
    )
    parser.add_argument(
        "--method",
        choices=("zn", "relay"),
        default="zn",
        help="zn: P-only gain raised to sustained oscillation; relay: Astrom-Hagglund",
    )
    parser.add_argument(
        "--rule",
        choices=tuple(RULES),
        default="zn",
        help="gains from K_cr, P_cr: zn = paper Table 3 (default); "
        "tyreus-luyben = the robust rule config/controllers.yaml uses",
    )
    parser.add_argument("--surface", help="bench surface (default slip.tune_surface)")
    # the ranges of slip.tune_speed_mps, slip.tune_slip and slip.tune_wheel
    parser.add_argument(
        "--speed",
        type=number(0.0, 100.0, exclusive_minimum=True),
        help="wheel-centre speed, m/s (default slip.tune_speed_mps)",
    )
    parser.add_argument(
        "--slip",
        type=number(0.0, 0.99),
        help="operating slip (default slip.tune_slip; 0 = the peak)",
    )
    parser.add_argument(
        "--wheel",
        type=number(0, 3, kind=int),
        help="0 FL, 1 FR, 2 RL, 3 RR (default slip.tune_wheel)",
    )
    parser.add_argument(
        "--out", help="parameter file to write (default runs/tune-<method>-<surface>.yaml)"
    )
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter")
    parser.add_argument(
        "--params-file", action="append", metavar="FILE", help="parameter file over config/"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    from ..errors import BadInput, RunFailed
    from ..outputs import write_text_atomic

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--"]:  # `abgs tune -- --method relay`: the separator is not an argument
        argv = argv[1:]
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # the parser printed its one line (or --help); keep the status
        return exc.code if isinstance(exc.code, int) else BAD_INPUT
    try:
        config, point, out, analytic, result = _experiment(args)
    except (BadInput, RunFailed) as exc:  # Interrupted goes on to abgs's own report
        print(f"abgs: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except RuntimeError as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return FAILED
    gains = table3(result.k_cr, result.p_cr, args.rule)
    text = parameter_file_text(
        result, point, gains, analytic, LinearLoop.at(config, point).a, args.rule
    )
    try:
        write_text_atomic(out, text)
    except RunFailed as exc:
        print(f"abgs: error: {exc}", file=sys.stderr)
        return exc.exit_status
    _report(args, point, result, analytic, gains)
    print(f"wrote {out}")
    return 0


def _experiment(
    args: argparse.Namespace,
) -> tuple[Config, BenchPoint, Path, tuple[float, float], Ultimate]:
    """Configuration, bench point, output path, linearised and measured ultimate point;
    every input is checked before the trials, which take seconds."""
    from ..outputs import check_writable_file

    overrides = dict(parse_override(s) for s in (args.set or []))
    files = [Path(f) for f in args.params_file] if args.params_file else None
    config = load_config(files, overrides)
    point = bench_point(config, args.surface, args.speed, args.slip, args.wheel)
    default = Path("runs") / f"tune-{args.method}-{point.surface.name}.yaml"
    out = Path(args.out) if args.out else default
    check_writable_file(out)  # before the trials: a bad --out must not cost the bench run
    analytic = analytic_ultimate(config, point)
    result = ziegler_nichols(config, point) if args.method == "zn" else relay(config, point)
    return config, point, out, analytic, result


def _report(
    args: argparse.Namespace,
    point: BenchPoint,
    result: Ultimate,
    analytic: tuple[float, float],
    gains: dict,
) -> None:
    """The bench, both ultimate points and the gains, on stdout."""
    dev_k = result.k_cr / analytic[0] - 1.0
    dev_p = result.p_cr / analytic[1] - 1.0
    print(
        f"bench: {point.surface.name}, wheel {point.wheel}, v = {point.speed_mps:g} m/s, "
        f"slip {point.slip:.4f}, F_z = {point.normal_load_n:.1f} N, "
        f"dmu/dslip = {point.slope:.4g}"
    )
    trials = f"; {len(result.trials)} trials" if args.method == "zn" else ""
    print(
        f"{args.method}: K_cr = {result.k_cr:.6g} N m/unit slip, "
        f"P_cr = {result.p_cr * 1e3:.4g} ms" + (f" ({result.note})" if result.note else "") + trials
    )
    print(
        f"linearised loop: K_cr = {analytic[0]:.6g} N m/unit slip, "
        f"P_cr = {analytic[1] * 1e3:.4g} ms (experiment {dev_k:+.1%}, {dev_p:+.1%})"
    )
    rule = "Table 3" if args.rule == "zn" else args.rule
    print(
        f"{rule}: K_p = {gains['kp_nm']:.6g} N m, T_i = {gains['ti_s'] * 1e3:.4g} ms, "
        f"T_d = {gains['td_s'] * 1e3:.4g} ms -> K_i = {gains['ki_nmps']:.6g} N m/s, "
        f"K_d = {gains['kd_nms']:.6g} N m s (per unit slip, at {point.speed_mps:g} m/s)"
    )
    if args.rule == "zn":
        print(
            "note: Table 3 aims at quarter-amplitude decay of the linear loop; in the car "
            "the brake actuator's rate limit makes these gains limit-cycle "
            "(--rule tyreus-luyben gives the defaults)"
        )


if __name__ == "__main__":
    sys.exit(main())
