"""What the slip controller knows about the road, estimated from the measured response.

Only the controller's own inputs are used: wheel speeds, the vehicle twist, the
brake request and its own torque commands, with the parameters of the car
(mass, geometry, wheel inertia) and of its brake actuator that config/ holds.

1. Applied torque: the command history run through the actuator's model (first-order
   lag tau_b, rate limit dT_max, saturation; exact piecewise solution over each
   period), giving the mean torque T_bar over the last period.
2. Normal load: the static share plus the load transfer of the measured a_x and
   a_y (from the twist, through a first-order lag), as the chassis does it
   (MODEL.md section 5).
3. Tyre force from the wheel's spin balance (MODEL.md section 4) over the last period,
   F_x = (T_bar + I_w (omega_k - omega_(k-1)) / h) / r_w, and the longitudinal force
   coefficient F_x / F_z at the period's mean slip and wheel speed.
4. The surface: an exponentially weighted least-squares fit of the combined-slip
   Burckhardt curve (Eq. 26 at the resultant slip s = hypot(s_x, s_y), MODEL.md
   section 3) to those samples.  For fixed C2 and C4 it is linear in (C1, C3)::

       F_x / F_z = [C1 (1 - e^(-C2 s)) - C3 s] e^(-C4 s v) s_x / s

   so each C2 of a logarithmic grid has a 2x2 normal-equation solve (C3 >= 0), and
   the C2 of least residual wins, refined by a parabola through the residuals of its
   neighbours.  The peak lambda*(v) and mu_max(v) of the fitted curve are what the
   controller's slip target and feed-forward use.  A sample the current fit
   predicts badly (a surface change) restarts the fit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.params import Config


class ActuatorModel:
    """The brake actuator's model, run on the commands the controller sends."""

    def __init__(self, time_constant_s: float, rate_limit_nmps: float, max_torque_nm: float, period_s: float):
        self.tau, self.rate, self.t_max, self.h = time_constant_s, rate_limit_nmps, max_torque_nm, period_s
        self.torque = 0.0

    def step(self, command_nm: float) -> float:
        """Advance one period holding ``command_nm``; return the mean torque over it."""
        c = min(max(command_nm, 0.0), self.t_max)
        t0, tau, rate, h = self.torque, self.tau, self.rate, self.h
        gap = c - t0
        knee = rate * tau  # below this gap the lag, not the rate limit, sets the speed
        if abs(gap) > knee:
            sign = 1.0 if gap > 0.0 else -1.0
            t1 = (abs(gap) - knee) / rate
            if t1 >= h:
                self.torque = t0 + sign * rate * h
                return t0 + sign * rate * h / 2.0
            area = (t0 + sign * rate * t1 / 2.0) * t1
            t0, rest = t0 + sign * rate * t1, h - t1
        else:
            area, rest = 0.0, h
        decay = math.exp(-rest / tau)
        area += c * rest + (t0 - c) * tau * (1.0 - decay)
        self.torque = c + (t0 - c) * decay
        return area / h


class LoadEstimator:
    """F_z of FL, FR, RL, RR from the static loads and the measured accelerations."""

    def __init__(self, config: Config):
        v, p = config.vehicle, config.slip
        self.m, self.g, self.h = v.mass_kg, v.gravity_mps2, v.cg_height_m
        self.L, self.tw = v.wheelbase_m, v.track_width_m
        self.front = v.mass_kg * v.gravity_mps2 * v.cg_to_rear_axle_m / v.wheelbase_m
        self.rear = v.mass_kg * v.gravity_mps2 * v.cg_to_front_axle_m / v.wheelbase_m
        self.share = p.estimator_front_roll_share
        self.decay = math.exp(-config.sim.control_period_s / p.estimator_load_filter_s)
        self.period = config.sim.control_period_s
        self.ax = self.ay = 0.0
        self.previous: tuple[float, float, float] | None = None

    def update(self, vx: float, vy: float, yaw_rate: float) -> None:
        if self.previous is None:
            ax, ay = 0.0, vx * yaw_rate
            self.ay = ay
        else:
            vx0, vy0, _ = self.previous
            ax = (vx - vx0) / self.period - yaw_rate * vy
            ay = (vy - vy0) / self.period + yaw_rate * vx
        self.previous = (vx, vy, yaw_rate)
        self.ax = ax + (self.ax - ax) * self.decay
        self.ay = ay + (self.ay - ay) * self.decay

    def loads(self) -> list[float]:
        pitch = self.m * self.ax * self.h / self.L
        front, rear = self.front - pitch, self.rear + pitch
        lateral = self.m * self.ay * self.h / self.tw
        lf, lr = self.share * lateral, (1.0 - self.share) * lateral
        return [max(0.5 * front - lf, 1.0), max(0.5 * front + lf, 1.0),
                max(0.5 * rear - lr, 1.0), max(0.5 * rear + lr, 1.0)]


@dataclass(frozen=True)
class Curve:
    """A fitted Burckhardt curve (Eq. 26)."""

    c1: float
    c2: float
    c3: float
    c4: float

    def mu(self, slip: float, speed_mps: float) -> float:
        return (self.c1 * (1.0 - math.exp(-self.c2 * slip)) - self.c3 * slip) * math.exp(-self.c4 * slip * speed_mps)

    def peak(self, speed_mps: float, guess: float) -> tuple[float, float]:
        """(lambda*, mu_max) at ``speed_mps``: the root of dmu/ds in [0, 1] by Newton's method
        from ``guess``, kept inside a bisection bracket (dmu/ds > 0 left of the peak)."""
        k = self.c4 * speed_mps
        c1, c2, c3 = self.c1, self.c2, self.c3
        lo, hi = 0.0, 1.0
        s = min(max(guess, 1e-6), 1.0)
        for _ in range(60):
            e = math.exp(-c2 * s)
            p = c1 * (1.0 - e) - c3 * s
            dp = c1 * c2 * e - c3
            d1 = dp - k * p  # dmu/ds divided by exp(-k s)
            if d1 > 0.0:
                lo = s
            else:
                hi = s
            d2 = -c1 * c2 * c2 * e - 2.0 * k * dp + k * k * p
            step = d1 / d2 if d2 < 0.0 else 0.0
            new = s - step
            if not (lo < new < hi) or step == 0.0:
                new = 0.5 * (lo + hi)
            if abs(new - s) < 1e-12 or hi - lo < 1e-12:
                s = new
                break
            s = new
        return s, self.mu(s, speed_mps)


class CurveFits:
    """Exponentially weighted least squares of Burckhardt's curve on a C2 grid, for the
    four wheels at once (one row per wheel)."""

    def __init__(self, config: Config, wheels: int = 4):
        p = config.slip
        n = p.estimator_grid_points
        self.grid = np.exp(np.linspace(math.log(p.estimator_c2_min), math.log(p.estimator_c2_max), n))
        self.log_step = (math.log(p.estimator_c2_max) - math.log(p.estimator_c2_min)) / (n - 1)
        self.c4 = p.estimator_speed_decay_spm
        self.decay = math.exp(-config.sim.control_period_s / p.estimator_memory_s)
        self.min_slip = p.estimator_min_slip
        self.reset_error = p.estimator_reset_error
        self.min_weight = p.estimator_min_samples
        self.wheels = wheels
        self.s11, self.s12, self.s1y = (np.zeros((wheels, n)) for _ in range(3))
        self.s22, self.s2y, self.syy, self.weight = (np.zeros(wheels) for _ in range(4))
        self.curves: list[Curve | None] = [None] * wheels
        self.resets = [0] * wheels
        self.pending: list[tuple[list[float], list[float], list[float]]] = []

    def clear(self, i: int) -> None:
        for arr in (self.s11, self.s12, self.s1y, self.s22, self.s2y, self.syy, self.weight):
            arr[i] = 0.0
        for sample in self.pending:  # what this wheel saw before the change goes too
            for column in sample:
                column[i] = 0.0
        self.curves[i] = None
        self.resets[i] += 1

    def add(self, slips, lateral_slips, speeds, mus, usable) -> None:
        """One sample per wheel: longitudinal slip s_x, lateral slip s_y, wheel speed and the
        longitudinal force coefficient F_x / F_z = mu(s) s_x / s (combined slip).  Wheels
        not ``usable`` (or below ``estimator_min_slip``) add nothing; every memory ages."""
        n = self.wheels
        use = [bool(usable[i]) and slips[i] >= self.min_slip and math.isfinite(mus[i]) for i in range(n)]
        sc, e, mu = [0.0] * n, [0.0] * n, [0.0] * n
        for i in range(n):
            if not use[i]:
                continue
            sx = min(slips[i], 1.0)
            s = math.hypot(sx, lateral_slips[i])
            sc[i] = min(s, 1.0)
            share = sx / s
            curve = self.curves[i]
            if curve is not None and self.weight[i] >= self.min_weight:
                if abs(curve.mu(sc[i], speeds[i]) * share - mus[i]) > self.reset_error:
                    self.clear(i)  # the road changed under this wheel
            e[i] = math.exp(-self.c4 * sc[i] * speeds[i]) * share
            mu[i] = mus[i]
        self.pending.append((sc, e, mu))  # e = 0 where unused
        d = self.decay
        for i in range(n):
            self.weight[i] = self.weight[i] * d + (1.0 if use[i] else 0.0)

    def flush(self) -> None:
        """Fold the samples since the last solve into the weighted sums, all at once.

        The same exponentially weighted sums as one update per sample,
        S <- d S + x x^T, written as S <- d^m S + sum_k d^(m-1-k) x_k x_k^T over the m
        pending samples: numpy per solve instead of per control period."""
        if not self.pending:
            return
        m = len(self.pending)
        sc = np.array([p[0] for p in self.pending])  # (m, wheels)
        e = np.array([p[1] for p in self.pending])
        mu = np.array([p[2] for p in self.pending])
        self.pending.clear()
        w = self.decay ** np.arange(m - 1, -1, -1.0)  # newest sample weighs 1
        x2 = -sc * e
        x1 = -np.expm1(-sc[:, :, None] * self.grid) * e[:, :, None]  # (m, wheels, grid)
        wx1 = w[:, None, None] * x1
        age = self.decay ** m
        self.s11 = age * self.s11 + np.einsum("kwg,kwg->wg", wx1, x1)
        self.s12 = age * self.s12 + np.einsum("kwg,kw->wg", wx1, x2)
        self.s1y = age * self.s1y + np.einsum("kwg,kw->wg", wx1, mu)
        wx2 = w[:, None] * x2
        self.s22 = age * self.s22 + (wx2 * x2).sum(axis=0)
        self.s2y = age * self.s2y + (wx2 * mu).sum(axis=0)
        self.syy = age * self.syy + (w[:, None] * mu * mu).sum(axis=0)

    def solve(self) -> list[Curve | None]:
        """Refit every wheel; a wheel's curve is None until enough samples have been seen."""
        self.flush()
        a11, a12, b1 = self.s11, self.s12, self.s1y
        a22, b2 = self.s22[:, None], self.s2y[:, None]
        det = a11 * a22 - a12 * a12
        ok = det > 1e-12 * a11 * a22
        safe = np.where(ok, det, 1.0)
        c1 = np.where(ok, (b1 * a22 - a12 * b2) / safe, 0.0)
        c3 = np.where(ok, (a11 * b2 - a12 * b1) / safe, 0.0)
        bounded = (c3 < 0.0) | ~ok  # C3 >= 0: refit C1 alone
        c1 = np.where(bounded, b1 / np.where(a11 > 0.0, a11, 1.0), c1)
        c3 = np.where(bounded, 0.0, c3)
        residual = self.syy[:, None] - 2.0 * (c1 * b1 + c3 * b2) + c1 * c1 * a11 + 2.0 * c1 * c3 * a12 + c3 * c3 * a22
        best = np.argmin(residual, axis=1)
        last = len(self.grid) - 1
        for i in range(self.wheels):
            if self.weight[i] < self.min_weight:
                self.curves[i] = None
                continue
            j = int(best[i])
            k1, k3, c2 = float(c1[i, j]), float(c3[i, j]), float(self.grid[j])
            if 0 < j < last:
                r0, r1, r2 = float(residual[i, j - 1]), float(residual[i, j]), float(residual[i, j + 1])
                den = r0 - 2.0 * r1 + r2
                if den > 0.0:
                    x = 0.5 * (r0 - r2) / den  # the parabola's vertex, in grid steps (-0.5, 0.5)
                    w0, w1, w2 = 0.5 * x * (x - 1.0), 1.0 - x * x, 0.5 * x * (x + 1.0)
                    k1 = w0 * float(c1[i, j - 1]) + w1 * k1 + w2 * float(c1[i, j + 1])
                    k3 = max(w0 * float(c3[i, j - 1]) + w1 * k3 + w2 * float(c3[i, j + 1]), 0.0)
                    c2 = math.exp(math.log(c2) + x * self.log_step)
            self.curves[i] = Curve(k1, c2, k3, self.c4) if k1 > 0.0 else None
        return self.curves
