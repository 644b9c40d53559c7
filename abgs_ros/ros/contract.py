"""The topic contract (DESIGN.md section 2) in one place: names, types, QoS, who publishes.

Names are relative (a namespace moves the whole graph), except ``/clock``.  Every
per-step topic carries exactly one message per control step; counting messages, not
reading stamps, is what ties a message to its step.
"""
from __future__ import annotations

from dataclasses import dataclass

# message type names as ROS writes them (pkg/msg/Name)
CLOCK = "rosgraph_msgs/msg/Clock"
FLOAT64 = "std_msgs/msg/Float64"
ARRAY = "std_msgs/msg/Float64MultiArray"
TWIST = "geometry_msgs/msg/TwistStamped"
POSE = "geometry_msgs/msg/PoseStamped"
ACCEL = "geometry_msgs/msg/AccelStamped"
STRING = "std_msgs/msg/String"


@dataclass(frozen=True)
class Topic:
    name: str
    type_name: str
    publisher: str          # node that publishes it
    per_step: bool = True   # one message per control step


CLOCK_TOPIC = Topic("/clock", CLOCK, "plant")
WHEEL_SPEEDS = Topic("wheel_speeds", ARRAY, "plant")
TWIST_TOPIC = Topic("vehicle/twist", TWIST, "plant")
POSE_TOPIC = Topic("vehicle/pose", POSE, "plant")
ACCEL_TOPIC = Topic("vehicle/accel", ACCEL, "plant")
BRAKE_REQUEST = Topic("driver/brake_request", ARRAY, "plant")
STEERING_ANGLE = Topic("driver/steering_angle", FLOAT64, "plant")
PLANT_DIAGNOSTICS = Topic("diagnostics/plant", ARRAY, "plant")
WHEEL_SLIP = Topic("wheel_slip", ARRAY, "slip_controller")
BRAKE_TORQUE = Topic("brake_torque", ARRAY, "slip_controller")
SLIP_TARGET = Topic("diagnostics/slip_target", ARRAY, "slip_controller")
STEERING_CORRECTION = Topic("steering_correction", FLOAT64, "steering_controller")
EVENTS = Topic("diagnostics/events", STRING, "plant", per_step=False)
RUN_STATUS = Topic("diagnostics/run_status", STRING, "plant", per_step=False)
#: the plant's offer of a run: run id and every parameter (JSON; transient-local)
RUN_CONFIG = Topic("diagnostics/run_config", STRING, "plant", per_step=False)

#: Per-step topics in the order the recorder writes one step's messages.
STEP_TOPICS = (CLOCK_TOPIC, WHEEL_SPEEDS, TWIST_TOPIC, POSE_TOPIC, ACCEL_TOPIC, BRAKE_REQUEST,
               STEERING_ANGLE, PLANT_DIAGNOSTICS, WHEEL_SLIP, BRAKE_TORQUE, SLIP_TARGET,
               STEERING_CORRECTION)
ALL_TOPICS = STEP_TOPICS + (EVENTS, RUN_STATUS, RUN_CONFIG)

#: diagnostics/plant layout: yaw (exact; a quaternion does not round-trip a float64), F_z x4,
#: applied brake torque x4, true slip x4, half-car state x8
PLANT_DIAGNOSTICS_LAYOUT = (("yaw_rad", 1), ("normal_load_n", 4), ("applied_torque_nm", 4),
                            ("true_slip", 4), ("suspension", 8))
PLANT_DIAGNOSTICS_SIZE = sum(n for _, n in PLANT_DIAGNOSTICS_LAYOUT)

#: What each node subscribes to (the plant's inputs are the commands).
SLIP_CONTROLLER_INPUTS = (WHEEL_SPEEDS, TWIST_TOPIC, BRAKE_REQUEST)
STEERING_CONTROLLER_INPUTS = (TWIST_TOPIC, STEERING_ANGLE, WHEEL_SLIP, BRAKE_TORQUE)
PLANT_INPUTS = (BRAKE_TORQUE, STEERING_CORRECTION)

#: Who must be listening before step 0, per topic (the recorder listens to all).
CONSUMERS = {
    WHEEL_SPEEDS.name: ("slip_controller",), TWIST_TOPIC.name: ("slip_controller", "steering_controller"),
    BRAKE_REQUEST.name: ("slip_controller",), STEERING_ANGLE.name: ("steering_controller",),
    WHEEL_SLIP.name: ("steering_controller",), BRAKE_TORQUE.name: ("plant", "steering_controller"),
    STEERING_CORRECTION.name: ("plant",),
}


#: Writer and reader history of every per-step topic: the recorder takes its messages in
#: batches (recorder.batch_period_s, 20 ms = 20 steps at 1 kHz); 2000 steps of history
#: leave two seconds of slack, and the recorder's counts prove that nothing was dropped.
LOCKSTEP_HISTORY_DEPTH = 2000


def lockstep_qos():
    """Reliable, keep-last(2000), volatile.

    Not keep-all: a reader that dies (a killed controller) stays matched until its
    lease runs out and never acknowledges, and a keep-all writer would then block and
    fail; keep-last lets the plant carry on with the fallback."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOCKSTEP_HISTORY_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def status_qos():
    """Run status and events: reliable and transient-local, so a late joiner still sees them."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def message_class(type_name: str):
    import importlib

    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)
