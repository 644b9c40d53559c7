"""A discrete PID with a filtered derivative, conditional-integration anti-windup and
bumpless initialisation; the building block of the slip and steering controllers.

Parallel form, sampled with period h (the paper's Eq. in section 3, K_i = K_p / T_i,
K_d = K_p T_d)::

    u_k  = I_k + s (K_p e_k + K_d d_k)
    d_k  = (T_f d_(k-1) + e_k - e_(k-1)) / (T_f + h)       # backward-Euler low-pass of de/dt
    I_k+1 = I_k + s K_i h e_k      unless u_k is saturated and e_k pushes further out

``s`` is a gain-schedule factor (1 when unscheduled).
"""
from __future__ import annotations

from dataclasses import dataclass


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

    def reset(self, output: float, error: float = 0.0, scale: float = 1.0) -> None:
        """Start so that the next output equals ``output`` (bumpless transfer)."""
        self.derivative = 0.0
        self.last_error = error
        self.integral = output - scale * self.kp * error

    def update(self, error: float, lower: float, upper: float, scale: float = 1.0) -> float:
        """One sample: returns the output clipped to [lower, upper]."""
        h = self.period_s
        previous = error if self.last_error is None else self.last_error
        tf = self.derivative_filter_s
        self.derivative = (tf * self.derivative + (error - previous)) / (tf + h)
        self.last_error = error
        unclipped = self.integral + scale * (self.kp * error + self.kd * self.derivative)
        output = min(max(unclipped, lower), upper)
        pushes_out = (unclipped > upper and error > 0.0) or (unclipped < lower and error < 0.0)
        if not pushes_out:
            self.integral += scale * self.ki * h * error
        # the integral alone never holds the output outside its range
        self.integral = min(max(self.integral, lower), upper) if upper >= lower else self.integral
        return output
