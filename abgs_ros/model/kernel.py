"""The plant's equations as compiled kernels: the one implementation of the physics.

:class:`abgs_ros.model.vehicle.VehicleModel` is the interface (parameters by name,
lists in and out); this module is what it runs.  The equations are those of
``vehicle.py``'s docstring (docs/model.md sections 3-6).  They are written over flat float64
arrays so that numba can compile them (``@njit``), because a 1 kHz lockstep leaves the
physics a few tens of microseconds per control period, which interpreted Python needs
for a single derivative (see :mod:`abgs_ros.jit`).

Layouts (all float64), each declared once below: its index constants (``VX``,
``OMEGA``, ``P_M``, ``R_LEFT`` ...) are assigned in order from a :class:`.layout.Slots`,
which hands out the indices and gives the :class:`.layout.Layout` (size, packing by name):

* state ``y`` (:data:`STATE`; ``vehicle.py`` re-exports its constants);
* parameters ``p`` (:data:`PARAMETERS`, the ``P_*`` indices), packed by name by
  ``VehicleModel``;
* road ``road`` (:data:`ROAD`): three surfaces (left, right, after) of :data:`SURFACE`
  (scale, C1, C2, C3, C4; offsets ``S_*``), then ``R_*`` scalars.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import hypot, njit
from .layout import Slots

WHEELS = 4  # FL, FR, RL, RR: the order of every per-wheel block

# state y, docs/model.md sections 4-6 (SI units); the suspension states last, so that the
# quasi-static car integrates only y[:Z]
_slots = Slots(globals())
X, Y, PSI = _slots.take(3)  # odom position (m) and yaw psi (rad)
VX, VY, R = _slots.take(3)  # base_link velocities v_x, v_y (m/s), yaw rate r (rad/s)
OMEGA = _slots.block(WHEELS)  # wheel spin omega_i, rad/s
TORQUE = _slots.block(WHEELS)  # applied brake torque T_b,i, N m (the actuator's state)
AX_F, AY_F = _slots.take(2)  # lagged a_x, a_y feeding the load transfer (Eq. 25), m/s^2
SLIP_X = _slots.block(WHEELS)  # transient slips s_x', s_y' the tyre forces see (relaxation,
SLIP_Y = _slots.block(WHEELS)  # docs/model.md section 3.3); unused while the lengths are 0
DELTA_C = _slots.one()  # compliance steer of the front wheels, rad (section 3.4)
Z, ZD, TH, THD = _slots.take(4)  # half-car heave z, z' and pitch theta, theta' (nose down)
ZUF, ZUFD, ZUR, ZURD = _slots.take(4)  # unsprung front and rear z_u, z_u'
STATE = _slots.layout("")

# parameters p, packed by name by vehicle.VehicleModel
_slots = Slots(globals())
P_M, P_G, P_H = _slots.take(3)  # mass m, gravity g, CG height h
P_LF, P_LR, P_L, P_TW = _slots.take(4)  # l_f, l_r, wheelbase L, track t_w
P_IZZ, P_IYY, P_IW, P_RW = _slots.take(4)  # I_zz, I_yy, wheel I_w and radius r_w
P_MS, P_MUF, P_MUR = _slots.take(3)  # sprung, unsprung front and rear masses
P_DRAG, P_FROLL = _slots.take(2)  # aerodynamic drag, rolling resistance
P_KY, P_VEPS = _slots.take(2)  # lateral force factor k_y, v_eps
P_CAF, P_CAR = _slots.take(2)  # cornering stiffnesses (linear lateral model)
P_KSF, P_KSR, P_CSF, P_CSR = _slots.take(4)  # suspension springs and dampers
P_KTF, P_KTR = _slots.take(2)  # tyre vertical stiffnesses K_t
P_TAU_LT, P_ROLL_F = _slots.take(2)  # load-transfer lag, front roll share
P_TAU_B, P_RATE_B, P_TMAX = _slots.take(3)  # actuator tau_b, dT_max, T_b
P_STATIC_F, P_STATIC_R = _slots.take(2)  # static axle loads, N
P_MAX_SUBSTEP, P_STIFFNESS = _slots.take(2)  # the substep's bounds
P_HEUN, P_HALF_CAR, P_LINEAR = _slots.take(3)  # switches, 1.0 or 0.0
P_WHEEL_X = _slots.block(WHEELS)  # wheel positions x_i, m
P_WHEEL_Y = _slots.block(WHEELS)  # y_i, m
P_LOAD_SENS, P_FZ0, P_PKY2, P_PDY2 = _slots.take(4)  # switch, F_z0, p_ky2, p_dy2 (section 3.2)
P_SIGMA_X, P_SIGMA_Y = _slots.take(2)  # relaxation lengths sigma_x, sigma_y, m (0: off)
P_V_LOW = _slots.one()  # below this wheel speed the relaxation fades out (low-speed damping)
P_COMPLIANCE, P_TAU_C = _slots.take(2)  # front lateral-force steer c_f (rad/N) and its lag
PARAMETERS = _slots.layout("P_")

# one surface of the road: its scale and Burckhardt's C1..C4 (Eq. 26)
_slots = Slots(globals())
S_SCALE, S_C1, S_C2, S_C3, S_C4 = _slots.take(5)
SURFACE = _slots.layout("S_")

# road: the surfaces left, right and after the change, then scalars
_slots = Slots(globals())
R_LEFT = _slots.block(SURFACE.size)
R_RIGHT = _slots.block(SURFACE.size)
R_AFTER = _slots.block(SURFACE.size)
R_HAS_AFTER, R_CHANGE_X, R_BUMP_HEIGHT, R_BUMP_X, R_MAX_SLOPE = _slots.take(5)
ROAD = _slots.layout("R_")

STATE_SIZE, P_SIZE, SURFACE_SIZE, ROAD_SIZE = STATE.size, PARAMETERS.size, SURFACE.size, ROAD.size

#: f_D's floor: a load so far above F_z0 that 1 + p_dy2 dfz would vanish keeps a tenth
MIN_FRICTION_FACTOR = 0.1

#: rows of the ``forces`` output of :func:`derivative`: 4 wheels (F_x, F_y wheel frame),
#: then (a_x, a_y)
FORCE_ROWS = 5


@njit(cache=True)
def surface_offset(road, wheel, x_m):
    """Where in ``road`` the surface under ``wheel`` at longitudinal position ``x_m`` starts."""
    if road[R_HAS_AFTER] > 0.0 and x_m >= road[R_CHANGE_X]:
        return R_AFTER
    return R_LEFT if wheel % 2 == 0 else R_RIGHT


@njit(cache=True)
def height_at(road, x_m):
    """z_r(x): a step of the bump height at the bump position (flat when 0)."""
    if road[R_BUMP_HEIGHT] != 0.0 and x_m >= road[R_BUMP_X]:
        return road[R_BUMP_HEIGHT]
    return 0.0


@njit(cache=True)
def normal_loads(y, p, road, out):
    """F_z of FL, FR, RL, RR into ``out`` (N), never negative (a lifted wheel carries nothing)."""
    if p[P_HALF_CAR] > 0.0:
        c = math.cos(y[PSI])
        front = p[P_STATIC_F] + p[P_KTF] * (height_at(road, y[X] + p[P_LF] * c) - y[ZUF])
        rear = p[P_STATIC_R] + p[P_KTR] * (height_at(road, y[X] - p[P_LR] * c) - y[ZUR])
    else:
        pitch = p[P_M] * y[AX_F] * p[P_H] / p[P_L]
        front = p[P_STATIC_F] - pitch
        rear = p[P_STATIC_R] + pitch
    lateral = p[P_M] * y[AY_F] * p[P_H] / p[P_TW]  # a_y > 0 (left turn) loads the right wheels
    wheel_loads(front, rear, lateral, p[P_ROLL_F], 0.0, out)


@njit(cache=True)
def wheel_loads(front_n, rear_n, lateral_n, front_roll_share, floor_n, out):
    """FL, FR, RL, RR loads into ``out``: each axle's load halved, the lateral transfer
    shared between the axles by ``front_roll_share``, none below ``floor_n``."""
    lf = front_roll_share * lateral_n
    lr = (1.0 - front_roll_share) * lateral_n
    out[0] = max(0.5 * front_n - lf, floor_n)
    out[1] = max(0.5 * front_n + lf, floor_n)
    out[2] = max(0.5 * rear_n - lr, floor_n)
    out[3] = max(0.5 * rear_n + lr, floor_n)


@njit(cache=True)
def derivative(y, command, steer_rad, p, road, dy, forces):
    """dy/dt into ``dy``; ``command`` is already saturated to [0, T_b].  ``forces`` gets the
    wheel-frame (F_x, F_y) of each tyre and the body (a_x, a_y).

    ``steer_rad`` is the commanded road-wheel angle; the front wheels stand at it plus the
    compliance steer delta_c (state ``DELTA_C``, docs/model.md section 3.4).  Each switched
    feature (load sensitivity, relaxation, compliance) is a branch that leaves the
    floating-point operations of the model without it untouched when it is off."""
    psi, vx, vy, r = y[PSI], y[VX], y[VY], y[R]
    cos_psi, sin_psi = math.cos(psi), math.sin(psi)
    compliance = p[P_COMPLIANCE]
    if compliance != 0.0:
        steer_rad = steer_rad + y[DELTA_C]
    cos_d, sin_d = math.cos(steer_rad), math.sin(steer_rad)
    fz_all = np.empty(4)
    normal_loads(y, p, road, fz_all)
    rw, v_eps, k_y = p[P_RW], p[P_VEPS], p[P_KY]
    linear = p[P_LINEAR] > 0.0
    sigma_x, sigma_y, v_low = p[P_SIGMA_X], p[P_SIGMA_Y], p[P_V_LOW]
    load_sensitive = p[P_LOAD_SENS] > 0.0
    fz0, pdy2 = p[P_FZ0], p[P_PDY2]
    pky2_sq = p[P_PKY2] * p[P_PKY2]
    for j in range(STATE_SIZE):
        dy[j] = 0.0
    fx_sum = 0.0
    fy_sum = 0.0
    mz = 0.0
    for i in range(4):
        xi, yi = p[P_WHEEL_X + i], p[P_WHEEL_Y + i]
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
        k = surface_offset(road, i, y[X] + xi * cos_psi - yi * sin_psi)
        scale, c1, c2, c3, c4 = (
            road[k + S_SCALE],
            road[k + S_C1],
            road[k + S_C2],
            road[k + S_C3],
            road[k + S_C4],
        )
        fz = fz_all[i]
        v_w = hypot(vwx, vwy)
        denominator = v_w if v_w > v_eps else v_eps
        s_x = (vwx - omega * rw) / denominator
        if linear:
            s_abs = s_x if s_x >= 0.0 else -s_x
            if s_abs > 1.0:
                s_abs = 1.0
            mu = (
                scale
                * (c1 * (1.0 - math.exp(-c2 * s_abs)) - c3 * s_abs)
                * math.exp(-c4 * s_abs * v_w)
            )
            fxw = -mu * fz if s_x >= 0.0 else mu * fz
            c_a = p[P_CAF] if i < 2 else p[P_CAR]
            fyw = -c_a * math.atan2(vwy, vwx if vwx > v_eps else v_eps)
        else:
            s_y = vwy / denominator
            # relaxation (section 3.3): sigma ds'/dt = max(v_w, v_eps) (s - s'); the force
            # sees s' + w (s - s'), w = 1 - d / v_low below v_low (low-speed damping)
            if sigma_x > 0.0 or sigma_y > 0.0:
                w_low = 0.0
                if denominator < v_low:
                    w_low = 1.0 - denominator / v_low
                if sigma_x > 0.0:
                    dy[SLIP_X + i] = (s_x - y[SLIP_X + i]) * denominator / sigma_x
                    s_x = y[SLIP_X + i] + w_low * (s_x - y[SLIP_X + i])
                if sigma_y > 0.0:
                    dy[SLIP_Y + i] = (s_y - y[SLIP_Y + i]) * denominator / sigma_y
                    s_y = y[SLIP_Y + i] + w_low * (s_y - y[SLIP_Y + i])
            f_d = 1.0
            if load_sensitive:
                # section 3.2: f_K = K_y(F_z) / (K_y(F_z0) F_z / F_z0) of Pacejka's
                # K_y = p_ky1 F_z0 sin(2 atan(F_z / (p_ky2 F_z0))), in its rational form
                # (sin(2 atan x) = 2 x / (1 + x^2)); f_D = 1 + p_dy2 dfz, kept positive
                ratio = fz / fz0
                f_d = 1.0 + pdy2 * (ratio - 1.0)
                if f_d < MIN_FRICTION_FACTOR:
                    f_d = MIN_FRICTION_FACTOR
                s_y = s_y * ((pky2_sq + 1.0) / (pky2_sq + ratio * ratio)) / f_d
            s = hypot(s_x, s_y)
            # mu(s, v_w) / s, Eq. 26, with its finite limit at s = 0
            if s < 1e-9:
                gain = scale * (c1 * c2 - c3) * fz
            else:
                sc = s if s < 1.0 else 1.0  # Eq. 26 holds on [0, 1]; full slide beyond
                gain = (
                    scale
                    * (c1 * (1.0 - math.exp(-c2 * sc)) - c3 * sc)
                    * math.exp(-c4 * sc * v_w)
                    / s
                    * fz
                )
            fxw = -gain * s_x
            fyw = -k_y * gain * s_y
            if load_sensitive:
                fyw = fyw * f_d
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
            dy[OMEGA + i] = net / p[P_IW]
        # else: locked and the brake holds the tyre torque: omega stays 0
        rate = (command[i] - torque) / p[P_TAU_B]
        if rate > p[P_RATE_B]:
            rate = p[P_RATE_B]
        elif rate < -p[P_RATE_B]:
            rate = -p[P_RATE_B]
        dy[TORQUE + i] = rate
        forces[i, 0] = fxw
        forces[i, 1] = fyw
    m = p[P_M]
    if p[P_DRAG] != 0.0 or p[P_FROLL] != 0.0:
        fx_sum -= p[P_DRAG] * vx * abs(vx) + p[P_FROLL] * m * p[P_G] * min(1.0, vx / v_eps)
    ax = fx_sum / m
    ay = fy_sum / m
    dy[X] = vx * cos_psi - vy * sin_psi
    dy[Y] = vx * sin_psi + vy * cos_psi
    dy[PSI] = r
    dy[VX] = ax + r * vy
    dy[VY] = ay - r * vx
    dy[R] = mz / p[P_IZZ]
    dy[AX_F] = (ax - y[AX_F]) / p[P_TAU_LT]
    dy[AY_F] = (ay - y[AY_F]) / p[P_TAU_LT]
    if compliance != 0.0:
        # section 3.4: the front wheels steer by -c_f F_yf (wheel-frame axle force), lagged
        dy[DELTA_C] = (-compliance * (forces[0, 1] + forces[1, 1]) - y[DELTA_C]) / p[P_TAU_C]
    if p[P_HALF_CAR] > 0.0:
        _suspension(y, p, road, dy, ax, cos_psi)
    forces[4, 0] = ax
    forces[4, 1] = ay


@njit(cache=True)
def _suspension(y, p, road, dy, ax, cos_psi):
    """Vertical half-car about static equilibrium; theta positive nose down."""
    lf, lr = p[P_LF], p[P_LR]
    z, zd, th, thd = y[Z], y[ZD], y[TH], y[THD]
    zuf, zufd, zur, zurd = y[ZUF], y[ZUFD], y[ZUR], y[ZURD]
    f_front = p[P_KSF] * (zuf - (z - lf * th)) + p[P_CSF] * (zufd - (zd - lf * thd))
    f_rear = p[P_KSR] * (zur - (z + lr * th)) + p[P_CSR] * (zurd - (zd + lr * thd))
    zrf = height_at(road, y[X] + lf * cos_psi)
    zrr = height_at(road, y[X] - lr * cos_psi)
    dy[Z] = zd
    dy[ZD] = (f_front + f_rear) / p[P_MS]
    dy[TH] = thd
    dy[THD] = (-lf * f_front + lr * f_rear - p[P_MS] * ax * p[P_H]) / p[P_IYY]
    dy[ZUF] = zufd
    dy[ZUFD] = (-f_front + p[P_KTF] * (zrf - zuf)) / p[P_MUF]
    dy[ZUR] = zurd
    dy[ZURD] = (-f_rear + p[P_KTR] * (zrr - zur)) / p[P_MUR]


@njit(cache=True)
def substeps(y, period_s, p, road):
    """How many substeps ``period_s`` needs at this state for stable wheel spin.

    Without longitudinal relaxation: bounds the fastest rolling wheel's spin eigenvalue
    from above with the largest load, the stiffest surface and the slowest wheel centre
    (a locked wheel is held by the constraint, not by the integrator, and does not
    count).  With it, or with lateral relaxation or compliance steer, the bounds of
    :func:`_relaxed_eigenvalue` count as well (docs/model.md section 10)."""
    fastest = 0.0
    if p[P_SIGMA_X] > 0.0 or p[P_SIGMA_Y] > 0.0 or p[P_COMPLIANCE] != 0.0:
        fastest = _relaxed_eigenvalue(y, p, road)
    if not p[P_SIGMA_X] > 0.0:
        spin = _spin_eigenvalue(y, p, road)
        if spin > fastest:
            fastest = spin
    if fastest == 0.0:
        return max(1, math.ceil(period_s / p[P_MAX_SUBSTEP] - 1e-9))
    h = min(p[P_MAX_SUBSTEP], p[P_STIFFNESS] / fastest)
    return max(1, math.ceil(period_s / h - 1e-9))


@njit(cache=True)
def _spin_eigenvalue(y, p, road):
    """r_w^2 F_z,max k (C1 C2 - C3)_max / (I_w max(v_slowest, v_eps)), 1/s: the instantaneous
    tyre's wheel-spin eigenvalue bound; 0 when no wheel is rolling."""
    rolling = False
    for i in range(4):
        if y[OMEGA + i] > 0.0:
            rolling = True
    if not rolling:
        return 0.0
    slowest = abs(y[VX]) - abs(y[R]) * 0.5 * p[P_TW]
    if slowest < p[P_VEPS]:
        slowest = p[P_VEPS]
    loads = np.empty(4)
    normal_loads(y, p, road, loads)
    return p[P_RW] * p[P_RW] * loads.max() * road[R_MAX_SLOPE] / (p[P_IW] * slowest)


@njit(cache=True)
def _relaxed_eigenvalue(y, p, road):
    """Upper bounds (1/s) of the modes that relaxation and compliance steer add.

    With sigma_x > 0 a wheel's spin no longer feels its slip at once: omega and s_x'
    make the pair  d s_x'/dt = -(d / sigma_x) s_x' - (r_w / sigma_x) omega + ...,
    d omega/dt = r_w F_z mu'(s_x') s_x' / I_w + ...,  whose eigenvalues are at most
    max(d / sigma_x, omega_n), omega_n^2 = r_w^2 F_z k (C1 C2 - C3) / (sigma_x I_w), with d
    the fastest wheel centre's max(v_w, v_eps), and below v_low the share w = 1 - v / v_low
    of the instantaneous tyre's spin eigenvalue (:func:`_spin_eigenvalue`, at the slowest
    wheel); the lateral lag adds d / sigma_y, the compliance loop (1 + c_f C_f) / tau_c
    with C_f bounded from above."""
    loads = np.empty(4)
    normal_loads(y, p, road, loads)
    fz_max = loads.max()
    slope = road[R_MAX_SLOPE]
    reach = max(p[P_LF], p[P_LR])
    d = hypot(abs(y[VX]) + abs(y[R]) * 0.5 * p[P_TW], abs(y[VY]) + abs(y[R]) * reach)
    if d < p[P_VEPS]:
        d = p[P_VEPS]
    fastest = 0.0
    if p[P_SIGMA_X] > 0.0:
        omega_n = p[P_RW] * math.sqrt(fz_max * slope / (p[P_SIGMA_X] * p[P_IW]))
        fastest = max(d / p[P_SIGMA_X], omega_n)
        # below v_low the force takes w of the instantaneous slip: w times its stiffness
        slowest = max(abs(y[VX]) - abs(y[R]) * 0.5 * p[P_TW], p[P_VEPS])
        if slowest < p[P_V_LOW]:
            fastest = max(fastest, (1.0 - slowest / p[P_V_LOW]) * _spin_eigenvalue(y, p, road))
    if p[P_SIGMA_Y] > 0.0:
        fastest = max(fastest, d / p[P_SIGMA_Y])
    if p[P_COMPLIANCE] != 0.0:
        bound = 1.0  # the largest f_K: 1, or (p_ky2^2 + 1) / p_ky2^2 with load sensitivity
        if p[P_LOAD_SENS] > 0.0:
            bound = 1.0 + 1.0 / (p[P_PKY2] * p[P_PKY2])
        front = 2.0 * p[P_KY] * slope * fz_max * bound
        if p[P_LINEAR] > 0.0:
            front = 2.0 * p[P_CAF]
        fastest = max(fastest, (1.0 + abs(p[P_COMPLIANCE]) * front) / p[P_TAU_C])
    return fastest


@njit(cache=True)
def advance(y0, command, steer_rad, period_s, p, road):
    """Integrate from t to t + period_s with the inputs held (zero-order hold); Heun's
    two-stage or the classical four-stage Runge-Kutta method, the lock constraint
    (omega >= 0) applied after every substep.  Returns the new state."""
    n = substeps(y0, period_s, p, road)
    h = period_s / n
    size = STATE_SIZE if p[P_HALF_CAR] > 0.0 else Z  # quasi-static: no suspension states
    y = y0.copy()
    stage = y0.copy()
    k1, k2 = np.empty(STATE_SIZE), np.empty(STATE_SIZE)
    k3, k4 = np.empty(STATE_SIZE), np.empty(STATE_SIZE)
    forces = np.empty((FORCE_ROWS, 2))
    heun = p[P_HEUN] > 0.0
    for _ in range(n):
        derivative(y, command, steer_rad, p, road, k1, forces)
        if heun:
            for j in range(size):
                stage[j] = y[j] + h * k1[j]
            derivative(stage, command, steer_rad, p, road, k2, forces)
            for j in range(size):
                y[j] = y[j] + 0.5 * h * (k1[j] + k2[j])
        else:
            for j in range(size):
                stage[j] = y[j] + 0.5 * h * k1[j]
            derivative(stage, command, steer_rad, p, road, k2, forces)
            for j in range(size):
                stage[j] = y[j] + 0.5 * h * k2[j]
            derivative(stage, command, steer_rad, p, road, k3, forces)
            for j in range(size):
                stage[j] = y[j] + h * k3[j]
            derivative(stage, command, steer_rad, p, road, k4, forces)
            for j in range(size):
                y[j] = y[j] + h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
        for i in range(OMEGA, OMEGA + 4):
            if y[i] < 0.0:
                y[i] = 0.0  # a wheel never spins backwards under a brake
    return y


@njit(cache=True)
def advance_diagnosed(y0, command, steer_rad, period_s, p, road, t_max, loads, slip):
    """:func:`advance` with the command saturated to [0, t_max] first (as Python's
    ``min(max(c, 0.0), t_max)``), then the new state's :func:`normal_loads` and
    :func:`true_slip` at the same road-wheel angle into ``loads`` and ``slip``."""
    held = np.empty(4)
    for i in range(4):
        c = 0.0 if command[i] < 0.0 else command[i]
        held[i] = t_max if c > t_max else c
    y = advance(y0, held, steer_rad, period_s, p, road)
    normal_loads(y, p, road, loads)
    true_slip(y, steer_rad, p, slip)
    return y


@njit(cache=True)
def true_slip(y, steer_rad, p, out):
    """Longitudinal slip s_x of each wheel (the physics' own value, for diagnostics)."""
    for i in range(4):
        xi, yi = p[P_WHEEL_X + i], p[P_WHEEL_Y + i]
        u, w = y[VX] - y[R] * yi, y[VY] + y[R] * xi
        d = steer_rad if i < 2 else 0.0
        if i < 2 and p[P_COMPLIANCE] != 0.0:
            d = steer_rad + y[DELTA_C]
        vwx = u * math.cos(d) + w * math.sin(d)
        vwy = w * math.cos(d) - u * math.sin(d)
        v_w = hypot(vwx, vwy)
        out[i] = (vwx - max(y[OMEGA + i], 0.0) * p[P_RW]) / max(v_w, p[P_VEPS])


@njit(cache=True)
def instant_slips(y, steer_rad, p, out):
    """(s_x, s_y) of each wheel into ``out[i]``: the slips the tyre would see without
    relaxation, which are the transient slips' steady state (for setting them)."""
    for i in range(4):
        xi, yi = p[P_WHEEL_X + i], p[P_WHEEL_Y + i]
        u, w = y[VX] - y[R] * yi, y[VY] + y[R] * xi
        d = 0.0
        if i < 2:
            d = steer_rad + y[DELTA_C] if p[P_COMPLIANCE] != 0.0 else steer_rad
        vwx = u * math.cos(d) + w * math.sin(d)
        vwy = w * math.cos(d) - u * math.sin(d)
        denominator = max(hypot(vwx, vwy), p[P_VEPS])
        out[i, 0] = (vwx - max(y[OMEGA + i], 0.0) * p[P_RW]) / denominator
        out[i, 1] = vwy / denominator


_warm = False


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel now, so that the first control
    period of a run does not pay for it.  Once per process."""
    global _warm
    if _warm:
        return
    y, p, road = np.zeros(STATE_SIZE), np.ones(P_SIZE), np.zeros(ROAD_SIZE)
    command, out = np.zeros(4), np.empty(4)
    normal_loads(y, p, road, out)
    derivative(y, command, 0.0, p, road, np.empty(STATE_SIZE), np.empty((FORCE_ROWS, 2)))
    advance(y, command, 0.0, 1e-3, p, road)
    advance_diagnosed(y, command, 0.0, 1e-3, p, road, 1.0, out, np.empty(4))
    true_slip(y, 0.0, p, out)
    instant_slips(y, 0.0, p, np.empty((4, 2)))
    _warm = True
