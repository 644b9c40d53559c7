"""Wheel-slip control: slip estimate, surface estimate, slip target and one PID per wheel
(docs/model.md section 7).

Slip estimate of wheel i from its measured spin and the wheel-centre speed that the
estimated vehicle speed and the measured yaw rate give (:mod:`.speed_estimator`; the
controller never reads the ground truth; the steer angle's cosine is dropped, < 0.1 %)::

    u_i = v_x - r y_i,     lambda_i = (u_i - omega_i r_w) / max(u_i, v_eps)

Surface estimate (:mod:`.estimator`): each wheel's measured tyre force F_x = (T - I_w
omega') / r_w over its estimated load, fitted with the combined-slip Burckhardt curve
(docs/model.md section 3) at the resultant slip s = hypot(lambda, s_y).  The lateral slip
s_y of a rear wheel is kinematic, (v_y - l_r r) / u; a front wheel's depends on the steer
angle, which this controller is not given, so it comes from the force ratio of the
combined-slip model, s_y = lambda F_y / (k_y F_x), with the lateral force F_y that the
measured motion needs (below).

Slip target (``slip.target_mode``): ``fixed`` lambda_ref; ``surface_peak`` lambda*(v) of
the surface the controller is told; ``estimated_peak`` lambda*(v) of the fitted curve --
less ``peak_margin`` of it.

Torque, per wheel::

    T_cmd = min(request, T_ff + PID(lambda_ref - lambda)),
    T_ff  = mu(s_ref, v) (lambda_ref / s_ref) F_z r_w + I_w |a_x| (1 - lambda_ref) / r_w

T_ff is the torque that holds the wheel at the target on the estimated (or given)
curve with the estimated load: the PID only trims.  ABS only ever releases (never more
than the driver's request), and the command never changes faster than the actuator's
rate limit (no chatter; the PID's integral follows what was sent).  Until a wheel has
a fitted curve, its PID takes over, bumplessly, when its slip first reaches the target.
Below ``activation_speed_mps`` braking is conventional again.

Gains: ``kp_nm``, ``ki_nmps``, ``kd_nms`` hold at the reference operating point of the
tuning bench (speed ``gain_reference_speed_mps``, wheel pole ``gain_reference_pole_per_s``).
``gain_schedule`` ``speed`` scales them with v / v_ref (the slip loop's gain is
r_w / (I_w v)); ``speed_surface`` keeps the tuning rule's ratios at every operating
point: K_p with K_cr(v, a) / K_cr,ref and T_i, T_d with P_cr(v, a) / P_cr,ref, where a =
r_w^2 F_z dmu/dlambda / (I_w v) is the wheel's pole on the estimated surface at the target
(:class:`.tuning.LinearLoop`).

AB-GS coordination (mode ``integrated``, docs/model.md section 7.8):

* Lateral demand: the lateral force each axle needs for the measured motion,
  F_yf = (m a_y l_r + I_zz r' - M_b) / L and F_yr = m a_y - F_yf, where M_b is the yaw
  moment of the estimated braking forces; shared between an axle's wheels by their
  friction capacity mu* F_z.  A wheel's longitudinal target then sits on the friction
  circle, s_x = sqrt(lambda*^2 - s_y^2) (never below ``lateral_target_floor`` lambda*):
  the resultant slip stays at the peak, and the share of it that the lateral force needs
  is left to it (``lateral_target_reduction`` weighs this in, 1 = all of it).
* Split-mu (modified individual regulation), the yaw moment's build-up and limit: an
  axle is split once its low side is under ABS and the high side's torque exceeds
  ``split_mu_ratio`` times the low side's (latched from then on).  The high side may
  then exceed the low side by at most ``yaw_moment_torque_rate_nmps`` times the time
  since, up to ``max_side_difference_nm`` on the front axle and
  ``rear_side_difference_nm`` on the rear (a rear close to select-low keeps the lateral
  force that holds the yaw moment).  Below ``recovery_speed_mps`` both limits shrink in
  proportion to the speed, towards ``recovery_side_difference_nm``, so the heading can
  come back before the stop.

The per-period work is compiled (:mod:`.slip_kernel`, :mod:`abgs_ros.jit`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..model.params import Config
from ..model.tyre import Surface
from . import slip_kernel as k
from .estimator import Curve, CurveFits
from .modes import Mode
from .speed_estimator import SpeedEstimator
from .tuning import LinearLoop
from .wheel_speed_filter import WheelSpeedFilter

_TARGET_MODES = {
    "fixed": k.TARGET_FIXED,
    "surface_peak": k.TARGET_SURFACE_PEAK,
    "estimated_peak": k.TARGET_ESTIMATED_PEAK,
}
_WARM = False  # the kernels are compiled in this process

_SCHEDULES = {
    "none": k.SCHEDULE_NONE,
    "speed": k.SCHEDULE_SPEED,
    "speed_surface": k.SCHEDULE_SPEED_SURFACE,
}


#: ABS hands back to conventional braking this many times above the tone wheels' speed
#: floor (2.9 m/s): near the floor a wheel's reading is 0 (no edge within the timeout)
#: or so sparse that its slip is a guess, and a speed estimate a few cm/s high is
#: several % of slip there; releasing on that let the car crawl at 1.5-2.5 m/s with
#: the pedal down (twice the floor was not enough: mu_jump, brake_in_turn_wet)
SPEED_FLOOR_MARGIN = 2.0


def activation_speed(config: Config) -> float:
    """v_on: ``slip.activation_speed_mps``, and with tone wheels (realistic sensing) no
    less than SPEED_FLOOR_MARGIN times their speed floor r_w theta_t / timeout."""
    v_on = config.slip.activation_speed_mps
    s = config.sensing
    if not s.realistic:
        return v_on
    floor = config.vehicle.wheel_radius_m * 2.0 * math.pi / s.tone_wheel_teeth
    return max(v_on, SPEED_FLOOR_MARGIN * floor / s.tone_wheel_timeout_s)


def controller_parameters(config: Config, mode: Mode, fits: CurveFits) -> dict:
    """The values of the kernel's configuration (:data:`.slip_kernel.CONFIG`) by name."""
    p, v, a = config.slip, config.vehicle, config.actuator
    h = config.sim.control_period_s
    k_ref = p_ref = 0.0
    if p.gain_reference_speed_mps > 0.0:  # the gain schedule's reference: the tuning bench's loop
        b_ref = v.wheel_radius_m / (v.wheel_inertia_kgm2 * p.gain_reference_speed_mps)
        loop = LinearLoop(b_ref, p.gain_reference_pole_per_s, a.time_constant_s, h)
        k_ref, p_ref = loop.ultimate()
    positions = v.wheel_positions()
    return {
        "RW": v.wheel_radius_m,
        "IW": v.wheel_inertia_kgm2,
        "MASS": v.mass_kg,
        "IZZ": v.yaw_inertia_kgm2,
        "LR": v.cg_to_rear_axle_m,
        "L": v.wheelbase_m,
        "HALF_TRACK": v.track_width_m / 2.0,
        "KY": config.tyre.lateral_force_factor,
        "V_MIN": config.tyre.min_slip_speed_mps,
        "RATE_STEP": a.rate_limit_nmps * h,
        "H": h,
        "TARGET_MODE": _TARGET_MODES[p.target_mode],
        "TARGET_SLIP": p.target_slip,
        "PEAK_MARGIN": p.peak_margin,
        "KP": p.kp_nm,
        "KI": p.ki_nmps,
        "KD": p.kd_nms,
        "DERIVATIVE_FILTER": p.derivative_filter_s,
        "SCHEDULE": _SCHEDULES[p.gain_schedule],
        "REF_SPEED": p.gain_reference_speed_mps,
        "MAX_SCALE": p.gain_schedule_max_scale,
        "FF_GAIN": p.feedforward_gain,
        "RATE_TRACKING": float(p.rate_limit_tracking),
        "V_ON": activation_speed(config),
        "LATERAL_REDUCTION": p.lateral_target_reduction,
        "LATERAL_FLOOR": p.lateral_target_floor,
        "SPLIT_RATIO": p.split_mu_ratio,
        "YAW_TORQUE_RATE": p.yaw_moment_torque_rate_nmps,
        "MAX_SIDE": p.max_side_difference_nm,
        "REAR_SIDE": p.rear_side_difference_nm,
        "RECOVERY_SPEED": p.recovery_speed_mps,
        "RECOVERY_SIDE": p.recovery_side_difference_nm,
        "LOAD_FILTER": p.estimator_load_filter_s,
        "MAX_LATERAL_SLIP": p.estimator_max_lateral_slip,
        "SHARED_AY": p.estimator_shared_lateral_accel_mps2,
        "SOLVE_EVERY": max(1, int(round(p.estimator_update_period_s / h))),
        "ABS": float(mode.abs),
        "INTEGRATED": float(mode.integrated),
        "HAS_REFERENCE": float(p.gain_reference_speed_mps > 0.0),
        "K_REF": k_ref,
        "P_REF": p_ref,
        "TAU": a.time_constant_s,
        "ACTUATOR_RATE": a.rate_limit_nmps,
        "T_MAX": a.max_torque_nm,
        "LOAD_DECAY": math.exp(-h / p.estimator_load_filter_s),
        # static axle loads m g l_r / L and m g l_f / L
        "STATIC_FRONT": v.mass_kg * v.gravity_mps2 * v.cg_to_rear_axle_m / v.wheelbase_m,
        "STATIC_REAR": v.mass_kg * v.gravity_mps2 * v.cg_to_front_axle_m / v.wheelbase_m,
        "ROLL_SHARE": p.estimator_front_roll_share,
        "CG_HEIGHT": v.cg_height_m,
        "TRACK": v.track_width_m,
        "REF_POLE": p.gain_reference_pole_per_s,
        "FIT_C4": fits.c4,
        "FIT_DECAY": fits.decay,
        "FIT_MIN_SLIP": fits.min_slip,
        "FIT_RESET_ERROR": fits.reset_error,
        "FIT_MIN_WEIGHT": fits.min_weight,
        "FIT_LOG_STEP": fits.log_step,
        "FIT_RESET_DECAY": fits.reset_decay,
        "WHEEL_X": [xi for xi, _ in positions],
        "WHEEL_Y": [yi for _, yi in positions],
        **_sensing_adaptations(config),
    }


def _sensing_adaptations(config: Config) -> dict:
    """The kernel's values for the sensors' adaptations (docs/model.md section 11.4): with
    ideal sensing all off, so that its arithmetic is the perfect-sensor design's."""
    p, realistic = config.slip, config.sensing.realistic
    return {
        "DELAY_TEETH": p.sensor_delay_teeth if realistic else 0.0,
        "TOOTH": 2.0 * math.pi / config.sensing.tone_wheel_teeth,
        "SMOOTH_ACCEL": float(realistic),
        "CONFIRM_PEAK": p.peak_confirm_slip if realistic else 0.0,
        "IMU_ACCEL": float(realistic),
        "MIN_PEAK": p.min_peak_slip if realistic else 0.0,
        "FIT_MIN_SPEED": p.estimator_min_speed_mps if realistic else 0.0,
    }


class SlipController:
    """Four wheel-slip PIDs.  ``step`` is called once per control period.

    The parameters by name from the configuration, packed once into the arrays that
    :mod:`.slip_kernel` (where the per-period work is) runs on; lists in and out."""

    def __init__(self, config: Config, mode: str, surface: Surface | None = None):
        self.mode = Mode(mode)
        p = config.slip
        self.surface = surface  # known surface, used by target_mode surface_peak
        if p.target_mode == "surface_peak" and surface is None:
            raise ValueError("slip.target_mode surface_peak needs the surface")
        self.known_curve = (
            None
            if surface is None
            else Curve(
                surface.scale * surface.c1, surface.c2, surface.scale * surface.c3, surface.c4
            )
        )
        # rows 0-3: each wheel's fit; row 4: the given surface
        self.curves = np.zeros((5, 4))
        if self.known_curve is not None:
            kc = self.known_curve
            self.curves[4] = (kc.c1, kc.c2, kc.c3, kc.c4)
        self.fits = CurveFits(config, fitted=self.curves[:4])
        self.config_vector = k.CONFIG.pack(controller_parameters(config, self.mode, self.fits))
        self.wheel_state = w = np.zeros((k.W_ROWS, 4))
        w[k.W_TARGET] = p.target_slip
        w[k.W_PEAK_SLIP] = p.target_slip
        w[k.W_PEAK_MU] = config.steering.assumed_mu  # until a wheel has a fit
        self.state = g = np.zeros(k.G_SIZE)
        g[k.G_SPLIT_TIME_FRONT] = g[k.G_SPLIT_TIME_REAR] = k.NOT_SPLIT
        self.targets = [p.target_slip] * 4
        self._omega, self._twist, self._request = np.zeros(4), np.zeros(k.TWIST.size), np.zeros(4)
        self._slip = np.zeros(4)
        self._command = np.zeros(4)
        self.speed_estimator = SpeedEstimator(config)
        self.wheel_speed_filter = WheelSpeedFilter(config)
        #: (v_x, v_y, r) the last step estimated (m/s, m/s, rad/s), published for the
        #: steering controller and the recorder
        self.estimate: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the kernels now, on copies of the state:
        the first control period must not pay for it (the graph's plant gives a
        controller ``plant.fallback_timeout_s`` per step)."""
        global _WARM
        if _WARM:
            return
        f = self.fits
        c, w, g = self.config_vector, self.wheel_state.copy(), self.state.copy()
        arrays = [a.copy() for a in f.arrays()]
        k.step(
            c,
            w,
            g,
            self.curves.copy(),
            arrays[9],  # has_fit
            np.full(4, 100.0),
            np.zeros(4),
            np.array([25.0, 0.0, 0.0, 0.0, 0.0]),
            np.full(4, 100.0),
            np.zeros(4),
            np.zeros(4),
        )
        k.learn(c, w, g, *arrays)
        _WARM = True

    @property
    def active(self) -> list[bool]:
        """Whether each wheel's PID is regulating (ABS active on it)."""
        return [bool(a) for a in self.wheel_state[k.W_ACTIVE]]

    def scheduled_gains(self, speed_mps: float, pole_per_s: float) -> tuple[float, float, float]:
        """(K_p, K_i, K_d) of the gain schedule at a wheel speed and wheel pole a (see above)."""
        out = np.zeros((k.W_ROWS, 1))
        k.scheduled_gains(self.config_vector, float(speed_mps), float(pole_per_s), out, 0)
        return float(out[k.W_KP, 0]), float(out[k.W_KI, 0]), float(out[k.W_KD, 0])

    def learn(self) -> None:
        """Feed the last step's sample to the surface fits (and refit every
        ``estimator_update_period_s``); what it learns is used from the next step on.

        ``step`` calls it first thing if nobody has; the node calls it right after
        publishing the command, so the estimator's work is off the lockstep's
        critical path.  Either way the numbers are the same."""
        f = self.fits
        k.learn(self.config_vector, self.wheel_state, self.state, *f.arrays())

    def step(
        self,
        wheel_speeds: Sequence[float],
        imu: Sequence[float],
        ground_velocity: Sequence[float] | None,
        brake_request_nm: Sequence[float],
        steering_angle_rad: float,
    ) -> tuple[list[float], list[float]]:
        """One control period: returns (wheel_slip, brake_torque_nm) for FL, FR, RL, RR.

        ``imu`` is (a_x, a_y, r) as measured; the vehicle's velocity is the speed
        estimator's (:attr:`estimate`), from these measurements only."""
        self.learn()
        self.estimate = vx, vy, yaw_rate = self.speed_estimator.step(
            wheel_speeds,
            (imu[0], imu[1]),
            imu[2],
            steering_angle_rad,
            ground_velocity,
            self._command,  # last period's torques: a wheel ABS released rolls freely
        )
        omega, measured, request = self._omega, self._twist, self._request
        # element by element: a slice assignment from a list costs twice as much here
        omega[0], omega[1], omega[2], omega[3] = self.wheel_speed_filter.step(wheel_speeds)
        measured[k.TWIST_VX], measured[k.TWIST_VY], measured[k.TWIST_YAW_RATE] = vx, vy, yaw_rate
        measured[k.TWIST_AX], measured[k.TWIST_AY] = imu[0], imu[1]
        request[0], request[1], request[2], request[3] = brake_request_nm
        k.step(
            self.config_vector,
            self.wheel_state,
            self.state,
            self.curves,
            self.fits.has_fit,
            omega,
            self.wheel_speed_filter.acceleration,
            measured,
            request,
            self._slip,
            self._command,
        )
        self.targets = self.wheel_state[k.W_TARGET].tolist()
        return self._slip.tolist(), self._command.tolist()
