"""The lockstep schedule, once for every engine: who computes what, from which step.

Per control step k:

1. ``plant`` (sense) publishes what the car's sensors read at t_k (model/sensors.py):
   ``wheel_speeds``, ``imu``, ``sensors/ground_velocity`` (an optical ground-speed
   sensor, fitted only with ideal sensing), ``driver/brake_request`` and
   ``driver/steering_angle``.  The ground truth (``vehicle/twist``, pose, accel,
   ``diagnostics/plant``) goes to the recorder only: no stage reads it.
2. ``slip_controller`` reads those of step k, estimates the vehicle's velocity
   (control/speed_estimator.py) and publishes ``brake_torque``, ``wheel_slip``,
   ``diagnostics/slip_target`` and the estimate ``estimate/velocity``.
3. ``steering_controller`` reads the IMU, the ground-speed sensor and the driver's
   angle of step k, and the slip controller's ``estimate/velocity``, ``wheel_slip`` and
   ``brake_torque`` of step k - 1 (zeros before step 0): one control period of delay,
   so that both controllers compute in parallel in the node graph (two message hops
   per step, not three).
4. ``plant`` (act) reads ``brake_torque`` and ``steering_correction`` of step k and
   integrates to t_(k+1).

:data:`STAGES` says this as data; :class:`Stepper` runs one stage's computation on
plain values (lists and floats, SI units).  The in-process engine (sim/engine.py)
calls the stages in order; each node of the graph (ros/) runs one stage and moves the
values over topics, taking from each input the message of the step the stage's
``lag`` names.  Both run the same Stepper, so they agree bit for bit by construction.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: the topics the schedule moves (names relative to the graph's namespace)
WHEEL_SPEEDS = "wheel_speeds"
IMU = "imu"
GROUND_VELOCITY = "sensors/ground_velocity"
BRAKE_REQUEST = "driver/brake_request"
STEERING_ANGLE = "driver/steering_angle"
BRAKE_TORQUE = "brake_torque"
WHEEL_SLIP = "wheel_slip"
SLIP_TARGET = "diagnostics/slip_target"
STEERING_CORRECTION = "steering_correction"
ESTIMATE = "estimate/velocity"

#: what a lagged wheel input reads before its producer's first message
NO_WHEEL_VALUES = (0.0, 0.0, 0.0, 0.0)
#: what the lagged velocity estimate reads before step 0: none (the steering
#: controller then has no speed to work with and corrects nothing)
NO_ESTIMATE = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Input:
    """One input of a stage: ``topic``'s message of step k - ``lag``."""

    topic: str
    lag: int = 0
    before_start: tuple = NO_WHEEL_VALUES  # read when step k - lag < 0


@dataclass(frozen=True)
class Stage:
    node: str
    inputs: tuple[Input, ...]
    outputs: tuple[str, ...]  # in publishing order: what the next stage waits for first

    @property
    def current(self) -> tuple[str, ...]:
        """Inputs of this very step (lag 0)."""
        return tuple(i.topic for i in self.inputs if i.lag == 0)

    @property
    def delayed(self) -> tuple[str, ...]:
        """Inputs of the step before (lag 1)."""
        return tuple(i.topic for i in self.inputs if i.lag == 1)


SENSE = Stage("plant", (), (WHEEL_SPEEDS, IMU, GROUND_VELOCITY, BRAKE_REQUEST, STEERING_ANGLE))
SLIP = Stage(
    "slip_controller",
    (
        Input(WHEEL_SPEEDS),
        Input(IMU),
        Input(GROUND_VELOCITY),
        Input(BRAKE_REQUEST),
        Input(STEERING_ANGLE),
    ),
    (BRAKE_TORQUE, WHEEL_SLIP, SLIP_TARGET, ESTIMATE),
)
STEERING = Stage(
    "steering_controller",
    (
        Input(IMU),
        Input(GROUND_VELOCITY),
        Input(STEERING_ANGLE),
        Input(ESTIMATE, lag=1, before_start=NO_ESTIMATE),
        Input(WHEEL_SLIP, lag=1),
        Input(BRAKE_TORQUE, lag=1),
    ),
    (STEERING_CORRECTION,),
)
ACT = Stage("plant", (Input(BRAKE_TORQUE), Input(STEERING_CORRECTION)), ())

#: the order of one step; the controllers' stages only read what an earlier stage wrote
STAGES = (SENSE, SLIP, STEERING, ACT)
CONTROLLER_STAGES = (SLIP, STEERING)

for _stage in STAGES:  # the schedule is a promise about lags: keep it checkable
    assert all(i.lag in (0, 1) for i in _stage.inputs), _stage


def sensor_values(sensors) -> dict:
    """The sense stage's outputs from a :class:`~abgs_ros.sim.plant.Sensors`."""
    m = sensors.measured
    return {
        WHEEL_SPEEDS: m.wheel_speeds,
        IMU: (m.accel[0], m.accel[1], m.yaw_rate),
        GROUND_VELOCITY: m.ground_velocity,
        BRAKE_REQUEST: sensors.brake_request,
        STEERING_ANGLE: m.steering_angle,
    }


class Stepper:
    """One controller stage's computation: ``step(inputs) -> outputs`` on plain values.

    ``after_publish`` is work that may wait until the outputs are on their way (the
    slip controller's surface learning); the node calls it after publishing, the
    in-process engine leaves it to the stage's next step (:meth:`StepValues.run`).
    """

    def __init__(
        self,
        stage: Stage,
        step: Callable[[dict], dict],
        after_publish: Callable[[], None] | None = None,
    ):
        self.stage = stage
        self.step = step
        self.after_publish = after_publish


def slip_stepper(controller) -> Stepper:
    """The slip controller's stage (control/slip.py, eq. 3-5 of the paper)."""

    def step(got: dict) -> dict:
        slip, torque = controller.step(
            got[WHEEL_SPEEDS],
            got[IMU],
            got[GROUND_VELOCITY],
            got[BRAKE_REQUEST],
            got[STEERING_ANGLE],
        )
        return {
            BRAKE_TORQUE: torque,
            WHEEL_SLIP: slip,
            SLIP_TARGET: controller.targets,
            ESTIMATE: controller.estimate,
        }

    return Stepper(SLIP, step, controller.learn)


def steering_stepper(controller) -> Stepper:
    """The steering controller's stage (control/steering.py)."""

    def step(got: dict) -> dict:
        correction = controller.step(
            got[IMU],
            got[GROUND_VELOCITY],
            got[ESTIMATE],
            got[STEERING_ANGLE],
            got[WHEEL_SLIP],
            got[BRAKE_TORQUE],
        )
        return {STEERING_CORRECTION: correction}

    return Stepper(STEERING, step)


def controller_steppers(controllers) -> dict[str, Stepper]:
    """Both controller stages of a :class:`~abgs_ros.sim.engine.Controllers`, by node."""
    return {
        SLIP.node: slip_stepper(controllers.slip),
        STEERING.node: steering_stepper(controllers.steering),
    }


class StepValues:
    """The values of the current and the previous step, for the in-process engine."""

    def __init__(self):
        self.previous: dict = {}
        self.current: dict = {}

    def begin(self, sensed: dict) -> None:
        self.previous, self.current = self.current, dict(sensed)

    def inputs(self, stage: Stage) -> dict:
        current, previous = self.current, self.previous
        return {
            i.topic: (current if i.lag == 0 else previous).get(i.topic, i.before_start)
            for i in stage.inputs
        }

    def run(self, stepper: Stepper) -> dict:
        """One stage's step.  Its ``after_publish`` is left to the stage's next step,
        which does that work first if nobody has (SlipController.step learns first
        thing): the same numbers, one call fewer per step."""
        outputs = stepper.step(self.inputs(stepper.stage))
        self.current.update(outputs)
        return outputs
