"""Wheel-slip control: slip estimate, surface estimate, slip target and one PID per wheel
(MODEL.md section 7).

Slip estimate of wheel i from its spin and the wheel-centre speed that the vehicle
speed and yaw rate give (the steer angle's cosine is dropped, < 0.1 %)::

    u_i = v_x - r y_i,     lambda_i = (u_i - omega_i r_w) / max(u_i, v_eps)

Surface estimate (:mod:`.estimator`): each wheel's measured tyre force F_x = (T - I_w
omega') / r_w over its estimated load, fitted with the combined-slip Burckhardt curve
(MODEL.md section 3) at the resultant slip s = hypot(lambda, s_y).  The lateral slip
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

AB-GS coordination (mode ``integrated``, MODEL.md section 7):

* Lateral demand: the lateral force each axle needs for the measured motion,
  F_yf = (m a_y l_r + I_zz r' - M_b) / L and F_yr = m a_y - F_yf, where M_b is the yaw
  moment of the estimated braking forces; shared between an axle's wheels by their
  friction capacity mu* F_z.  A wheel's longitudinal target then sits on the friction
  circle, s_x = sqrt(lambda*^2 - s_y^2) (never below ``lateral_target_floor`` lambda*):
  the resultant slip stays at the peak, and the share of it that the lateral force needs
  is left to it (``lateral_target_reduction`` weighs this in, 1 = all of it).
* Split-mu (modified individual regulation): see :meth:`SlipController._shape_split_mu`.
"""
from __future__ import annotations

import math
from typing import Sequence

from ..model.params import Config
from ..model.tyre import Surface
from .estimator import ActuatorModel, Curve, CurveFits, LoadEstimator
from .modes import Mode
from .pid import PID
from .tuning import LinearLoop


def _fx(curve: Curve, sx: float, sy: float, speed: float) -> float:
    """Longitudinal force coefficient F_x / F_z at slip (sx, sy) on ``curve`` (combined slip)."""
    s = math.hypot(sx, sy)
    return curve.mu(s if s < 1.0 else 1.0, speed) * sx / s if s > 1e-9 else 0.0


class SlipController:
    """Four wheel-slip PIDs.  ``step`` is called once per control period."""

    def __init__(self, config: Config, mode: str, surface: Surface | None = None):
        self.mode = Mode(mode)
        self.params = p = config.slip
        v = config.vehicle
        a = config.actuator
        self.period_s = h = config.sim.control_period_s
        self.wheel_radius_m = r = v.wheel_radius_m
        self.wheel_inertia = v.wheel_inertia_kgm2
        self.positions = v.wheel_positions()
        self.lateral_offsets_m = [yi for _, yi in self.positions]
        self.mass, self.yaw_inertia = v.mass_kg, v.yaw_inertia_kgm2
        self.lf, self.lr, self.wheelbase = v.cg_to_front_axle_m, v.cg_to_rear_axle_m, v.wheelbase_m
        self.half_track = v.track_width_m / 2.0
        self.lateral_factor = config.tyre.lateral_force_factor
        self.min_speed_mps = config.tyre.min_slip_speed_mps
        self.gravity_mps2 = v.gravity_mps2
        self.assumed_mu = config.steering.assumed_mu
        self.rate_step_nm = a.rate_limit_nmps * h  # largest command change per period
        self.surface = surface  # known surface, used by target_mode surface_peak
        if p.target_mode == "surface_peak" and surface is None:
            raise ValueError("slip.target_mode surface_peak needs the surface")
        self.known_curve = None if surface is None else Curve(
            surface.scale * surface.c1, surface.c2, surface.scale * surface.c3, surface.c4)
        self.pids = [PID(p.kp_nm, p.ki_nmps, p.kd_nms, p.derivative_filter_s, h) for _ in range(4)]
        self.active = [False] * 4
        self.last_command = [0.0] * 4
        self.targets = [p.target_slip] * 4
        self.active_time_s = [0.0] * 4
        self.split_time_s: list[float | None] = [None, None]  # per axle, since split-mu was detected
        # estimation
        self.actuators = [ActuatorModel(a.time_constant_s, a.rate_limit_nmps, a.max_torque_nm, h) for _ in range(4)]
        self.mean_torque = [0.0] * 4
        self.load_estimator = LoadEstimator(config)
        self.fits = CurveFits(config)
        self.peak_slip = [p.target_slip] * 4
        self.peak_mu = [self.assumed_mu] * 4
        self.forces = [0.0] * 4           # estimated braking force F_x of the last period, N
        self.lateral_forces = [0.0] * 4   # lateral force the motion needs from each tyre, N
        self.lateral_slip = [0.0] * 4     # its s_y
        self.feedforward: list[float | None] = [None] * 4
        self.yaw_acceleration = 0.0
        self.solve_every = max(1, int(round(p.estimator_update_period_s / h)))
        self.step_index = 0
        self.gains: list | None = None  # scheduled (K_p, K_i, K_d) per wheel, refreshed with the fit
        self._previous: tuple | None = None
        self._previous_yaw_rate: float | None = None
        self._slip = [0.0] * 4
        self._sample: tuple | None = None  # this step's response, for learn()
        self._solved = False               # a refit since the last step: refresh the targets
        # gain schedule reference: the tuning bench's loop
        self.reference_speed = p.gain_reference_speed_mps
        self.reference_loop = None
        if p.gain_reference_speed_mps > 0.0:
            b_ref = r / (v.wheel_inertia_kgm2 * p.gain_reference_speed_mps)
            self.reference_loop = LinearLoop(b_ref, p.gain_reference_pole_per_s, a.time_constant_s, h).ultimate()

    # ------------------------------------------------------------ estimates
    def estimate_slip(self, wheel_speeds: Sequence[float], vx: float, yaw_rate: float) -> list[float]:
        out = []
        for omega, yi in zip(wheel_speeds, self.lateral_offsets_m):
            u = vx - yaw_rate * yi
            out.append((u - omega * self.wheel_radius_m) / max(u, self.min_speed_mps))
        return out

    def _lateral_demand(self, twist, loads) -> None:
        """Lateral force and lateral slip of each tyre for the measured motion (see above)."""
        vx, vy, yaw_rate = twist
        h = self.period_s
        if self._previous_yaw_rate is not None:
            raw = (yaw_rate - self._previous_yaw_rate) / h
            a = h / (h + self.params.estimator_load_filter_s)
            self.yaw_acceleration += a * (raw - self.yaw_acceleration)
        self._previous_yaw_rate = yaw_rate
        f = self.forces
        moment = self.half_track * ((f[0] + f[2]) - (f[1] + f[3]))
        ay = self.load_estimator.ay
        front = (self.mass * ay * self.lr + self.yaw_inertia * self.yaw_acceleration - moment) / self.wheelbase
        rear = self.mass * ay - front
        u_min = max(vx, self.min_speed_mps)
        for axle, total in ((0, front), (1, rear)):
            i, j = 2 * axle, 2 * axle + 1
            ci = max(self.peak_mu[i], 1e-3) * loads[i]
            cj = max(self.peak_mu[j], 1e-3) * loads[j]
            self.lateral_forces[i] = total * ci / (ci + cj)
            self.lateral_forces[j] = total * cj / (ci + cj)
        for i, (xi, yi) in enumerate(self.positions):
            if xi < 0.0:  # rear: kinematic
                self.lateral_slip[i] = abs(vy + yaw_rate * xi) / max(vx - yaw_rate * yi, u_min)
            else:         # front: force ratio of the combined-slip model
                fx = self.forces[i]
                self.lateral_slip[i] = 0.0
                if fx > 0.0:
                    self.lateral_slip[i] = min(abs(self.lateral_forces[i]) * self._slip[i] / (self.lateral_factor * fx),
                                               self.params.estimator_max_lateral_slip)

    def learn(self) -> None:
        """Feed the last step's sample to the surface fits (and refit every
        ``estimator_update_period_s``); what it learns is used from the next step on.

        ``step`` calls it first thing if nobody has; the node calls it right after
        publishing the command, so the estimator's work is off the lockstep's
        critical path.  Either way the numbers are the same."""
        if self._sample is None:
            return
        sample, self._sample = self._sample, None
        self._estimate(*sample)

    def _estimate(self, wheel_speeds, slip, speeds, loads, mean_torque, lateral_slip, solve) -> None:
        """Feed last period's response to the surface fits (one sample per wheel)."""
        if self._previous is not None:
            omega0, slip0, speeds0, loads0 = self._previous
            h, r, iw = self.period_s, self.wheel_radius_m, self.wheel_inertia
            v_on = self.params.activation_speed_mps
            coefficient, mean_slip, mean_speed, usable = [], [], [], []
            for i in range(4):
                force = (mean_torque[i] + iw * (wheel_speeds[i] - omega0[i]) / h) / r
                self.forces[i] = force
                coefficient.append(force / (0.5 * (loads[i] + loads0[i])))
                mean_slip.append(0.5 * (slip[i] + slip0[i]))
                mean_speed.append(0.5 * (speeds[i] + speeds0[i]))
                usable.append(mean_torque[i] > 0.0 and speeds[i] > v_on)
            self.fits.add(mean_slip, lateral_slip, mean_speed, coefficient, usable)
        self._previous = (list(wheel_speeds), list(slip), list(speeds), list(loads))
        if solve:
            self.fits.solve()
            self._solved = True

    def _curve(self, i: int) -> Curve | None:
        """The wheel's friction curve: the given one, or the fit.  While the car corners
        (|a_y| above ``estimator_shared_lateral_accel_mps2``) a front wheel takes the fit of
        the rear wheel on its side, whose lateral slip is known from the twist."""
        p = self.params
        if p.target_mode == "surface_peak":
            return self.known_curve
        if i < 2 and abs(self.load_estimator.ay) > p.estimator_shared_lateral_accel_mps2:
            rear = self.fits.curves[i + 2]
            if rear is not None:
                return rear
        return self.fits.curves[i]

    def _gains(self, speed: float, pole: float) -> tuple[float, float, float]:
        p = self.params
        if self.reference_loop is None or p.gain_schedule == "none":
            return p.kp_nm, p.ki_nmps, p.kd_nms
        v = max(speed, p.activation_speed_mps, self.min_speed_mps)
        if p.gain_schedule == "speed":
            s = min(v / self.reference_speed, p.gain_schedule_max_scale)
            return s * p.kp_nm, s * p.ki_nmps, s * p.kd_nms
        k_ref, p_ref = self.reference_loop
        b = self.wheel_radius_m / (self.wheel_inertia * v)
        # past the peak (a < 0) the peak's gains hold: the schedule follows the stable side
        k_cr, p_cr = LinearLoop(b, max(pole, 0.0), self.actuators[0].tau, self.period_s).ultimate()
        sk = min(k_cr / k_ref, p.gain_schedule_max_scale * v / self.reference_speed)
        st = p_cr / p_ref
        # K_p ~ K_cr, K_i = K_p / T_i ~ K_cr / P_cr, K_d = K_p T_d ~ K_cr P_cr
        return sk * p.kp_nm, sk / st * p.ki_nmps, sk * st * p.kd_nms

    def _target(self, i: int, curve: Curve | None, speed: float, refresh: bool) -> float:
        p = self.params
        if curve is not None and refresh:
            self.peak_slip[i], self.peak_mu[i] = curve.peak(speed, self.peak_slip[i])
        if p.target_mode == "fixed" or curve is None:
            peak = p.target_slip
        else:
            peak = self.peak_slip[i] * (1.0 - p.peak_margin)
        if not self.mode.integrated or p.lateral_target_reduction <= 0.0:
            return peak
        sy = self.lateral_slip[i]
        circle = math.sqrt(max(peak * peak - sy * sy, (p.lateral_target_floor * peak) ** 2))
        return peak + p.lateral_target_reduction * (circle - peak)

    # ------------------------------------------------------------------ step
    def step(self, wheel_speeds: Sequence[float], twist: Sequence[float],
             brake_request_nm: Sequence[float]) -> tuple[list[float], list[float]]:
        """One control period: returns (wheel_slip, brake_torque_nm) for FL, FR, RL, RR."""
        self.learn()
        vx, vy, yaw_rate = twist
        slip = self.estimate_slip(wheel_speeds, vx, yaw_rate)
        p = self.params
        if not self.mode.abs:
            self.last_command = [float(r) for r in brake_request_nm]
            self.targets = [p.target_slip] * 4
            return slip, list(self.last_command)
        speeds = [vx - yaw_rate * yi for yi in self.lateral_offsets_m]
        self.load_estimator.update(vx, vy, yaw_rate)
        loads = self.load_estimator.loads()
        self._slip = slip
        self._lateral_demand(twist, loads)
        self._sample = (list(wheel_speeds), list(slip), speeds, loads, list(self.mean_torque),
                        list(self.lateral_slip), self.step_index % self.solve_every == 0)
        self.step_index += 1
        r, iw = self.wheel_radius_m, self.wheel_inertia
        spin_down = iw * max(-self.load_estimator.ax, 0.0) / r
        # peaks, poles and scheduled gains move slowly: refreshed with the fit
        refresh = self.gains is None or self._solved
        self._solved = False
        targets, feedforward, poles = [], [], []
        for i in range(4):
            curve = self._curve(i)
            v = speeds[i] if speeds[i] > 0.0 else 0.0
            target = self._target(i, curve, v, refresh)
            targets.append(target)
            if curve is None:
                feedforward.append(None)
                poles.append(p.gain_reference_pole_per_s)
                continue
            sy = self.lateral_slip[i]
            feedforward.append(p.feedforward_gain * (_fx(curve, target, sy, v) * loads[i] * r
                                                     + spin_down * (1.0 - target)))
            if refresh:
                d = 1e-5
                lo = target - d if target > d else 0.0
                slope = (_fx(curve, target + d, sy, v) - _fx(curve, lo, sy, v)) / (target + d - lo)
                poles.append(r * r * loads[i] * slope / (iw * max(v, self.min_speed_mps)))
        self.targets = targets
        self.feedforward = feedforward
        if refresh:
            self.gains = [self._gains(speeds[i], poles[i]) for i in range(4)]
        commands = []
        for i in range(4):
            request = max(float(brake_request_nm[i]), 0.0)
            error = targets[i] - slip[i]
            gains = self.gains[i]
            ff = feedforward[i] or 0.0
            pid = self.pids[i]
            limits = (-ff - self.actuators[i].t_max, self.actuators[i].t_max - ff)
            if vx < p.activation_speed_mps or request <= 0.0:
                self.active[i] = False
                command = request
            elif not self.active[i]:
                takes_over = error <= 0.0 or (feedforward[i] is not None and request >= feedforward[i])
                if takes_over:  # the PID takes over from here, bumplessly
                    self.active[i] = True
                    self.active_time_s[i] = 0.0
                    pid.reset(min(self.last_command[i], request), error, 1.0, ff, gains)
                    command = pid.update(error, 0.0, request, 1.0, ff, gains, limits)
                else:
                    command = request
            else:
                command = pid.update(error, 0.0, request, 1.0, ff, gains, limits)
            if self.active[i]:
                self.active_time_s[i] += self.period_s
            commands.append(command)
        wanted = list(commands)
        if self.mode.integrated:
            self._shape_split_mu(commands, vx)
        for i in range(4):
            # never more than the driver asks for, never faster than the actuator can follow
            last = self.last_command[i]
            request = max(float(brake_request_nm[i]), 0.0)
            limited = min(max(min(max(commands[i], last - self.rate_step_nm), last + self.rate_step_nm), 0.0), request)
            if self.active[i] and limited != wanted[i] and p.rate_limit_tracking:
                self.pids[i].track(limited, wanted[i])
            commands[i] = limited
        for i in range(4):
            self.mean_torque[i] = self.actuators[i].step(commands[i])
        self.last_command = commands
        return slip, list(commands)

    def _shape_split_mu(self, commands: list[float], speed: float) -> None:
        """Yaw-moment build-up and limitation on split-mu (modified individual regulation).

        An axle is split once its low side is under ABS and the high side's torque exceeds
        ``split_mu_ratio`` times the low side's (latched from then on).  The high side may
        then exceed the low side by at most ``yaw_moment_torque_rate_nmps`` times the time
        since, up to ``max_side_difference_nm`` on the front axle and
        ``rear_side_difference_nm`` on the rear (a rear close to select-low keeps the
        lateral force that holds the yaw moment).  Below ``recovery_speed_mps`` both limits
        shrink in proportion to the speed, towards ``recovery_side_difference_nm``, so the
        heading can come back before the stop."""
        p = self.params
        h = self.period_s
        taper = 1.0
        if speed < p.recovery_speed_mps:
            taper = max(speed, 0.0) / p.recovery_speed_mps
        for axle, (left, right), limit in ((0, (0, 1), p.max_side_difference_nm),
                                           (1, (2, 3), p.rear_side_difference_nm)):
            low, high = (left, right) if commands[left] < commands[right] else (right, left)
            if self.split_time_s[axle] is None:
                if self.active[low] and commands[high] > p.split_mu_ratio * max(commands[low], 1.0):
                    self.split_time_s[axle] = 0.0
                else:
                    continue
            self.split_time_s[axle] += h
            bound = limit * taper + p.recovery_side_difference_nm * (1.0 - taper)
            difference = min(p.yaw_moment_torque_rate_nmps * self.split_time_s[axle], bound)
            if commands[high] > commands[low] + difference:
                commands[high] = commands[low] + difference
