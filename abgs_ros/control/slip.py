"""Wheel-slip control: slip estimate, slip target and one PID per wheel (MODEL.md section 7).

Slip estimate of wheel i from its spin and the wheel-centre speed that the vehicle
speed estimate and yaw rate give (the steer angle's cosine is dropped, < 0.1 %)::

    u_i = v_x - r y_i,     lambda_i = (u_i - omega_i r_w) / max(u_i, v_eps)

The PID acts on e = lambda_ref - lambda: more slip than wanted -> less torque.  Its
output never exceeds the driver's request (ABS only ever releases) and its gains are
scheduled with v / v_ref, because the slip dynamics' gain is r_w / (I_w v)
(linearised: lambda' = r_w / (I_w v) (T_b - mu(lambda) F_z r_w)).  A wheel's PID
takes over, bumplessly, the first time its slip reaches the target; below
``activation_speed_mps`` braking is conventional again.

AB-GS coordination (mode ``integrated``): the front slip target drops as the lateral
demand |v_x r| / (mu g) grows, keeping cornering force; and when the two sides of an
axle brake very differently (split-mu), the high side's torque may only rise at
``yaw_moment_torque_rate_nmps`` above the low side's, up to
``max_side_difference_nm``, so that the steering correction can build up against,
and hold, the yaw moment.
"""
from __future__ import annotations

from typing import Sequence

from ..model.params import Config
from ..model.tyre import Surface
from .modes import Mode
from .pid import PID


class SlipController:
    """Four wheel-slip PIDs.  ``step`` is called once per control period."""

    def __init__(self, config: Config, mode: str, surface: Surface | None = None):
        self.mode = Mode(mode)
        self.params = p = config.slip
        v = config.vehicle
        self.period_s = config.sim.control_period_s
        self.wheel_radius_m = v.wheel_radius_m
        self.lateral_offsets_m = [yi for _, yi in v.wheel_positions()]
        self.min_speed_mps = config.tyre.min_slip_speed_mps
        self.gravity_mps2 = v.gravity_mps2
        self.assumed_mu = config.steering.assumed_mu
        self.surface = surface  # known surface, used by target_mode surface_peak
        self.pids = [PID(p.kp_nm, p.ki_nmps, p.kd_nms, p.derivative_filter_s, self.period_s) for _ in range(4)]
        self.active = [False] * 4
        self.last_command = [0.0] * 4
        self.targets = [p.target_slip] * 4
        self.active_time_s = [0.0] * 4
        if p.target_mode == "surface_peak" and surface is None:
            raise ValueError("slip.target_mode surface_peak needs the surface")

    def estimate_slip(self, wheel_speeds: Sequence[float], vx: float, yaw_rate: float) -> list[float]:
        out = []
        for omega, yi in zip(wheel_speeds, self.lateral_offsets_m):
            u = vx - yaw_rate * yi
            out.append((u - omega * self.wheel_radius_m) / max(u, self.min_speed_mps))
        return out

    def base_target(self, speed_mps: float) -> float:
        if self.params.target_mode == "surface_peak":
            return self.surface.peak(max(speed_mps, 0.0))[0]
        return self.params.target_slip

    def step(self, wheel_speeds: Sequence[float], twist: Sequence[float],
             brake_request_nm: Sequence[float]) -> tuple[list[float], list[float]]:
        """One control period: returns (wheel_slip, brake_torque_nm) for FL, FR, RL, RR."""
        vx, _vy, yaw_rate = twist
        slip = self.estimate_slip(wheel_speeds, vx, yaw_rate)
        if not self.mode.abs:
            self.last_command = [float(r) for r in brake_request_nm]
            self.targets = [self.params.target_slip] * 4
            return slip, list(self.last_command)
        p = self.params
        target = self.base_target(vx)
        targets = [target] * 4
        if self.mode.integrated and p.lateral_target_reduction > 0.0:
            demand = min(1.0, abs(vx * yaw_rate) / (self.assumed_mu * self.gravity_mps2))
            targets[0] = targets[1] = target * (1.0 - p.lateral_target_reduction * demand)
        self.targets = targets
        scale = 1.0
        if p.gain_reference_speed_mps > 0.0:
            scale = min(max(vx / p.gain_reference_speed_mps, 0.02), 2.0)
        commands = []
        for i in range(4):
            request = max(float(brake_request_nm[i]), 0.0)
            error = targets[i] - slip[i]
            if vx < p.activation_speed_mps or request <= 0.0:
                self.active[i] = False
                command = request
            elif not self.active[i]:
                if error <= 0.0:  # slip reached the target: the PID takes over from here
                    self.active[i] = True
                    self.active_time_s[i] = 0.0
                    self.pids[i].reset(self.last_command[i], error, scale)
                    command = self.pids[i].update(error, 0.0, request, scale)
                else:
                    command = request
            else:
                command = self.pids[i].update(error, 0.0, request, scale)
            if self.active[i]:
                self.active_time_s[i] += self.period_s
            commands.append(command)
        if self.mode.integrated:
            self._shape_split_mu(commands)
        self.last_command = commands
        return slip, list(commands)

    def _shape_split_mu(self, commands: list[float]) -> None:
        """Yaw-moment build-up delay: on an axle whose sides differ by more than
        ``split_mu_ratio``, the high side may exceed the low side only by
        ``yaw_moment_torque_rate_nmps`` times the time since ABS took over there."""
        p = self.params
        for left, right in ((0, 1), (2, 3)):
            low, high = (left, right) if commands[left] < commands[right] else (right, left)
            if not self.active[low]:
                continue
            if commands[high] > p.split_mu_ratio * max(commands[low], 1.0):
                difference = min(p.yaw_moment_torque_rate_nmps * self.active_time_s[low],
                                 p.max_side_difference_nm)
                allowed = commands[low] + difference
                if commands[high] > allowed:
                    commands[high] = allowed
