"""Wheel-speed processing of the ECU: the tone wheels' readings made into a speed the slip
loop can use (docs/model.md section 11).

A tone-wheel channel (model/sensors.py) reads the mean spin over the last tooth interval
and holds it until the next edge: at 25 m/s a 48-tooth wheel gives a reading every
1.5 ms, at 5 m/s every 7 ms, each one already half a tooth interval old.  Fed as it is to
the slip PID and the surface fit (which differentiates it), that staircase puts
hundreds of N m of noise on the command.  Real ECUs filter it; this is an alpha-beta
tracker (constant wheel acceleration between readings) per wheel, run every control
period h::

    predict:   omega^ += omega^' h
    on a new reading m (age a = h/2 + theta_t / (2 m), theta_t = 2 pi / N):
               e = m - (omega^ - omega^' a)
               omega^  += alpha e
               omega^' += beta e / T_r        (T_r: time since the reading before)

A reading of 0 (the channel's timeout: a locked wheel or below the speed floor) is taken
as it is.  The tracker runs only when tone wheels are fitted (``sensing.model:
realistic``): the ECU is calibrated for the sensors of its car, and with ideal sensing
the readings are the true spins, which need no filter.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..jit import njit
from ..model.params import Config
from .tuning import loop_discrete

# state rows, one column per wheel
LAST, OMEGA, DOT, SINCE, STARTED = 0, 1, 2, 3, 4
ROWS = 5


@njit(cache=True)
def track(state, measured, period_s, tooth_rad, alpha, beta, out):
    """One control period of the four trackers: ``measured`` in, the estimates into ``out``."""
    h = period_s
    for i in range(4):
        m = measured[i]
        if state[STARTED, i] == 0.0:
            state[LAST, i], state[OMEGA, i], state[DOT, i] = m, m, 0.0
            state[SINCE, i] = 0.0
            state[STARTED, i] = 1.0
            out[i] = m
            continue
        w = state[OMEGA, i] + state[DOT, i] * h
        state[SINCE, i] += h
        if m != state[LAST, i]:
            if m <= 0.0:
                w = 0.0
                state[DOT, i] = 0.0
            else:
                age = 0.5 * h + 0.5 * tooth_rad / m
                error = m - (w - state[DOT, i] * age)
                w += alpha * error
                state[DOT, i] += beta * error / max(state[SINCE, i], h)
            state[LAST, i] = m
            state[SINCE, i] = 0.0
        if w < 0.0:
            w = 0.0
        state[OMEGA, i] = w
        out[i] = w


class WheelSpeedFilter:
    """The four wheels' trackers; ``step`` is the identity when no tone wheels are fitted."""

    def __init__(self, config: Config):
        self.active = config.sensing.realistic
        self.period_s = config.sim.control_period_s
        self.tooth_rad = 2.0 * math.pi / config.sensing.tone_wheel_teeth
        self.alpha = config.slip.wheel_speed_filter_alpha
        self.beta = config.slip.wheel_speed_filter_beta
        self.state = np.zeros((ROWS, 4))
        #: the trackers' omega' (rad/s^2, a view of their state; zeros when inactive)
        self.acceleration = self.state[DOT]
        self._in = np.zeros(4)
        self._out = np.zeros(4)

    def step(self, wheel_speeds: Sequence[float]) -> Sequence[float]:
        if not self.active:
            return wheel_speeds
        m = self._in
        m[0], m[1], m[2], m[3] = wheel_speeds
        track(self.state, m, self.period_s, self.tooth_rad, self.alpha, self.beta, self._out)
        return self._out.tolist()


@njit(cache=True)
def _loop_phase(n1, n0, alpha, beta, theta, delay_samples):
    """Phase of G(z) e^(-j omega d) at z = e^(j theta), theta = omega h in (0, pi): each
    factor's imaginary part is positive there, so atan2 needs no unwrapping."""
    s, co = math.sin(theta), math.cos(theta)
    return (
        math.atan2(n1 * s, n1 * co + n0)
        - math.atan2(s, co - alpha)
        - math.atan2(s, co - beta)
        - theta * delay_samples
    )


@njit(cache=True)
def delayed_ultimate(b, a, tau, h, delay_s):
    """(K_cr, P_cr) of the sampled slip loop G(z) = (n1 z + n0) / ((z - alpha)(z - beta))
    (:func:`.tuning.loop_discrete` of b, a, tau_b, h) behind a measurement delay d: the
    phase crossover arg G(e^(j omega h)) - omega d = -pi, found by bisection on omega h
    in (0, pi) (the phase starts above -pi, at 0 or -pi/2, and ends below it for d > 0),
    and K_cr = 1 / |G| there, P_cr = 2 pi / omega.  (nan, nan) without a crossover."""
    n1, n0, alpha, beta = loop_discrete(b, a, tau, h)
    ds = delay_s / h
    lo, hi = 1e-6, math.pi
    if _loop_phase(n1, n0, alpha, beta, hi, ds) > -math.pi:
        return math.nan, math.nan
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _loop_phase(n1, n0, alpha, beta, mid, ds) > -math.pi:
            lo = mid
        else:
            hi = mid
    theta = 0.5 * (lo + hi)
    s, co = math.sin(theta), math.cos(theta)
    # products, not ** 2: CPython's float power goes through the C library's pow, which
    # can differ from x * x (what numba compiles x ** 2 to) in the last bit
    real, imag = n1 * co + n0, n1 * s
    da, db = co - alpha, co - beta
    gain = math.sqrt((real * real + imag * imag) / ((da * da + s * s) * (db * db + s * s)))
    return 1.0 / gain, 2.0 * math.pi * h / theta
