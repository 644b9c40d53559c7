"""The plant: planar four-wheel body, wheel spin, normal loads, suspension and brake actuator.

One implementation of the physics, used by the in-process engine and by the plant
node alike (so the two agree bit for bit).  Equations (MODEL.md sections 3-6):

Body, base_link axes (x forward, y left), Eq. 9 generalised to four wheels::

    m (v_x' - r v_y) = sum F_x,i          m (v_y' + r v_x) = sum F_y,i
    I_zz r'          = sum (x_i F_y,i - y_i F_x,i)      (Eq. 16 with I_yy -> I_zz)

Wheel spin (Eq. 22/24 with the inertia the paper leaves out)::

    I_w omega_i' = -F_x,i(wheel frame) r_w - T_b,i     while omega_i > 0

and a locked wheel (omega_i = 0) stays locked while the brake holds the tyre torque.

Normal loads, quasi-static (Eq. 25 with a_x in place of V_x)::

    F_zf = (m g l_r - m a_x h) / L,   F_zr = (m g l_f + m a_x h) / L

split left/right by the lateral transfer m a_y h / t_w.  a_x, a_y are passed through
a first-order lag (``suspension.load_transfer_filter_s``): the lag is a state, so the
loop a_x -> F_z -> a_x has no algebraic part and the ODE stays explicit.

Half-car (Eq. 18-20 replaced by the standard vertical half-car): sprung heave z and
pitch theta (positive nose down), unsprung z_uf, z_ur; the braking pitch moment
-m_s a_x h and the road profile z_r(x) drive it; axle loads are the static share plus
the tyre deflection force K_t (z_r - z_u).

Brake actuator (section 6): T' = clip((T_cmd - T) / tau_b, -dT_max, dT_max) with the
command saturated to [0, T_b].

The ODE is integrated with an explicit Runge-Kutta method, Heun's two-stage
(default) or the classical four-stage (``sim.integrator``), inputs held over the
control period; the substep is the smaller of ``sim.max_substep_s`` and
``sim.stiffness_step_factor`` over an upper bound of the fastest rolling wheel's
spin eigenvalue r_w^2 F_z k (C1 C2 - C3) / (I_w max(v_w, v_eps)): both methods are
stable for h |lambda| <= 2.  Halving the step moves the straight_dry stopping
distance by about 1e-6 (relative), see test/test_accuracy.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

from .params import Config, Scenario
from .tyre import Surface

WHEELS = ("FL", "FR", "RL", "RR")

# State layout (indices into the state list).
X, Y, PSI, VX, VY, R = range(6)
OMEGA = 6          # 6..9   wheel spin, rad/s
TORQUE = 10        # 10..13 applied brake torque, N m
AX_F, AY_F = 14, 15  # filtered accelerations feeding load transfer, m/s^2
Z, ZD, TH, THD, ZUF, ZUFD, ZUR, ZURD = range(16, 24)
STATE_SIZE = 24


@dataclass(frozen=True)
class Road:
    """What is under each wheel: surfaces left/right, an optional change at X, a step bump."""

    left: Surface
    right: Surface
    after: Surface | None
    change_x_m: float
    bump_height_m: float
    bump_position_m: float

    @classmethod
    def for_scenario(cls, config: Config, scenario: Scenario) -> "Road":
        def surface(name: str) -> Surface:
            return Surface.from_params(config.surfaces[name])

        after = surface(scenario.surface_after) if scenario.surface_after else None
        return cls(surface(scenario.surface_left), surface(scenario.surface_right), after,
                   scenario.surface_change_x_m, scenario.bump_height_m, scenario.bump_position_m)

    @cached_property
    def max_slope(self) -> float:
        """The steepest small-slip slope k (C1 C2 - C3) of any surface on this road."""
        return max(s.slope_at_zero() for s in (self.left, self.right, self.after) if s is not None)

    def surface_at(self, wheel: int, x_m: float) -> Surface:
        if self.after is not None and x_m >= self.change_x_m:
            return self.after
        return self.left if wheel % 2 == 0 else self.right

    def height_at(self, x_m: float) -> float:
        """z_r(x): a step of ``bump_height_m`` at ``bump_position_m`` (flat when 0)."""
        return self.bump_height_m if (self.bump_height_m != 0.0 and x_m >= self.bump_position_m) else 0.0


class VehicleModel:
    """The plant's equations: ``derivative(state, brake_command_nm, steer_rad)`` and ``advance``."""

    def __init__(self, config: Config, road: Road, suspension_model: str | None = None):
        v, t, s, a = config.vehicle, config.tyre, config.suspension, config.actuator
        self.config = config
        self.road = road
        self.half_car = (suspension_model or s.model) == "half_car"
        self.linear_lateral = t.lateral_model == "linear"
        self.positions = v.wheel_positions()
        self.m, self.g, self.h = v.mass_kg, v.gravity_mps2, v.cg_height_m
        self.lf, self.lr, self.L, self.tw = v.cg_to_front_axle_m, v.cg_to_rear_axle_m, v.wheelbase_m, v.track_width_m
        self.izz, self.iyy, self.iw, self.rw = v.yaw_inertia_kgm2, v.pitch_inertia_kgm2, v.wheel_inertia_kgm2, v.wheel_radius_m
        self.ms, self.muf, self.mur = v.sprung_mass_kg, v.unsprung_mass_front_kg, v.unsprung_mass_rear_kg
        self.drag, self.f_roll = v.drag_coefficient_ns2pm2, v.rolling_resistance
        self.k_y, self.v_eps = t.lateral_force_factor, t.min_slip_speed_mps
        self.c_af, self.c_ar = t.cornering_stiffness_front_npr, t.cornering_stiffness_rear_npr
        self.ksf, self.ksr, self.csf, self.csr = s.stiffness_front_npm, s.stiffness_rear_npm, s.damping_front_nspm, s.damping_rear_nspm
        self.ktf, self.ktr = s.tyre_stiffness_front_npm, s.tyre_stiffness_rear_npm
        self.tau_lt, self.roll_f = s.load_transfer_filter_s, s.front_roll_share
        self.tau_b, self.rate_b, self.t_max = a.time_constant_s, a.rate_limit_nmps, a.max_torque_nm
        self.static_front_n = self.m * self.g * self.lr / self.L
        self.static_rear_n = self.m * self.g * self.lf / self.L
        self.max_substep_s = config.sim.max_substep_s
        self.stiffness_factor = config.sim.stiffness_step_factor
        self.heun = config.sim.integrator == "heun"

    # ------------------------------------------------------------------ loads
    def normal_loads(self, y: Sequence[float]) -> tuple[float, float, float, float]:
        """F_z of FL, FR, RL, RR (N), never negative (a lifted wheel carries nothing)."""
        if self.half_car:
            xf = y[X] + self.lf * math.cos(y[PSI])
            xr = y[X] - self.lr * math.cos(y[PSI])
            front = self.static_front_n + self.ktf * (self.road.height_at(xf) - y[ZUF])
            rear = self.static_rear_n + self.ktr * (self.road.height_at(xr) - y[ZUR])
        else:
            pitch = self.m * y[AX_F] * self.h / self.L
            front = self.static_front_n - pitch
            rear = self.static_rear_n + pitch
        lateral = self.m * y[AY_F] * self.h / self.tw  # a_y > 0 (left turn) loads the right wheels
        lf = self.roll_f * lateral
        lr = (1.0 - self.roll_f) * lateral
        return (max(0.5 * front - lf, 0.0), max(0.5 * front + lf, 0.0),
                max(0.5 * rear - lr, 0.0), max(0.5 * rear + lr, 0.0))

    # ------------------------------------------------------------- derivative
    def derivative(self, y: Sequence[float], brake_command_nm: Sequence[float], steer_rad: float,
                   out_forces: list | None = None) -> list[float]:
        """dy/dt.  ``brake_command_nm`` is already saturated to [0, T_b]; ``steer_rad`` is the
        front road-wheel angle delta = delta_driver + delta_correction.  If ``out_forces`` is
        a list, the wheel-frame (F_x, F_y) and body (a_x, a_y) are appended to it."""
        psi, vx, vy, r = y[PSI], y[VX], y[VY], y[R]
        cos_psi, sin_psi = math.cos(psi), math.sin(psi)
        cos_d, sin_d = math.cos(steer_rad), math.sin(steer_rad)
        fz_all = self.normal_loads(y)
        rw, v_eps, k_y = self.rw, self.v_eps, self.k_y
        road = self.road
        x_car = y[X]
        exp, hypot = math.exp, math.hypot
        linear = self.linear_lateral
        inv_iw, tau_b, rate_b = 1.0 / self.iw, self.tau_b, self.rate_b
        dy = [0.0] * STATE_SIZE
        fx_sum = fy_sum = mz = 0.0
        for i in range(4):
            xi, yi = self.positions[i]
            u = vx - r * yi
            w = vy + r * xi
            if i < 2:
                vwx = u * cos_d + w * sin_d
                vwy = w * cos_d - u * sin_d
            else:
                vwx, vwy = u, w
            omega = y[OMEGA + i]
            if omega < 0.0:
                omega = 0.0
            sf = road.surface_at(i, x_car + xi * cos_psi - yi * sin_psi)
            fz = fz_all[i]
            v_w = hypot(vwx, vwy)
            denominator = v_w if v_w > v_eps else v_eps
            s_x = (vwx - omega * rw) / denominator
            if linear:
                s_abs = s_x if s_x >= 0.0 else -s_x
                if s_abs > 1.0:
                    s_abs = 1.0
                mu = sf.scale * (sf.c1 * (1.0 - exp(-sf.c2 * s_abs)) - sf.c3 * s_abs) * exp(-sf.c4 * s_abs * v_w)
                fxw = -mu * fz if s_x >= 0.0 else mu * fz
                c_a = self.c_af if i < 2 else self.c_ar
                fyw = -c_a * math.atan2(vwy, vwx if vwx > v_eps else v_eps)
            else:
                s_y = vwy / denominator
                s = hypot(s_x, s_y)
                # mu(s, v_w) / s, Eq. 26, with its finite limit at s = 0
                if s < 1e-9:
                    gain = sf.scale * (sf.c1 * sf.c2 - sf.c3) * fz
                else:
                    sc = s if s < 1.0 else 1.0  # Eq. 26 holds on [0, 1]; full slide beyond
                    gain = sf.scale * (sf.c1 * (1.0 - exp(-sf.c2 * sc)) - sf.c3 * sc) * exp(-sf.c4 * sc * v_w) / s * fz
                fxw = -gain * s_x
                fyw = -k_y * gain * s_y
            if i < 2:
                fx = fxw * cos_d - fyw * sin_d
                fy = fxw * sin_d + fyw * cos_d
            else:
                fx, fy = fxw, fyw
            fx_sum += fx
            fy_sum += fy
            mz += xi * fy - yi * fx
            torque = y[TORQUE + i]
            net = -fxw * rw - torque
            if omega > 0.0 or net > 0.0:
                dy[OMEGA + i] = net * inv_iw
            # else: locked and the brake holds the tyre torque: omega stays 0
            rate = (brake_command_nm[i] - torque) / tau_b
            if rate > rate_b:
                rate = rate_b
            elif rate < -rate_b:
                rate = -rate_b
            dy[TORQUE + i] = rate
            if out_forces is not None:
                out_forces.append((fxw, fyw))
        if self.drag or self.f_roll:
            fx_sum -= self.drag * vx * abs(vx) + self.f_roll * self.m * self.g * min(1.0, vx / v_eps)
        ax = fx_sum / self.m
        ay = fy_sum / self.m
        dy[X] = vx * cos_psi - vy * sin_psi
        dy[Y] = vx * sin_psi + vy * cos_psi
        dy[PSI] = r
        dy[VX] = ax + r * vy
        dy[VY] = ay - r * vx
        dy[R] = mz / self.izz
        dy[AX_F] = (ax - y[AX_F]) / self.tau_lt
        dy[AY_F] = (ay - y[AY_F]) / self.tau_lt
        if self.half_car:
            self._suspension(y, dy, ax, cos_psi)
        if out_forces is not None:
            out_forces.append((ax, ay))
        return dy

    def _suspension(self, y, dy, ax, cos_psi):
        """Vertical half-car about static equilibrium; theta positive nose down."""
        z, zd, th, thd = y[Z], y[ZD], y[TH], y[THD]
        zuf, zufd, zur, zurd = y[ZUF], y[ZUFD], y[ZUR], y[ZURD]
        f_front = self.ksf * (zuf - (z - self.lf * th)) + self.csf * (zufd - (zd - self.lf * thd))
        f_rear = self.ksr * (zur - (z + self.lr * th)) + self.csr * (zurd - (zd + self.lr * thd))
        zrf = self.road.height_at(y[X] + self.lf * cos_psi)
        zrr = self.road.height_at(y[X] - self.lr * cos_psi)
        dy[Z], dy[ZD] = zd, (f_front + f_rear) / self.ms
        dy[TH], dy[THD] = thd, (-self.lf * f_front + self.lr * f_rear - self.ms * ax * self.h) / self.iyy
        dy[ZUF], dy[ZUFD] = zufd, (-f_front + self.ktf * (zrf - zuf)) / self.muf
        dy[ZUR], dy[ZURD] = zurd, (-f_rear + self.ktr * (zrr - zur)) / self.mur

    # ------------------------------------------------------------- integrate
    def substeps(self, y: Sequence[float], period_s: float) -> int:
        """How many substeps ``period_s`` needs at this state for stable wheel spin.

        Bounds the fastest rolling wheel's spin eigenvalue from above with the largest
        load, the stiffest surface and the slowest wheel centre (a locked wheel is held
        by the constraint, not by the integrator, and does not count)."""
        if all(y[OMEGA + i] <= 0.0 for i in range(4)):
            return max(1, math.ceil(period_s / self.max_substep_s - 1e-9))
        slowest = abs(y[VX]) - abs(y[R]) * 0.5 * self.tw
        if slowest < self.v_eps:
            slowest = self.v_eps
        stiffest = self.rw * self.rw * max(self.normal_loads(y)) * self.road.max_slope / (self.iw * slowest)
        h = min(self.max_substep_s, self.stiffness_factor / stiffest)
        return max(1, math.ceil(period_s / h - 1e-9))

    def advance(self, y: list[float], brake_command_nm: Sequence[float], steer_rad: float,
                period_s: float) -> list[float]:
        """Integrate from t to t + period_s with the inputs held (zero-order hold)."""
        command = [min(max(c, 0.0), self.t_max) for c in brake_command_nm]
        n = self.substeps(y, period_s)
        h = period_s / n
        half, sixth = 0.5 * h, h / 6.0
        heun = self.heun
        f = self.derivative
        size = STATE_SIZE if self.half_car else Z  # quasi-static: no suspension states
        for _ in range(n):
            head, tail = y[:size], y[size:]
            k1 = f(y, command, steer_rad)
            if heun:
                k2 = f([a + h * b for a, b in zip(head, k1)] + tail, command, steer_rad)
                y = [a + half * (b + c) for a, b, c in zip(head, k1, k2)] + tail
                for i in range(OMEGA, OMEGA + 4):
                    if y[i] < 0.0:
                        y[i] = 0.0
                continue
            k2 = f([a + half * b for a, b in zip(head, k1)] + tail, command, steer_rad)
            k3 = f([a + half * b for a, b in zip(head, k2)] + tail, command, steer_rad)
            k4 = f([a + h * b for a, b in zip(head, k3)] + tail, command, steer_rad)
            y = [a + sixth * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(head, k1, k2, k3, k4)] + tail
            for i in range(OMEGA, OMEGA + 4):
                if y[i] < 0.0:
                    y[i] = 0.0  # a wheel never spins backwards under a brake
        return y

    # --------------------------------------------------------------- helpers
    def initial_state(self, speed_mps: float, lateral_mps: float = 0.0, yaw_rate_rps: float = 0.0) -> list[float]:
        """Rolling freely at the given body velocities, loads and suspension at equilibrium."""
        y = [0.0] * STATE_SIZE
        y[VX], y[VY], y[R] = speed_mps, lateral_mps, yaw_rate_rps
        for i, (xi, yi) in enumerate(self.positions):
            y[OMEGA + i] = (speed_mps - yaw_rate_rps * yi) / self.rw
        y[AY_F] = speed_mps * yaw_rate_rps  # steady turn: a_y = v r
        return y

    def true_slip(self, y: Sequence[float], steer_rad: float) -> list[float]:
        """Longitudinal slip s_x of each wheel (the physics' own value, for diagnostics)."""
        out = []
        for i, (xi, yi) in enumerate(self.positions):
            u, w = y[VX] - y[R] * yi, y[VY] + y[R] * xi
            d = steer_rad if i < 2 else 0.0
            vwx, vwy = u * math.cos(d) + w * math.sin(d), w * math.cos(d) - u * math.sin(d)
            v_w = math.hypot(vwx, vwy)
            out.append((vwx - max(y[OMEGA + i], 0.0) * self.rw) / max(v_w, self.v_eps))
        return out
