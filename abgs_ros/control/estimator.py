"""What the slip controller knows about the road, estimated from the measured response.

Only the controller's own inputs are used: wheel speeds, the vehicle twist, the
brake request and its own torque commands, with the parameters of the car
(mass, geometry, wheel inertia) and of its brake actuator that config/ holds.

1. Applied torque: the command history run through the actuator's model (first-order
   lag tau_b, rate limit dT_max, saturation; exact piecewise solution over each
   period), giving the mean torque T_bar over the last period.
2. Normal load: the static share plus the load transfer of the measured a_x and
   a_y (from the twist, through a first-order lag), as the chassis does it
   (docs/model.md section 5); computed in :mod:`.slip_kernel` with the rest of the period.
3. Tyre force from the wheel's spin balance (docs/model.md section 4) over the last period,
   F_x = (T_bar + I_w (omega_k - omega_(k-1)) / h) / r_w, and the longitudinal force
   coefficient F_x / F_z at the period's mean slip and wheel speed.
4. The surface: an exponentially weighted least-squares fit of the combined-slip
   Burckhardt curve (Eq. 26 at the resultant slip s = hypot(s_x, s_y), docs/model.md
   section 3) to those samples.  For fixed C2 and C4 it is linear in (C1, C3)::

       F_x / F_z = [C1 (1 - e^(-C2 s)) - C3 s] e^(-C4 s v) s_x / s

   so each C2 of a logarithmic grid has a 2x2 normal-equation solve (C3 >= 0), and
   the C2 of least residual wins, refined by a parabola through the residuals of its
   neighbours.  The sums are updated every period and the solve runs every
   ``estimator_update_period_s``, compiled (:mod:`abgs_ros.jit`).  The peak lambda*(v)
   and mu_max(v) of the fitted curve are what the controller's slip target and
   feed-forward use.  A sample the current fit
   predicts badly (a surface change) restarts the fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..jit import hypot, njit
from ..model.actuator import actuator_step
from ..model.params import Config
from ..model.tyre import curve_mu, curve_peak


class ActuatorModel:
    """The brake actuator's model, run on the commands the controller sends."""

    def __init__(
        self, time_constant_s: float, rate_limit_nmps: float, max_torque_nm: float, period_s: float
    ):
        self.tau, self.rate, self.t_max = time_constant_s, rate_limit_nmps, max_torque_nm
        self.h = period_s
        self.torque = 0.0

    def step(self, command_nm: float) -> float:
        """Advance one period holding ``command_nm``; return the mean torque over it."""
        self.torque, mean = actuator_step(
            self.torque, command_nm, self.tau, self.rate, self.t_max, self.h
        )
        return mean


@dataclass(frozen=True)
class Curve:
    """A fitted Burckhardt curve (Eq. 26)."""

    c1: float
    c2: float
    c3: float
    c4: float

    def mu(self, slip: float, speed_mps: float) -> float:
        return curve_mu(self.c1, self.c2, self.c3, self.c4, slip, speed_mps)

    def peak(self, speed_mps: float, guess: float) -> tuple[float, float]:
        """(lambda*, mu_max) at ``speed_mps`` (:func:`curve_peak`)."""
        return curve_peak(self.c1, self.c2, self.c3, self.c4, speed_mps, guess)


class CurveFits:
    """Exponentially weighted least squares of Burckhardt's curve on a C2 grid, for the
    four wheels at once (one row per wheel).  The sums and the solve are compiled
    (:func:`_add_samples`, :func:`_solve_fits`): they run every control period."""

    def __init__(self, config: Config, wheels: int = 4, fitted: np.ndarray | None = None):
        """``fitted``: where to keep the fitted (C1, C2, C3, C4) rows, if not in an array of
        its own (the slip controller keeps them beside the given surface's)."""
        p = config.slip
        n = p.estimator_grid_points
        self.grid = np.exp(
            np.linspace(math.log(p.estimator_c2_min), math.log(p.estimator_c2_max), n)
        )
        self.log_step = (math.log(p.estimator_c2_max) - math.log(p.estimator_c2_min)) / (n - 1)
        self.c4 = p.estimator_speed_decay_spm
        self.decay = math.exp(-config.sim.control_period_s / p.estimator_memory_s)
        self.min_slip = p.estimator_min_slip
        self.reset_error = p.estimator_reset_error
        self.min_weight = p.estimator_min_samples
        # tone wheels (realistic sensing): the reset test runs on the residual low-passed
        # over estimator_reset_filter_s; the exact readings test each sample (decay 0)
        self.reset_decay = (
            math.exp(-config.sim.control_period_s / p.estimator_reset_filter_s)
            if config.sensing.realistic and p.estimator_reset_filter_s > 0.0
            else 0.0
        )
        self.wheels = wheels
        self.s11, self.s12, self.s1y = (np.zeros((wheels, n)) for _ in range(3))
        self.s22, self.s2y, self.syy, self.weight = (np.zeros(wheels) for _ in range(4))
        # C1, C2, C3, C4 per wheel
        self.fitted = np.zeros((wheels, 4)) if fitted is None else fitted
        self.has_fit = np.zeros(wheels, dtype=np.bool_)
        self.resets = np.zeros(wheels, dtype=np.int64)
        self.residual = np.zeros(wheels)  # the filtered prediction error of the reset test

    @property
    def curves(self) -> list[Curve | None]:
        """Each wheel's fitted curve, None until it has enough samples (or after a restart)."""
        return [
            Curve(*row) if ok else None
            for row, ok in zip(self.fitted.tolist(), self.has_fit, strict=True)
        ]

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The sums and fit state in the order the compiled kernels take them
        (:func:`_add_samples`, ``slip_kernel.learn``): s11, s12, s1y, s22, s2y, syy,
        weight, grid, fitted, has_fit, resets, residual."""
        return (
            self.s11,
            self.s12,
            self.s1y,
            self.s22,
            self.s2y,
            self.syy,
            self.weight,
            self.grid,
            self.fitted,
            self.has_fit,
            self.resets,
            self.residual,
        )

    def add(self, slips, lateral_slips, speeds, mus, usable) -> None:
        """One sample per wheel: longitudinal slip s_x, lateral slip s_y, wheel speed and the
        longitudinal force coefficient F_x / F_z = mu(s) s_x / s (combined slip).  Wheels
        not ``usable`` (or below ``estimator_min_slip``) add nothing; every memory ages.
        A sample that the wheel's current fit predicts worse than ``estimator_reset_error``
        restarts that wheel's fit (the road changed under it)."""
        sample = np.array((slips, lateral_slips, speeds, mus, usable), dtype=np.float64)
        _add_samples(  # arguments spelled out: mypy counts them against numba's stub
            self.s11,
            self.s12,
            self.s1y,
            self.s22,
            self.s2y,
            self.syy,
            self.weight,
            self.grid,
            self.fitted,
            self.has_fit,
            self.resets,
            self.residual,
            sample,
            self.c4,
            self.decay,
            self.min_slip,
            self.reset_error,
            self.min_weight,
            self.reset_decay,
        )

    def solve(self) -> list[Curve | None]:
        """Refit every wheel; a wheel's curve is None until enough samples have been seen."""
        _solve_fits(
            self.s11,
            self.s12,
            self.s1y,
            self.s22,
            self.s2y,
            self.syy,
            self.weight,
            self.grid,
            self.log_step,
            self.c4,
            self.min_weight,
            self.fitted,
            self.has_fit,
        )
        return self.curves


@njit(cache=True)
def _add_samples(
    s11,
    s12,
    s1y,
    s22,
    s2y,
    syy,
    weight,
    grid,
    fitted,
    has_fit,
    resets,
    residual,
    sample,
    c4,
    decay,
    min_slip,
    reset_error,
    min_weight,
    reset_decay,
):
    """S <- d S + x x^T per wheel, x = (1 - e^(-C2 s), -s) e^(-C4 s v) s_x / s on the C2 grid
    (zero for a wheel without a usable sample; usable < 0 leaves the wheel's fit as it
    is).  A wheel whose fit predicts the sample worse than ``reset_error`` starts again
    from nothing; with ``reset_decay`` > 0 the test is on the prediction error low-passed
    by it (residual_k = d r_(k-1) + (1 - d) e_k), so that a surface change (a lasting
    error) restarts the fit and sensor noise does not."""
    for i in range(s11.shape[0]):
        slip, lateral, speed = sample[0, i], sample[1, i], sample[2, i]
        mu, usable = sample[3, i], sample[4, i]
        if usable < 0.0:  # frozen: no sample, and the memory does not age either
            continue
        use = usable > 0.0 and slip >= min_slip and math.isfinite(mu)
        sc = 0.0
        e = 0.0
        if use:
            sx = min(slip, 1.0)
            s = hypot(sx, lateral)
            sc = min(s, 1.0)
            share = sx / s
            if has_fit[i] and weight[i] >= min_weight:
                predicted = curve_mu(
                    fitted[i, 0], fitted[i, 1], fitted[i, 2], fitted[i, 3], sc, speed
                )
                error = predicted * share - mu
                if reset_decay > 0.0:
                    residual[i] = reset_decay * residual[i] + (1.0 - reset_decay) * error
                    error = residual[i]
                if abs(error) > reset_error:
                    residual[i] = 0.0
                    s11[i, :] = 0.0
                    s12[i, :] = 0.0
                    s1y[i, :] = 0.0
                    s22[i] = s2y[i] = syy[i] = weight[i] = 0.0
                    has_fit[i] = False
                    resets[i] += 1
            e = math.exp(-c4 * sc * speed) * share
        weight[i] = weight[i] * decay + (1.0 if use else 0.0)
        s22[i] *= decay
        s2y[i] *= decay
        syy[i] *= decay
        if use:
            x2 = -sc * e
            s22[i] += x2 * x2
            s2y[i] += x2 * mu
            syy[i] += mu * mu
            for g in range(grid.shape[0]):
                x1 = -math.expm1(-sc * grid[g]) * e
                s11[i, g] = s11[i, g] * decay + x1 * x1
                s12[i, g] = s12[i, g] * decay + x1 * x2
                s1y[i, g] = s1y[i, g] * decay + x1 * mu
        else:
            for g in range(grid.shape[0]):
                s11[i, g] *= decay
                s12[i, g] *= decay
                s1y[i, g] *= decay


@njit(cache=True)
def _solve_fits(
    s11, s12, s1y, s22, s2y, syy, weight, grid, log_step, c4, min_weight, fitted, has_fit
):
    """Per wheel and C2 of the grid, the 2x2 normal equations in (C1, C3) with C3 >= 0;
    the C2 of least residual, refined by the vertex of a parabola through its neighbours'
    residuals.  Writes (C1, C2, C3, C4) and whether the wheel has a usable fit."""
    n = grid.shape[0]
    c1g, c3g, residual = np.empty(n), np.empty(n), np.empty(n)
    for i in range(s11.shape[0]):
        if weight[i] < min_weight:
            has_fit[i] = False
            continue
        a22, b2 = s22[i], s2y[i]
        best = 0
        for g in range(n):
            a11, a12, b1 = s11[i, g], s12[i, g], s1y[i, g]
            det = a11 * a22 - a12 * a12
            ok = det > 1e-12 * a11 * a22
            c1, c3 = 0.0, 0.0
            if ok:
                c1 = (b1 * a22 - a12 * b2) / det
                c3 = (a11 * b2 - a12 * b1) / det
            if c3 < 0.0 or not ok:  # C3 >= 0: refit C1 alone
                c1 = b1 / (a11 if a11 > 0.0 else 1.0)
                c3 = 0.0
            c1g[g], c3g[g] = c1, c3
            residual[g] = (
                syy[i]
                - 2.0 * (c1 * b1 + c3 * b2)
                + c1 * c1 * a11
                + 2.0 * c1 * c3 * a12
                + c3 * c3 * a22
            )
            if residual[g] < residual[best]:
                best = g
        k1, k3, c2 = c1g[best], c3g[best], grid[best]
        if 0 < best < n - 1:
            r0, r1, r2 = residual[best - 1], residual[best], residual[best + 1]
            den = r0 - 2.0 * r1 + r2
            if den > 0.0:
                x = 0.5 * (r0 - r2) / den  # the parabola's vertex, in grid steps (-0.5, 0.5)
                w0, w1, w2 = 0.5 * x * (x - 1.0), 1.0 - x * x, 0.5 * x * (x + 1.0)
                k1 = w0 * c1g[best - 1] + w1 * k1 + w2 * c1g[best + 1]
                k3 = max(w0 * c3g[best - 1] + w1 * k3 + w2 * c3g[best + 1], 0.0)
                c2 = math.exp(math.log(c2) + x * log_step)
        fitted[i, 0], fitted[i, 1], fitted[i, 2], fitted[i, 3] = k1, c2, k3, c4
        has_fit[i] = k1 > 0.0
