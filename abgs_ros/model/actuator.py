"""The brake actuator (docs/model.md section 6) solved exactly over a period of held command.

The plant integrates the actuator's ODE with the rest of its state (:mod:`.kernel`);
this closed form is what the slip controller's model of its own actuator runs on the
commands it sends, and what the oracle's fastest torque rise is
(:mod:`abgs_ros.sim.oracle`).
"""

from __future__ import annotations

import math

from ..jit import njit


@njit(cache=True)
def actuator_step(torque, command_nm, tau, rate, t_max, h):
    """(torque after h, mean torque over h) of T' = clip((c - T) / tau, -dT_max, dT_max) holding
    the command c (saturated to [0, T_b]): a rate-limited ramp until the gap is below
    dT_max tau, then the exponential of the lag."""
    c = min(max(command_nm, 0.0), t_max)
    t0 = torque
    gap = c - t0
    knee = rate * tau  # below this gap the lag, not the rate limit, sets the speed
    area, rest = 0.0, h
    if abs(gap) > knee:
        sign = 1.0 if gap > 0.0 else -1.0
        t1 = (abs(gap) - knee) / rate
        if t1 >= h:
            return t0 + sign * rate * h, t0 + sign * rate * h / 2.0
        area = (t0 + sign * rate * t1 / 2.0) * t1
        t0, rest = t0 + sign * rate * t1, h - t1
    decay = math.exp(-rest / tau)
    area += c * rest + (t0 - c) * tau * (1.0 - decay)
    return c + (t0 - c) * decay, area / h
