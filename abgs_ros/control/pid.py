"""A discrete PID with a filtered derivative, conditional-integration anti-windup and
bumpless initialisation; the building block of the slip and steering controllers.

Parallel form, sampled with period h (the paper's Eq. in section 3, K_i = K_p / T_i,
K_d = K_p T_d)::

    u_k  = f_k + I_k + s (K_p e_k + K_d d_k)
    d_k  = (T_f d_(k-1) + e_k - e_(k-1)) / (T_f + h)       # backward-Euler low-pass of de/dt
    I_k+1 = I_k + s K_i h e_k      unless u_k is saturated and e_k pushes further out

``s`` is a gain-schedule factor (1 when unscheduled), ``f_k`` a feed-forward (0 when
there is none); ``gains`` passes scheduled (K_p, K_i, K_d) for one sample.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..jit import njit


@dataclass
class PID:
    kp: float
    ki: float
    kd: float
    derivative_filter_s: float
    period_s: float
    integral: float = 0.0
    derivative: float = 0.0
    last_error: float | None = None

    def __post_init__(self):
        # compile (or load) the kernel now rather than in the first control period
        pid_update(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 0.01, 0.001, -1.0, 1.0)

    def reset(
        self,
        output: float,
        error: float = 0.0,
        scale: float = 1.0,
        feedforward: float = 0.0,
        gains: tuple[float, float, float] | None = None,
    ) -> None:
        """Start so that the next output equals ``output`` (bumpless transfer)."""
        kp = self.kp if gains is None else gains[0]
        self.derivative = 0.0
        self.last_error = error
        self.integral = output - feedforward - scale * kp * error

    def update(
        self,
        error: float,
        lower: float,
        upper: float,
        scale: float = 1.0,
        feedforward: float = 0.0,
        gains: tuple[float, float, float] | None = None,
        integral_limits: tuple[float, float] | None = None,
    ) -> float:
        """One sample: returns the output clipped to [lower, upper].  The integral stays in
        ``integral_limits`` (default: [lower, upper] less the feed-forward)."""
        kp, ki, kd = (self.kp, self.ki, self.kd) if gains is None else gains
        previous = error if self.last_error is None else self.last_error
        if integral_limits is None:
            lo, hi = lower - feedforward, upper - feedforward
        else:
            lo, hi = integral_limits
        output, self.integral, self.derivative = pid_update(
            self.integral,
            self.derivative,
            previous,
            error,
            lower,
            upper,
            scale,
            feedforward,
            kp,
            ki,
            kd,
            self.derivative_filter_s,
            self.period_s,
            lo,
            hi,
        )
        self.last_error = error
        return output

    def track(self, sent: float, computed: float) -> None:
        """Back-calculation: the output actually sent was ``sent`` instead of ``computed``
        (a limit the PID does not know of, e.g. a rate limit); move the integral so the
        next output continues from what was sent."""
        self.integral += sent - computed


@njit(cache=True)
def pid_update(
    integral,
    derivative,
    previous_error,
    error,
    lower,
    upper,
    scale,
    feedforward,
    kp,
    ki,
    kd,
    filter_s,
    period_s,
    integral_low,
    integral_high,
):
    """One sample of the PID above: (output, integral, derivative) after it."""
    derivative = (filter_s * derivative + (error - previous_error)) / (filter_s + period_s)
    unclipped = feedforward + integral + scale * (kp * error + kd * derivative)
    output = min(max(unclipped, lower), upper)
    pushes_out = (unclipped > upper and error > 0.0) or (unclipped < lower and error < 0.0)
    if not pushes_out:
        integral += scale * ki * period_s * error
    # the integral alone never holds the output outside its range
    if integral_high >= integral_low:
        integral = min(max(integral, integral_low), integral_high)
    return output, integral, derivative
