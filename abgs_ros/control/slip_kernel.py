"""The slip controller's per-period work, compiled: what :class:`.slip.SlipController` runs.

The algorithm is :mod:`.slip`'s docstring's, as functions over flat float64 arrays for
numba (:mod:`abgs_ros.jit`): interpreted Python has no room for it in a 1 kHz lockstep.

Layouts, each declared once below by assigning its index constants in order from a
:class:`abgs_ros.model.layout.Slots`, which hands out the indices and gives the
:class:`~abgs_ros.model.layout.Layout` (size, packing by name): the configuration vector
``c`` (:data:`CONFIG`, ``C_*``, packed by name by the controller class), the per-wheel
state ``w`` (:data:`WHEEL_STATE`, rows ``W_*``, one column per wheel FL, FR, RL, RR),
the scalar state ``g`` (:data:`SCALAR_STATE`, ``G_*``) and the measured motion
(:data:`TWIST`, ``TWIST_*``); the surface fits are those of :class:`.estimator.CurveFits`.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit
from ..model.actuator import actuator_step
from ..model.kernel import wheel_loads
from ..model.layout import Slots
from ..model.tyre import combined_fx, curve_peak
from .estimator import _add_samples, _solve_fits
from .pid import pid_update
from .tuning import loop_ultimate
from .wheel_speed_filter import delayed_ultimate

# target modes and gain schedules, as numbers
TARGET_FIXED, TARGET_SURFACE_PEAK, TARGET_ESTIMATED_PEAK = 0.0, 1.0, 2.0
SCHEDULE_NONE, SCHEDULE_SPEED, SCHEDULE_SPEED_SURFACE = 0.0, 1.0, 2.0

WHEELS = 4  # FL, FR, RL, RR: the order of every per-wheel block and column

# configuration vector c, packed by name by slip.SlipController
_slots = Slots(globals())
C_RW, C_IW, C_MASS, C_IZZ = _slots.take(4)  # r_w, I_w, m, I_zz
C_LR, C_L, C_HALF_TRACK = _slots.take(3)  # l_r, L, t_w / 2
C_KY, C_V_MIN = _slots.take(2)  # k_y, v_eps of the slip estimate
C_RATE_STEP, C_H = _slots.take(2)  # dT_max h (N m per period), period h
C_TARGET_MODE, C_TARGET_SLIP, C_PEAK_MARGIN = _slots.take(3)  # TARGET_*, lambda_ref, margin
C_KP, C_KI, C_KD, C_DERIVATIVE_FILTER = _slots.take(4)  # reference K_p, K_i, K_d; T_f
C_SCHEDULE, C_REF_SPEED, C_MAX_SCALE = _slots.take(3)  # SCHEDULE_*, v_ref, largest scale
C_FF_GAIN, C_RATE_TRACKING, C_V_ON = _slots.take(3)  # T_ff weight, back-calculation, v_on
C_LATERAL_REDUCTION, C_LATERAL_FLOOR = _slots.take(2)  # the friction-circle target
C_SPLIT_RATIO, C_YAW_TORQUE_RATE = _slots.take(2)  # split-mu: detection, build-up rate
C_MAX_SIDE, C_REAR_SIDE = _slots.take(2)  # split-mu limits front, rear
C_RECOVERY_SPEED, C_RECOVERY_SIDE = _slots.take(2)  # ... and towards the stop
C_LOAD_FILTER, C_MAX_LATERAL_SLIP = _slots.take(2)  # lateral-demand estimate
C_SHARED_AY, C_SOLVE_EVERY = _slots.take(2)  # fit sharing; periods per refit
C_ABS, C_INTEGRATED = _slots.take(2)  # the mode's switches, 1.0 or 0.0
C_HAS_REFERENCE, C_K_REF, C_P_REF = _slots.take(3)  # K_cr, P_cr of the bench's loop
C_TAU, C_ACTUATOR_RATE, C_T_MAX = _slots.take(3)  # actuator tau_b, dT_max, T_b
C_LOAD_DECAY = _slots.one()  # e^(-h / T) of the load estimate
C_STATIC_FRONT, C_STATIC_REAR = _slots.take(2)  # static axle loads, N
C_ROLL_SHARE, C_CG_HEIGHT, C_TRACK = _slots.take(3)  # load transfer
C_REF_POLE = _slots.one()  # the bench's wheel pole a_ref
C_FIT_C4, C_FIT_DECAY, C_FIT_MIN_SLIP = _slots.take(3)  # surface fit (estimator.CurveFits)
C_FIT_RESET_ERROR, C_FIT_MIN_WEIGHT, C_FIT_LOG_STEP = _slots.take(3)
# realistic sensing (0 with exact readings): tone wheels' delay in tooth intervals, theta_t
# (rad); the fit's omega' from the tracker, its reset filter, confirmed peaks, held below
# C_FIT_MIN_SPEED; a_x, a_y from the IMU
C_DELAY_TEETH, C_TOOTH, C_SMOOTH_ACCEL, C_FIT_RESET_DECAY = _slots.take(4)
C_CONFIRM_PEAK, C_FIT_MIN_SPEED, C_IMU_ACCEL, C_MIN_PEAK = _slots.take(4)
C_WHEEL_X = _slots.block(WHEELS)  # wheel positions x_i, m
C_WHEEL_Y = _slots.block(WHEELS)  # y_i, m
CONFIG = _slots.layout("C_")

# rows of the per-wheel state w (one column per wheel)
_slots = Slots(globals())
W_ACTIVE, W_ACTIVE_TIME, W_LAST_COMMAND, W_TARGET = _slots.take(4)
W_MEAN_TORQUE, W_ACTUATOR_TORQUE = _slots.take(2)  # of the actuator's model
W_PEAK_SLIP, W_PEAK_MU = _slots.take(2)  # lambda*, mu_max of the curve
W_FORCE, W_LATERAL_FORCE, W_LATERAL_SLIP = _slots.take(3)  # F_x, F_y, s_y estimates
W_FEEDFORWARD, W_HAS_FEEDFORWARD = _slots.take(2)  # T_ff
W_KP, W_KI, W_KD = _slots.take(3)  # scheduled gains
W_INTEGRAL, W_DERIVATIVE = _slots.take(2)  # the PID's state
W_LAST_ERROR, W_HAS_LAST_ERROR = _slots.take(2)
W_SLIP = _slots.one()  # lambda of this period
# the last period's response, for learn(), and the one before it
W_SAMPLE_OMEGA, W_SAMPLE_SLIP, W_SAMPLE_SPEED = _slots.take(3)
W_SAMPLE_LOAD, W_SAMPLE_TORQUE, W_SAMPLE_LATERAL = _slots.take(3)
# tone wheels: the tracker's omega'; the largest slip braking, fit confirmed, its peak
W_SAMPLE_ACCEL, W_SEEN_SLIP, W_CONFIRMED, W_FIT_PEAK = _slots.take(4)
W_PREVIOUS_OMEGA, W_PREVIOUS_SLIP, W_PREVIOUS_SPEED, W_PREVIOUS_LOAD = _slots.take(4)
WHEEL_STATE = _slots.layout("W_")

# the scalar state g
_slots = Slots(globals())
G_AX, G_AY = _slots.take(2)  # estimated a_x, a_y (lagged)
G_PREVIOUS_VX, G_PREVIOUS_VY, G_HAS_PREVIOUS_TWIST = _slots.take(3)
G_YAW_ACCELERATION, G_PREVIOUS_YAW_RATE, G_HAS_PREVIOUS_YAW_RATE = _slots.take(3)
G_SPLIT_TIME_FRONT, G_SPLIT_TIME_REAR = _slots.take(2)  # time since split-mu, or NOT_SPLIT
G_STEP_INDEX, G_SOLVED, G_HAS_GAINS = _slots.take(3)
G_HAS_SAMPLE, G_SAMPLE_SOLVE, G_HAS_PREVIOUS_SAMPLE = _slots.take(3)
SCALAR_STATE = _slots.layout("G_")

# the measured twist, an input of step()
_slots = Slots(globals())
TWIST_VX, TWIST_VY, TWIST_YAW_RATE = _slots.take(3)  # v_x, v_y (m/s), r (rad/s), base_link
TWIST_AX, TWIST_AY = _slots.take(2)  # the IMU's a_x, a_y (m/s^2), used when C_IMU_ACCEL
TWIST = _slots.layout("TWIST_")

C_SIZE, W_ROWS, G_SIZE = CONFIG.size, WHEEL_STATE.size, SCALAR_STATE.size
NOT_SPLIT = -1.0  # G_SPLIT_TIME_*: split-mu not (yet) detected on that axle


@njit(cache=True)
def _curve_row(c, g, has_fit, i):
    """Which curve wheel i uses: 4 = the given surface, 0..3 a wheel's fit, -1 none yet.
    While the car corners a front wheel takes the fit of the rear wheel on its side."""
    if c[C_TARGET_MODE] == TARGET_SURFACE_PEAK:
        return 4
    if i < 2 and abs(g[G_AY]) > c[C_SHARED_AY] and has_fit[i + 2]:
        return i + 2
    return i if has_fit[i] else -1


@njit(cache=True)
def _confirmed_row(c, w, curves, row, i, speed, refresh):
    """``row``, or -1 until wheel i's slip has reached its fit's peak lambda* and at least
    ``C_CONFIRM_PEAK`` (latched until the fit restarts; 0: off): noisy
    samples from below the peak (the brake ramp) put it anywhere, as low as 1-2 % slip,
    and a wheel regulated there never shows it wrong.  Until then the fixed target takes
    the wheel over it."""
    if c[C_CONFIRM_PEAK] == 0.0 or row < 0 or row > 3 or w[W_CONFIRMED, row] > 0.0:
        return row
    if refresh or w[W_FIT_PEAK, row] == 0.0:
        f = curves[row]
        w[W_FIT_PEAK, row] = curve_peak(f[0], f[1], f[2], f[3], speed, 0.1)[0]
    if w[W_SEEN_SLIP, i] >= max(w[W_FIT_PEAK, row], c[C_CONFIRM_PEAK]):
        w[W_CONFIRMED, row] = 1.0
        return row
    return -1


@njit(cache=True)
def scheduled_gains(c, speed, pole, out, i, spin=0.0):
    """Scheduled (K_p, K_i, K_d) of wheel i into ``out`` (rows W_KP, W_KI, W_KD).  With
    tone wheels (``C_DELAY_TEETH`` > 0) the ultimate point is that of the loop behind the
    reading's delay d = C_DELAY_TEETH theta_t / omega (``spin`` omega, rad/s)."""
    kp, ki, kd = c[C_KP], c[C_KI], c[C_KD]
    if c[C_HAS_REFERENCE] == 0.0 or c[C_SCHEDULE] == SCHEDULE_NONE:
        out[W_KP, i], out[W_KI, i], out[W_KD, i] = kp, ki, kd
        return
    v = max(speed, c[C_V_ON], c[C_V_MIN])
    if c[C_SCHEDULE] == SCHEDULE_SPEED:
        s = min(v / c[C_REF_SPEED], c[C_MAX_SCALE])
        out[W_KP, i], out[W_KI, i], out[W_KD, i] = s * kp, s * ki, s * kd
        return
    b = c[C_RW] / (c[C_IW] * v)
    # past the peak (a < 0) the peak's gains hold: the schedule follows the stable side
    if c[C_DELAY_TEETH] > 0.0:
        # reading: mean over a tooth interval theta_t / omega (half of it), held until the
        # next edge (half on average): K_cr and the bandwidth fall as the wheel slows
        delay = c[C_DELAY_TEETH] * c[C_TOOTH] / max(spin, 0.5 * v / c[C_RW])
        k_cr, p_cr = delayed_ultimate(b, max(pole, 0.0), c[C_TAU], c[C_H], delay)
    else:
        k_cr, p_cr = loop_ultimate(b, max(pole, 0.0), c[C_TAU], c[C_H])
    if not math.isfinite(k_cr):  # no ultimate gain: hold the bench's gains
        out[W_KP, i], out[W_KI, i], out[W_KD, i] = kp, ki, kd
        return
    sk = min(k_cr / c[C_K_REF], c[C_MAX_SCALE] * v / c[C_REF_SPEED])
    st = p_cr / c[C_P_REF]
    # K_p ~ K_cr, K_i = K_p / T_i ~ K_cr / P_cr, K_d = K_p T_d ~ K_cr P_cr
    out[W_KP, i], out[W_KI, i], out[W_KD, i] = sk * kp, sk / st * ki, sk * st * kd


@njit(cache=True)
def _lateral_demand(c, w, g, vx, vy, yaw_rate, loads):
    """Lateral force and lateral slip of each tyre for the measured motion."""
    h = c[C_H]
    if g[G_HAS_PREVIOUS_YAW_RATE] > 0.0:
        raw = (yaw_rate - g[G_PREVIOUS_YAW_RATE]) / h
        a = h / (h + c[C_LOAD_FILTER])
        g[G_YAW_ACCELERATION] += a * (raw - g[G_YAW_ACCELERATION])
    g[G_PREVIOUS_YAW_RATE] = yaw_rate
    g[G_HAS_PREVIOUS_YAW_RATE] = 1.0
    f = w[W_FORCE]
    moment = c[C_HALF_TRACK] * ((f[0] + f[2]) - (f[1] + f[3]))
    ay = g[G_AY]
    front = (c[C_MASS] * ay * c[C_LR] + c[C_IZZ] * g[G_YAW_ACCELERATION] - moment) / c[C_L]
    rear = c[C_MASS] * ay - front
    u_min = max(vx, c[C_V_MIN])
    for axle in range(2):
        total = front if axle == 0 else rear
        i, j = 2 * axle, 2 * axle + 1
        ci = max(w[W_PEAK_MU, i], 1e-3) * loads[i]
        cj = max(w[W_PEAK_MU, j], 1e-3) * loads[j]
        w[W_LATERAL_FORCE, i] = total * ci / (ci + cj)
        w[W_LATERAL_FORCE, j] = total * cj / (ci + cj)
    for i in range(4):
        xi, yi = c[C_WHEEL_X + i], c[C_WHEEL_Y + i]
        if xi < 0.0:  # rear: kinematic
            w[W_LATERAL_SLIP, i] = abs(vy + yaw_rate * xi) / max(vx - yaw_rate * yi, u_min)
        else:  # front: force ratio of the combined-slip model
            fx = w[W_FORCE, i]
            w[W_LATERAL_SLIP, i] = 0.0
            if fx > 0.0:
                w[W_LATERAL_SLIP, i] = min(
                    abs(w[W_LATERAL_FORCE, i]) * w[W_SLIP, i] / (c[C_KY] * fx),
                    c[C_MAX_LATERAL_SLIP],
                )


@njit(cache=True)
def _update_loads(c, g, twist, loads):
    """F_z of each wheel from the static loads and the measured, lagged a_x and a_y."""
    vx, vy, yaw_rate = twist[TWIST_VX], twist[TWIST_VY], twist[TWIST_YAW_RATE]
    h = c[C_H]
    if c[C_IMU_ACCEL] > 0.0:  # an accelerometer's reading, not a differentiated estimate
        ax, ay = twist[TWIST_AX], twist[TWIST_AY]
    elif g[G_HAS_PREVIOUS_TWIST] == 0.0:
        ax, ay = 0.0, vx * yaw_rate
        g[G_AY] = ay
    else:
        ax = (vx - g[G_PREVIOUS_VX]) / h - yaw_rate * vy
        ay = (vy - g[G_PREVIOUS_VY]) / h + yaw_rate * vx
    g[G_PREVIOUS_VX], g[G_PREVIOUS_VY], g[G_HAS_PREVIOUS_TWIST] = vx, vy, 1.0
    decay = c[C_LOAD_DECAY]
    g[G_AX] = ax + (g[G_AX] - ax) * decay
    g[G_AY] = ay + (g[G_AY] - ay) * decay
    pitch = c[C_MASS] * g[G_AX] * c[C_CG_HEIGHT] / c[C_L]
    front, rear = c[C_STATIC_FRONT] - pitch, c[C_STATIC_REAR] + pitch
    lateral = c[C_MASS] * g[G_AY] * c[C_CG_HEIGHT] / c[C_TRACK]
    # floor 1 N: the force coefficient estimate divides by it
    wheel_loads(front, rear, lateral, c[C_ROLL_SHARE], 1.0, loads)


@njit(cache=True)
def _target(c, w, curves, row, i, speed, refresh):
    """Slip target of wheel i: the peak of its curve (or the fixed target), on the
    friction circle of its lateral slip in integrated mode; never below C_MIN_PEAK."""
    if row >= 0 and refresh:
        w[W_PEAK_SLIP, i], w[W_PEAK_MU, i] = curve_peak(
            curves[row, 0], curves[row, 1], curves[row, 2], curves[row, 3], speed, w[W_PEAK_SLIP, i]
        )
    if c[C_TARGET_MODE] == TARGET_FIXED or row < 0:
        peak = c[C_TARGET_SLIP]
    else:
        # no tyre peaks below about 2 % (ice): a fit that says so is noise
        peak = max(w[W_PEAK_SLIP, i] * (1.0 - c[C_PEAK_MARGIN]), c[C_MIN_PEAK])
    if c[C_INTEGRATED] == 0.0 or c[C_LATERAL_REDUCTION] <= 0.0:
        return peak
    sy = w[W_LATERAL_SLIP, i]
    floor = c[C_LATERAL_FLOOR] * peak  # squared as a product: x ** 2 may differ interpreted
    circle = math.sqrt(max(peak * peak - sy * sy, floor * floor))
    return max(peak + c[C_LATERAL_REDUCTION] * (circle - peak), c[C_MIN_PEAK])


@njit(cache=True)
def _shape_split_mu(c, w, g, commands, speed):
    """Yaw-moment build-up and limitation on split-mu (modified individual regulation,
    :mod:`.slip`)."""
    h = c[C_H]
    taper = 1.0
    if speed < c[C_RECOVERY_SPEED]:
        taper = max(speed, 0.0) / c[C_RECOVERY_SPEED]
    for axle in range(2):
        left, right = 2 * axle, 2 * axle + 1
        limit = c[C_MAX_SIDE] if axle == 0 else c[C_REAR_SIDE]
        clock = G_SPLIT_TIME_FRONT if axle == 0 else G_SPLIT_TIME_REAR
        if commands[left] < commands[right]:
            low, high = left, right
        else:
            low, high = right, left
        if g[clock] == NOT_SPLIT:
            if w[W_ACTIVE, low] > 0.0 and commands[high] > c[C_SPLIT_RATIO] * max(
                commands[low], 1.0
            ):
                g[clock] = 0.0
            else:
                continue
        g[clock] += h
        bound = limit * taper + c[C_RECOVERY_SIDE] * (1.0 - taper)
        difference = min(c[C_YAW_TORQUE_RATE] * g[clock], bound)
        if commands[high] > commands[low] + difference:
            commands[high] = commands[low] + difference


@njit(cache=True)
def step(c, w, g, curves, has_fit, omega, accel, twist, requests, slip_out, command_out):
    """One control period: wheel slip and brake torque command of FL, FR, RL, RR into
    ``slip_out`` and ``command_out``, from the wheel speeds ``omega`` (rad/s; ``accel``
    their rate of change, rad/s^2, used by the fit when ``C_SMOOTH_ACCEL``), the
    ``twist`` (:data:`TWIST`) and the driver's ``requests`` (N m).  ``curves`` holds the
    four wheels' fits (rows 0-3, valid where ``has_fit``) and the given surface (row 4)."""
    vx, vy, yaw_rate = twist[TWIST_VX], twist[TWIST_VY], twist[TWIST_YAW_RATE]
    rw, iw, h = c[C_RW], c[C_IW], c[C_H]
    speeds = np.empty(4)
    for i in range(4):
        u = vx - yaw_rate * c[C_WHEEL_Y + i]
        slip_out[i] = (u - omega[i] * rw) / max(u, c[C_V_MIN])
        speeds[i] = u
    if c[C_ABS] == 0.0:
        for i in range(4):
            command_out[i] = requests[i]
            w[W_LAST_COMMAND, i] = requests[i]
            w[W_TARGET, i] = c[C_TARGET_SLIP]
        return
    loads = np.empty(4)
    _update_loads(c, g, twist, loads)
    for i in range(4):
        w[W_SLIP, i] = slip_out[i]
        if not has_fit[i]:
            if w[W_CONFIRMED, i] > 0.0:  # the fit restarted: its peak must be reached anew
                w[W_SEEN_SLIP, i] = 0.0
            w[W_CONFIRMED, i] = 0.0
            w[W_FIT_PEAK, i] = 0.0
        if requests[i] <= 0.0:
            w[W_SEEN_SLIP, i] = 0.0
        elif slip_out[i] > w[W_SEEN_SLIP, i]:
            w[W_SEEN_SLIP, i] = slip_out[i]
    _lateral_demand(c, w, g, vx, vy, yaw_rate, loads)
    for i in range(4):  # this period's response, for learn()
        w[W_SAMPLE_OMEGA, i] = omega[i]
        w[W_SAMPLE_SLIP, i] = slip_out[i]
        w[W_SAMPLE_SPEED, i] = speeds[i]
        w[W_SAMPLE_LOAD, i] = loads[i]
        w[W_SAMPLE_TORQUE, i] = w[W_MEAN_TORQUE, i]
        w[W_SAMPLE_LATERAL, i] = w[W_LATERAL_SLIP, i]
        w[W_SAMPLE_ACCEL, i] = accel[i]
    g[G_HAS_SAMPLE] = 1.0
    g[G_SAMPLE_SOLVE] = 1.0 if int(g[G_STEP_INDEX]) % int(c[C_SOLVE_EVERY]) == 0 else 0.0
    g[G_STEP_INDEX] += 1.0
    spin_down = iw * max(-g[G_AX], 0.0) / rw
    # peaks, poles and scheduled gains move slowly: refreshed with the fit
    refresh = g[G_HAS_GAINS] == 0.0 or g[G_SOLVED] > 0.0
    g[G_SOLVED] = 0.0
    for i in range(4):
        v = speeds[i] if speeds[i] > 0.0 else 0.0
        row = _confirmed_row(c, w, curves, _curve_row(c, g, has_fit, i), i, v, refresh)
        target = _target(c, w, curves, row, i, v, refresh)
        w[W_TARGET, i] = target
        pole = c[C_REF_POLE]
        if row < 0:
            w[W_HAS_FEEDFORWARD, i] = 0.0
            w[W_FEEDFORWARD, i] = 0.0
        else:
            c1, c2, c3, c4 = curves[row, 0], curves[row, 1], curves[row, 2], curves[row, 3]
            sy = w[W_LATERAL_SLIP, i]
            w[W_HAS_FEEDFORWARD, i] = 1.0
            w[W_FEEDFORWARD, i] = c[C_FF_GAIN] * (
                combined_fx(c1, c2, c3, c4, target, sy, v) * loads[i] * rw
                + spin_down * (1.0 - target)
            )
            if refresh:
                d = 1e-5
                lo = target - d if target > d else 0.0
                slope = (
                    combined_fx(c1, c2, c3, c4, target + d, sy, v)
                    - combined_fx(c1, c2, c3, c4, lo, sy, v)
                ) / (target + d - lo)
                pole = rw * rw * loads[i] * slope / (iw * max(v, c[C_V_MIN]))
        if refresh:
            scheduled_gains(c, speeds[i], pole, w, i, omega[i])
    g[G_HAS_GAINS] = 1.0
    wanted = np.empty(4)
    t_max = c[C_T_MAX]
    for i in range(4):
        request = max(requests[i], 0.0)
        error = w[W_TARGET, i] - slip_out[i]
        ff = w[W_FEEDFORWARD, i]
        has_ff = w[W_HAS_FEEDFORWARD, i] > 0.0
        run_pid = False
        if vx < c[C_V_ON] or request <= 0.0:
            w[W_ACTIVE, i] = 0.0
            command = request
        elif w[W_ACTIVE, i] == 0.0:
            if error <= 0.0 or (has_ff and request >= ff):
                # the PID takes over from here, bumplessly
                w[W_ACTIVE, i] = 1.0
                w[W_ACTIVE_TIME, i] = 0.0
                w[W_DERIVATIVE, i] = 0.0
                w[W_LAST_ERROR, i] = error
                w[W_HAS_LAST_ERROR, i] = 1.0
                w[W_INTEGRAL, i] = min(w[W_LAST_COMMAND, i], request) - ff - w[W_KP, i] * error
                run_pid = True
            command = request
        else:
            run_pid = True
            command = request
        if run_pid:
            previous = w[W_LAST_ERROR, i] if w[W_HAS_LAST_ERROR, i] > 0.0 else error
            command, w[W_INTEGRAL, i], w[W_DERIVATIVE, i] = pid_update(
                w[W_INTEGRAL, i],
                w[W_DERIVATIVE, i],
                previous,
                error,
                0.0,
                request,
                1.0,
                ff,
                w[W_KP, i],
                w[W_KI, i],
                w[W_KD, i],
                c[C_DERIVATIVE_FILTER],
                h,
                -ff - t_max,
                t_max - ff,
            )
            w[W_LAST_ERROR, i] = error
            w[W_HAS_LAST_ERROR, i] = 1.0
        if w[W_ACTIVE, i] > 0.0:
            w[W_ACTIVE_TIME, i] += h
        command_out[i] = command
        wanted[i] = command
    if c[C_INTEGRATED] > 0.0:
        _shape_split_mu(c, w, g, command_out, vx)
    step_nm = c[C_RATE_STEP]
    for i in range(4):
        # never more than the driver asks for, never faster than the actuator can follow
        last = w[W_LAST_COMMAND, i]
        request = max(requests[i], 0.0)
        limited = min(max(min(max(command_out[i], last - step_nm), last + step_nm), 0.0), request)
        if w[W_ACTIVE, i] > 0.0 and limited != wanted[i] and c[C_RATE_TRACKING] > 0.0:
            w[W_INTEGRAL, i] += limited - wanted[i]  # back-calculation: continue from what was sent
        command_out[i] = limited
    for i in range(4):
        w[W_ACTUATOR_TORQUE, i], w[W_MEAN_TORQUE, i] = actuator_step(
            w[W_ACTUATOR_TORQUE, i], command_out[i], c[C_TAU], c[C_ACTUATOR_RATE], t_max, h
        )
        w[W_LAST_COMMAND, i] = command_out[i]


@njit(cache=True)
def learn(c, w, g, s11, s12, s1y, s22, s2y, syy, weight, grid, fitted, has_fit, resets, residual):
    """Feed the last period's response (stored by :func:`step`) to the surface fits, and
    refit when it is due: the measured force coefficient F_x / F_z of each wheel from its
    spin balance, at the period's mean slip and wheel speed."""
    if g[G_HAS_SAMPLE] == 0.0:
        return
    g[G_HAS_SAMPLE] = 0.0
    if g[G_HAS_PREVIOUS_SAMPLE] > 0.0:
        h, rw, iw = c[C_H], c[C_RW], c[C_IW]
        sample = np.empty((5, 4))
        for i in range(4):
            torque = w[W_SAMPLE_TORQUE, i]
            if c[C_SMOOTH_ACCEL] > 0.0:
                # tone wheels: two jittered readings' difference over one period is mostly
                # noise (tens of per cent of F_x); the tracker's omega' averages it
                force = (torque + iw * w[W_SAMPLE_ACCEL, i]) / rw
            else:
                force = (torque + iw * (w[W_SAMPLE_OMEGA, i] - w[W_PREVIOUS_OMEGA, i]) / h) / rw
            w[W_FORCE, i] = force
            sample[0, i] = 0.5 * (w[W_SAMPLE_SLIP, i] + w[W_PREVIOUS_SLIP, i])
            sample[1, i] = w[W_SAMPLE_LATERAL, i]
            sample[2, i] = 0.5 * (w[W_SAMPLE_SPEED, i] + w[W_PREVIOUS_SPEED, i])
            sample[3, i] = force / (0.5 * (w[W_SAMPLE_LOAD, i] + w[W_PREVIOUS_LOAD, i]))
            sample[4, i] = 1.0 if (torque > 0.0 and w[W_SAMPLE_SPEED, i] > c[C_V_ON]) else 0.0
            if c[C_FIT_MIN_SPEED] > 0.0 and w[W_SAMPLE_SPEED, i] < c[C_FIT_MIN_SPEED]:
                # tooth intervals of several periods: omega' lags; the fit holds (C4 on)
                sample[4, i] = -1.0
        _add_samples(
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
            c[C_FIT_C4],
            c[C_FIT_DECAY],
            c[C_FIT_MIN_SLIP],
            c[C_FIT_RESET_ERROR],
            c[C_FIT_MIN_WEIGHT],
            c[C_FIT_RESET_DECAY],
        )
    for i in range(4):
        w[W_PREVIOUS_OMEGA, i] = w[W_SAMPLE_OMEGA, i]
        w[W_PREVIOUS_SLIP, i] = w[W_SAMPLE_SLIP, i]
        w[W_PREVIOUS_SPEED, i] = w[W_SAMPLE_SPEED, i]
        w[W_PREVIOUS_LOAD, i] = w[W_SAMPLE_LOAD, i]
    g[G_HAS_PREVIOUS_SAMPLE] = 1.0
    if g[G_SAMPLE_SOLVE] > 0.0:
        _solve_fits(
            s11,
            s12,
            s1y,
            s22,
            s2y,
            syy,
            weight,
            grid,
            c[C_FIT_LOG_STEP],
            c[C_FIT_C4],
            c[C_FIT_MIN_WEIGHT],
            fitted,
            has_fit,
        )
        g[G_SOLVED] = 1.0
