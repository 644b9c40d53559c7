"""The two experiments of ``abgs tune`` that find the slip loop's ultimate point on the
roller bench (:mod:`.roller_bench`): the ultimate gain K_cr and period P_cr.

* ``zn`` (:func:`ziegler_nichols`): P-only gain raised geometrically from a small value
  until the oscillation that a small torque disturbance starts no longer decays, then
  bisected on the measured growth rate; P_cr is the mean period at K_cr (zero crossings).
* ``relay`` (:func:`relay`): T_cmd = T_0 +- d switched on the sign of the slip error
  (optional hysteresis eps); the limit cycle's period is P_cr and its amplitude a (the
  fundamental of the slip over whole cycles) gives K_cr = 4 d / (pi sqrt(a^2 - eps^2)).

Both run at the lockstep period; :mod:`.tuning` explains how far they sit from the
linearised loop's ultimate point and why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..model.params import Config
from .roller_bench import BenchPoint, RollerBench


@dataclass
class Ultimate:
    method: str
    k_cr: float
    p_cr: float
    trials: list = field(default_factory=list)  # zn: (K, growth 1/s); relay: (d, a, P)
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
    return sum((t - mt) * (y - ml) for t, y in zip(ts, ls, strict=True)) / den if den > 0 else 0.0


def ziegler_nichols(config: Config, point: BenchPoint) -> Ultimate:
    """Raise a P-only gain until the oscillation is sustained; K_cr, P_cr on the bench."""
    p = config.slip
    h = config.sim.control_period_s
    steps = int(round(p.tune_duration_s / h))
    settle = int(round(p.tune_settle_s / h))
    trials: list = []

    def growth(k: float) -> tuple[float, list[float]]:
        bench = RollerBench(config, point)
        t0 = point.equilibrium_torque_nm
        errors = bench.run(lambda e: t0 + k * e, steps, p.tune_disturbance_nm)
        g = growth_rate(errors, h, settle)
        trials.append((k, g))
        return g, errors

    low, g_low, high, g_high = _bracket(growth, p.tune_start_gain_nm, p.tune_gain_factor)
    k_cr = _refine(growth, low, g_low, high, g_high, p.tune_tolerance)
    _, errors = growth(k_cr)
    crossings = [t for t in _crossings(errors, h) if t >= settle * h]
    if len(crossings) < 3:
        raise RuntimeError("too few oscillation cycles at K_cr; raise slip.tune_duration_s")
    p_cr = 2.0 * (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    return Ultimate("zn", k_cr, p_cr, trials)


def _bracket(growth, k: float, factor: float) -> tuple[float, float, float, float]:
    """(low, g_low, high, g_high): the last decaying and the first growing gain of the
    geometric series k, k factor, k factor^2, ..., and their growth rates."""
    g, _ = growth(k)
    low = high = None
    for _ in range(200):
        if g >= 0.0:
            high, g_high = k, g
            break
        low, g_low = k, g
        k *= factor
        g, _ = growth(k)
    if high is None:
        raise RuntimeError("no sustained oscillation up to the largest gain tried")
    if low is None:
        raise RuntimeError(
            "the loop oscillates at the starting gain; lower slip.tune_start_gain_nm"
        )
    return low, g_low, high, g_high


def _refine(
    growth, low: float, g_low: float, high: float, g_high: float, tolerance: float
) -> float:
    """K_cr: the bracket narrowed to ``tolerance`` (relative), then the growth rate's zero
    interpolated in it."""
    while high / low - 1.0 > tolerance:
        # secant on the growth rate, kept inside the bracket (bisection if it is not)
        k = _secant(low, g_low, high, g_high)
        if not (low < k < high) or min(k - low, high - k) < 0.05 * (high - low):
            k = 0.5 * (low + high)
        g, _ = growth(k)
        if g >= 0.0:
            high, g_high = k, g
        else:
            low, g_low = k, g
    return _secant(low, g_low, high, g_high)


def _secant(low: float, g_low: float, high: float, g_high: float) -> float:
    """Zero of the growth rate's chord over [low, high]; the midpoint if it does not rise."""
    if g_high > g_low:
        return low + (high - low) * (-g_low) / (g_high - g_low)
    return 0.5 * (low + high)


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
    return Ultimate(
        "relay",
        k_cr,
        p_cr,
        [(d, amplitude, p_cr)],
        note=f"limit cycle: fundamental {amplitude:.3e}, peak {peak:.3e} (slip), "
        f"{len(ups) - 1} cycles",
    )
