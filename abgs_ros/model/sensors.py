"""What the car's sensors read: tone wheels, a MEMS IMU, a steering-wheel angle sensor and,
if fitted, an optical ground-speed sensor (docs/model.md "Sensors and the speed
estimator"; parameters ``sensing.*`` in config/sensors.yaml).

:meth:`SensorSuite.measure` is called once per control step k, in order, with the true
values at t_k; it returns the :class:`Measurement` the controllers are given.

``sensing.model: ideal`` returns the inputs themselves (the same float objects) and a
perfect ground-speed sensor.  ``realistic``:

* Tone wheel i (N teeth, tooth angle theta_t = 2 pi / N): its angle is integrated with
  the trapezoid rule from the per-step spins; within a period omega is taken linear in
  time, so the angle is quadratic and each tooth edge's time is solved for exactly.  Each
  edge's timestamp gets seeded Gaussian jitter.  When n >= 1 edges arrive in a period the
  reading becomes n theta_t / (t_last edge - t_previous last edge): the mean speed over
  those edges (at constant omega exactly omega).  Without an edge it holds its value; it
  reads 0 once the last edge is older than ``tone_wheel_timeout_s``, and stays 0 until two
  edges come within that time (the speed floor theta_t / timeout).
* IMU (a_x, a_y, r): a first-order low-pass of cut-off ``imu_bandwidth_hz`` at the
  control rate, sampled at ``imu_rate_hz`` (zero-order hold between samples); each sample
  gets its bias (drawn once per run, plus a configured one) and white noise.
* Steering-wheel angle: delta i_s (plus noise), quantised to ``steering_resolution_deg``
  at the steering wheel, divided by i_s (``vehicle.steering_ratio``).
* Ground-speed sensor (``sensing.ground_speed_sensor``): (v_x, v_y) plus white noise.

Randomness: ``numpy.random.SeedSequence(sensing.seed)`` spawns one PCG64 stream for the
run's constants (biases, then the tone wheels' initial phases) and one per noise source
(edge jitter, IMU, steering, ground speed), each drawn strictly in order.  The noise is
drawn in blocks that the compiled step consumes in sequence, so the numbers do not depend
on the block size; the same seed gives the same run bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..jit import njit
from .layout import Slots
from .sections import Config

STREAM_JITTER, STREAM_IMU, STREAM_STEERING, STREAM_GROUND = 0, 1, 2, 3
STREAMS = 4
NEVER = -1e30  # the time of an edge that never was
DEG_PER_RAD = 180.0 / math.pi  # a constant: the same operations compiled or not

# configuration vector c
_slots = Slots(globals())
C_TOOTH, C_JITTER, C_TIMEOUT = _slots.take(3)  # theta_t (rad), jitter (s), timeout (s)
C_IMU_RATE, C_IMU_ALPHA = _slots.take(2)  # Hz; low-pass weight per control step
C_ACCEL_NOISE, C_GYRO_NOISE = _slots.take(2)  # per-sample std
C_BIAS_AX, C_BIAS_AY, C_BIAS_R = _slots.take(3)  # this run's biases
C_RATIO, C_RESOLUTION, C_STEER_NOISE = _slots.take(3)  # i_s; deg at the steering wheel
C_GROUND, C_GROUND_NOISE = _slots.take(2)  # 1.0 if fitted; std (m/s)
CONFIG = _slots.layout("C_")

# state vector s
_slots = Slots(globals())
S_STARTED, S_TIME = _slots.take(2)  # 1.0 after the first step; t of the last step
S_PHI = _slots.block(4)  # wheel angle in teeth
S_OMEGA = _slots.block(4)  # spin at the last step
S_LAST_EDGE = _slots.block(4)  # timestamp of the latest edge
S_READING = _slots.block(4)  # the wheel-speed reading
S_FILTER = _slots.block(3)  # IMU low-pass state a_x, a_y, r
S_IMU = _slots.block(3)  # IMU output held
S_IMU_INDEX = _slots.one()  # index of the IMU sample held
S_NOISE_AT = _slots.block(STREAMS)  # next unused draw of each noise block
STATE = _slots.layout("S_")

# inputs u: t, omega FL..RR, a_x, a_y, r, v_x, v_y, delta; outputs: the Measurement's order
U_TIME, U_OMEGA, U_ACCEL, U_YAW_RATE, U_VELOCITY, U_STEER = 0, 1, 5, 7, 8, 10
INPUT_SIZE = 11
O_WHEELS, O_ACCEL, O_YAW_RATE, O_STEER, O_GROUND = 0, 4, 6, 7, 8
OUTPUT_SIZE = 10


@dataclass
class Measurement:
    """What the sensors read at one control step (SI units, wheels FL, FR, RL, RR)."""

    wheel_speeds: list[float]  # rad/s: the ECU's wheel-speed channels
    accel: tuple[float, float]  # IMU a_x, a_y (m/s^2, body frame)
    yaw_rate: float  # IMU gyro z (rad/s)
    steering_angle: float  # road-wheel angle from the steering-wheel angle sensor (rad)
    ground_velocity: tuple[float, float] | None  # optical sensor (v_x, v_y), None if not fitted


@njit(cache=True)
def _edge_count(s, u, tooth, h):
    """How many tooth edges all four wheels pass in this period."""
    n = 0
    for i in range(4):
        w1 = max(u[U_OMEGA + i], 0.0)
        phi0 = s[S_PHI + i]
        phi1 = phi0 + h * (s[S_OMEGA + i] + w1) * 0.5 / tooth
        n += int(math.floor(phi1) - math.floor(phi0))
    return n


@njit(cache=True)
def _start(c, s, u):
    """The first step: as if each wheel had turned at its present speed for ever."""
    t = u[U_TIME]
    s[S_TIME] = t
    for i in range(4):
        w = max(u[U_OMEGA + i], 0.0)
        s[S_OMEGA + i] = w
        # S_PHI holds the phase (in teeth) since the last edge
        since = s[S_PHI + i] * c[C_TOOTH] / w if w > 0.0 else -NEVER
        s[S_LAST_EDGE + i] = t - since
        above_floor = c[C_TOOTH] <= w * c[C_TIMEOUT]  # edges come within the timeout
        s[S_READING + i] = w if above_floor and since <= c[C_TIMEOUT] else 0.0
    for k in range(3):
        s[S_FILTER + k] = u[U_ACCEL + k]
    s[S_STARTED] = 1.0


@njit(cache=True)
def _wheels(c, s, u, noise, h):
    """Advance the tone wheels over the period ending at u[U_TIME]."""
    tooth = c[C_TOOTH]
    t0 = s[S_TIME]
    at = int(s[S_NOISE_AT + STREAM_JITTER])
    for i in range(4):
        w0 = s[S_OMEGA + i]
        w1 = max(u[U_OMEGA + i], 0.0)
        phi0 = s[S_PHI + i]
        phi1 = phi0 + h * (w0 + w1) * 0.5 / tooth
        m0 = math.floor(phi0)
        n = int(math.floor(phi1) - m0)
        if n > 0:
            half_rate = (w1 - w0) / (2.0 * h)  # theta(tau) = w0 tau + half_rate tau^2
            edge = t0
            for e in range(1, n + 1):
                angle = (m0 + e - phi0) * tooth
                disc = w0 * w0 + 4.0 * half_rate * angle
                root = w0 + math.sqrt(disc if disc > 0.0 else 0.0)
                tau = 2.0 * angle / root if root > 0.0 else h
                edge = t0 + (tau if tau < h else h) + c[C_JITTER] * noise[STREAM_JITTER, at]
                at += 1
            elapsed = edge - s[S_LAST_EDGE + i]
            if elapsed > c[C_TIMEOUT]:  # the first edge after a stand: still below the floor
                s[S_READING + i] = 0.0
            elif elapsed > 1e-9:
                s[S_READING + i] = n * tooth / elapsed
            s[S_LAST_EDGE + i] = edge
        s[S_PHI + i] = phi1
        s[S_OMEGA + i] = w1
        if u[U_TIME] - s[S_LAST_EDGE + i] > c[C_TIMEOUT]:
            s[S_READING + i] = 0.0
    s[S_NOISE_AT + STREAM_JITTER] = at


@njit(cache=True)
def _imu(c, s, u, noise, sample):
    """The IMU's low-pass, and a new sample (bias + noise) when one is due."""
    alpha = c[C_IMU_ALPHA]
    for k in range(3):
        s[S_FILTER + k] += alpha * (u[U_ACCEL + k] - s[S_FILTER + k])
    if sample < 0.0:
        return
    at = int(s[S_NOISE_AT + STREAM_IMU])
    s[S_IMU_INDEX] = sample
    s[S_IMU] = s[S_FILTER] + c[C_BIAS_AX] + c[C_ACCEL_NOISE] * noise[STREAM_IMU, at]
    s[S_IMU + 1] = s[S_FILTER + 1] + c[C_BIAS_AY] + c[C_ACCEL_NOISE] * noise[STREAM_IMU, at + 1]
    s[S_IMU + 2] = s[S_FILTER + 2] + c[C_BIAS_R] + c[C_GYRO_NOISE] * noise[STREAM_IMU, at + 2]
    s[S_NOISE_AT + STREAM_IMU] = at + 3


@njit(cache=True)
def measure_step(c, s, u, noise, out):
    """One control step: the readings into ``out``.  Returns 0, or 1 + the noise stream
    whose block has too few draws left (nothing is changed then: refill and call again)."""
    size = noise.shape[1]
    started = s[S_STARTED] > 0.0
    h = u[U_TIME] - s[S_TIME] if started else 0.0
    if started and s[S_NOISE_AT + STREAM_JITTER] + _edge_count(s, u, c[C_TOOTH], h) > size:
        return 1 + STREAM_JITTER
    sample = math.floor(u[U_TIME] * c[C_IMU_RATE] + 1e-9)
    new_sample = sample != s[S_IMU_INDEX]
    if new_sample and s[S_NOISE_AT + STREAM_IMU] + 3 > size:
        return 1 + STREAM_IMU
    if s[S_NOISE_AT + STREAM_STEERING] + 1 > size:
        return 1 + STREAM_STEERING
    if s[S_NOISE_AT + STREAM_GROUND] + 2 > size:
        return 1 + STREAM_GROUND
    if not started:
        _start(c, s, u)
    elif h > 0.0:
        _wheels(c, s, u, noise, h)
    s[S_TIME] = u[U_TIME]
    _imu(c, s, u, noise, sample if new_sample else -1.0)
    for i in range(4):
        out[O_WHEELS + i] = s[S_READING + i]
    for k in range(3):
        out[O_ACCEL + k] = s[S_IMU + k]  # a_x, a_y, then r at O_YAW_RATE
    at = int(s[S_NOISE_AT + STREAM_STEERING])
    noise_deg = c[C_STEER_NOISE] * noise[STREAM_STEERING, at]
    wheel_deg = u[U_STEER] * c[C_RATIO] * DEG_PER_RAD + noise_deg
    if c[C_RESOLUTION] > 0.0:
        wheel_deg = c[C_RESOLUTION] * math.floor(wheel_deg / c[C_RESOLUTION] + 0.5)
    out[O_STEER] = wheel_deg / DEG_PER_RAD / c[C_RATIO]
    s[S_NOISE_AT + STREAM_STEERING] = at + 1
    at = int(s[S_NOISE_AT + STREAM_GROUND])
    out[O_GROUND] = u[U_VELOCITY] + c[C_GROUND_NOISE] * noise[STREAM_GROUND, at]
    out[O_GROUND + 1] = u[U_VELOCITY + 1] + c[C_GROUND_NOISE] * noise[STREAM_GROUND, at + 1]
    s[S_NOISE_AT + STREAM_GROUND] = at + 2
    return 0


_WARM = False  # measure_step is compiled (or loaded) in this process


def _generators(seed: int) -> list[np.random.Generator]:
    """The run's constants stream, then one stream per noise source (STREAM_* order)."""
    children = np.random.SeedSequence(seed).spawn(1 + STREAMS)
    return [np.random.Generator(np.random.PCG64(child)) for child in children]


class SensorSuite:
    """The sensors of one run; :meth:`measure` once per control step, in order."""

    def __init__(self, config: Config, block: int = 4096):
        p = config.sensing
        self.ideal = p.model == "ideal"
        self.ground = self.ideal or p.ground_speed_sensor
        constants, *self._streams = _generators(p.seed)
        # drawn even when not used, so that the order never depends on the profile
        drawn = constants.standard_normal(3)
        phases = constants.random(4)
        self.accel_bias = (
            p.imu_accel_bias_x_mps2 + p.imu_accel_bias_std_mps2 * float(drawn[0]),
            p.imu_accel_bias_y_mps2 + p.imu_accel_bias_std_mps2 * float(drawn[1]),
        )
        self.gyro_bias = p.imu_gyro_bias_rps + p.imu_gyro_bias_std_rps * float(drawn[2])
        h = config.sim.control_period_s
        bandwidth = p.imu_bandwidth_hz
        self.config_vector = CONFIG.pack(
            {
                "TOOTH": 2.0 * math.pi / p.tone_wheel_teeth,
                "JITTER": p.tone_wheel_jitter_s,
                "TIMEOUT": p.tone_wheel_timeout_s,
                "IMU_RATE": p.imu_rate_hz,
                "IMU_ALPHA": 1.0 - math.exp(-2.0 * math.pi * bandwidth * h) if bandwidth else 1.0,
                "ACCEL_NOISE": p.imu_accel_noise_mps2,
                "GYRO_NOISE": p.imu_gyro_noise_rps,
                "BIAS_AX": self.accel_bias[0],
                "BIAS_AY": self.accel_bias[1],
                "BIAS_R": self.gyro_bias,
                "RATIO": config.vehicle.steering_ratio,
                "RESOLUTION": p.steering_resolution_deg,
                "STEER_NOISE": p.steering_noise_deg,
                "GROUND": float(self.ground),
                "GROUND_NOISE": p.ground_speed_noise_mps,
            }
        )
        self.state = np.zeros(STATE.size)
        self.state[STATE.slot("PHI")] = phases
        self.state[S_IMU_INDEX] = -1.0
        self.noise = np.empty((STREAMS, max(1, block)))
        for stream, generator in enumerate(self._streams):
            self.noise[stream] = generator.standard_normal(self.noise.shape[1])
        self._input = np.zeros(INPUT_SIZE)
        self._output = np.zeros(OUTPUT_SIZE)
        if not self.ideal:
            self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the step now, on copies of the state: the
        first control period must not pay for it."""
        global _WARM
        if not _WARM:
            state, u = self.state.copy(), np.zeros(INPUT_SIZE)
            measure_step(self.config_vector, state, u, self.noise.copy(), self._output)
            _WARM = True

    def measure(
        self,
        time_s: float,
        omega: Sequence[float],
        accel: tuple[float, float],
        yaw_rate: float,
        velocity: tuple[float, float],
        steering_angle: float,
    ) -> Measurement:
        """The readings at t_k from the true values at t_k (see the module's docstring)."""
        if self.ideal:
            return Measurement(
                list(omega),
                (accel[0], accel[1]),
                yaw_rate,
                steering_angle,
                (velocity[0], velocity[1]),
            )
        u = self._input
        u[0] = time_s
        u[1], u[2], u[3], u[4] = omega
        u[5], u[6] = accel
        u[7] = yaw_rate
        u[8], u[9] = velocity
        u[10] = steering_angle
        while (
            short := measure_step(self.config_vector, self.state, u, self.noise, self._output)
        ) != 0:
            self._refill(short - 1)
        o = self._output.tolist()
        return Measurement(o[0:4], (o[4], o[5]), o[6], o[7], (o[8], o[9]) if self.ground else None)

    def _refill(self, stream: int) -> None:
        """Move the unused draws of ``stream`` to the front of its block and draw the rest;
        a block that was full already is doubled (every stream, each drawn in order)."""
        at = int(self.state[S_NOISE_AT + stream])
        if at == 0:
            width = self.noise.shape[1]
            grown = np.empty((STREAMS, 2 * width))
            grown[:, :width] = self.noise
            for k, generator in enumerate(self._streams):
                grown[k, width:] = generator.standard_normal(width)
            self.noise = grown
            return
        row = self.noise[stream]
        left = row.size - at
        row[:left] = row[at:]
        row[left:] = self._streams[stream].standard_normal(at)
        self.state[S_NOISE_AT + stream] = 0.0
