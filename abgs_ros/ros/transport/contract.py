"""The topic contract (docs/design.md section 2) in one place: names, types, QoS, who publishes.

Names are relative (a namespace moves the whole graph), except ``/clock``.  Every
per-step topic carries exactly one message per control step; counting messages, not
reading stamps, is what ties a message to its step.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...sim import schedule as sched

# message type names as ROS writes them (pkg/msg/Name)
CLOCK = "rosgraph_msgs/msg/Clock"
FLOAT64 = "std_msgs/msg/Float64"
ARRAY = "std_msgs/msg/Float64MultiArray"
TWIST = "geometry_msgs/msg/TwistStamped"
POSE = "geometry_msgs/msg/PoseStamped"
ACCEL = "geometry_msgs/msg/AccelStamped"
STRING = "std_msgs/msg/String"
UINT64 = "std_msgs/msg/UInt64"
IMU = "sensor_msgs/msg/Imu"
TWIST_COVARIANCE = "geometry_msgs/msg/TwistWithCovarianceStamped"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"


@dataclass(frozen=True)
class Topic:
    name: str
    type_name: str
    publisher: str  # node that publishes it
    per_step: bool = True  # one message per control step
    #: the simulation's truth (state, true slip, loads): for the recorder and the
    #: metrics, never for a controller (a real car has no such signal)
    ground_truth: bool = False


CLOCK_TOPIC = Topic("/clock", CLOCK, "plant")
WHEEL_SPEEDS = Topic(sched.WHEEL_SPEEDS, ARRAY, "plant")
IMU_TOPIC = Topic(sched.IMU, IMU, "plant")
GROUND_VELOCITY = Topic(sched.GROUND_VELOCITY, TWIST_COVARIANCE, "plant")
TWIST_TOPIC = Topic("vehicle/twist", TWIST, "plant", ground_truth=True)
POSE_TOPIC = Topic("vehicle/pose", POSE, "plant", ground_truth=True)
ACCEL_TOPIC = Topic("vehicle/accel", ACCEL, "plant", ground_truth=True)
BRAKE_REQUEST = Topic(sched.BRAKE_REQUEST, ARRAY, "plant")
STEERING_ANGLE = Topic(sched.STEERING_ANGLE, FLOAT64, "plant")
PLANT_DIAGNOSTICS = Topic("diagnostics/plant", ARRAY, "plant", ground_truth=True)
WHEEL_SLIP = Topic(sched.WHEEL_SLIP, ARRAY, "slip_controller")
BRAKE_TORQUE = Topic(sched.BRAKE_TORQUE, ARRAY, "slip_controller")
SLIP_TARGET = Topic(sched.SLIP_TARGET, ARRAY, "slip_controller")
ESTIMATE = Topic(sched.ESTIMATE, ARRAY, "slip_controller")  # v_x, v_y (m/s), r (rad/s)
STEERING_CORRECTION = Topic(sched.STEERING_CORRECTION, FLOAT64, "steering_controller")
EVENTS = Topic("diagnostics/events", STRING, "plant", per_step=False)
RUN_STATUS = Topic("diagnostics/run_status", STRING, "plant", per_step=False)
#: the plant's offer of a run: run id and every parameter (JSON; transient-local)
RUN_CONFIG = Topic("diagnostics/run_config", STRING, "plant", per_step=False)
#: the ROS convention for diagnostics (run status, fallbacks, rejected commands, each
#: node's health); absolute like /clock, and like /clock remapped into the run's
#: namespace by the launcher. diagnostics/events and run_status carry the same as JSON
#: for one more release.
DIAGNOSTICS = Topic("/diagnostics", DIAGNOSTIC_ARRAY, "plant", per_step=False)
#: the 3D view (io/markers.py), made from the ground truth where the bag is written
#: (io/run_tee.py) at io.markers.MARKER_RATE_HZ of simulated time: in the bag, on the
#: live server, and on the ROS graph from node ``viewer`` (ros/nodes/marker_publisher.py),
#: outside the lockstep; no controller subscribes to it
MARKERS = Topic("markers", MARKER_ARRAY, "recorder", per_step=False, ground_truth=True)
#: the recorder's progress: how many steps it has taken off the wire (every /clock up to
#: that step), published after each batch it writes.  The plant holds its steps while
#: the recorder is more than RECORDER_SLACK_STEPS behind (flow control, docs/design.md
#: section 3), so a recorder starved of CPU slows the run instead of losing messages.
#: Not in the bag: it tells how the bag is being written, not what the run did.
RECORDED_STEPS = Topic("diagnostics/recorded_steps", UINT64, "recorder", per_step=False)

#: Per-step topics in the order the recorder writes one step's messages.
STEP_TOPICS = (
    CLOCK_TOPIC,
    WHEEL_SPEEDS,
    IMU_TOPIC,
    GROUND_VELOCITY,
    TWIST_TOPIC,
    POSE_TOPIC,
    ACCEL_TOPIC,
    BRAKE_REQUEST,
    STEERING_ANGLE,
    PLANT_DIAGNOSTICS,
    WHEEL_SLIP,
    BRAKE_TORQUE,
    SLIP_TARGET,
    ESTIMATE,
    STEERING_CORRECTION,
)
#: every topic on the ROS graph
ALL_TOPICS = STEP_TOPICS + (EVENTS, RUN_STATUS, RUN_CONFIG, DIAGNOSTICS)
#: topics of the bag that no node publishes (made by the bag's writer)
VIEW_TOPICS = (MARKERS,)
#: topics of the graph that are not in the bag (the recorder's own)
FLOW_TOPICS = (RECORDED_STEPS,)
BY_NAME = {t.name: t for t in ALL_TOPICS + VIEW_TOPICS + FLOW_TOPICS}

#: diagnostics/plant layout: yaw (exact; a quaternion does not round-trip a float64), F_z x4,
#: applied brake torque x4, true slip x4, half-car state x8, true wheel spins x4 and the
#: driver's true road-wheel angle (wheel_speeds and driver/steering_angle carry what the
#: sensors read)
PLANT_DIAGNOSTICS_LAYOUT = (
    ("yaw_rad", 1),
    ("normal_load_n", 4),
    ("applied_torque_nm", 4),
    ("true_slip", 4),
    ("suspension", 8),
    ("wheel_speed_rps", 4),
    ("steering_angle_rad", 1),
)
PLANT_DIAGNOSTICS_SIZE = sum(n for _, n in PLANT_DIAGNOSTICS_LAYOUT)

#: Who must be listening before step 0, per topic (the recorder listens to all): the
#: readers the schedule names (sim/schedule.py)
CONSUMERS = {
    name: tuple(
        dict.fromkeys(stage.node for stage in sched.STAGES for i in stage.inputs if i.topic == name)
    )
    for name in dict.fromkeys(o for stage in sched.STAGES for o in stage.outputs)
}
#: Who publishes each of the schedule's topics
PRODUCERS = {o: stage.node for stage in sched.STAGES for o in stage.outputs}
assert all(BY_NAME[name].publisher == node for name, node in PRODUCERS.items())
#: the schedule keeps the truth from the controllers (test/test_layout.py checks the nodes)
assert not any(BY_NAME[name].ground_truth for name in CONSUMERS)


#: what the plant logs when step 0 begins (the launcher reads it: from then on a
#: killed controller is replaced by its fallback, before it the run cannot start)
STEPPING = "step 0 begins"

#: Writer and reader history of every per-step topic: the recorder takes its messages in
#: batches (recorder.batch_period_s, 20 ms = 20 steps at 1 kHz); 2000 steps of history
#: leave two seconds of slack, and the recorder's counts prove that nothing was dropped.
LOCKSTEP_HISTORY_DEPTH = 2000
#: how far the recorder may fall behind before the plant holds its steps: half the
#: history, so that a reader's queue never overflows while the plant looks only every
#: RECORDER_CHECK_STEPS (ros/nodes/plant_node.py)
RECORDER_SLACK_STEPS = LOCKSTEP_HISTORY_DEPTH // 2


def reliable_qos(depth: int, transient_local: bool = False):
    """Reliable, keep-last(``depth``), volatile or transient-local."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if transient_local
        else DurabilityPolicy.VOLATILE,
    )


def lockstep_qos():
    """Reliable, keep-last(2000), volatile.

    Not keep-all: a reader that dies (a killed controller) stays matched until its
    lease runs out and never acknowledges, and a keep-all writer would then block and
    fail; keep-last lets the plant carry on with the fallback."""
    return reliable_qos(LOCKSTEP_HISTORY_DEPTH)


def status_qos():
    """Run status and events: reliable and transient-local, so a late joiner still sees them."""
    return reliable_qos(100, transient_local=True)


def progress_qos():
    """The recorder's progress: reliable, keep-last(1), volatile (only the newest counts)."""
    return reliable_qos(1)


def message_class(type_name: str):
    import importlib

    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)
