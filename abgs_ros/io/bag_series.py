"""A graph run's bag back into the run's time series (the columns of sim/timeseries.py),
and what about the bag is damaged.

The n-th message on each per-step topic is step n; time is n * control_period, as in
the in-process engine, so both engines' series compare exactly.  A controller that
died leaves its topics short: the plant's fallback stands in for the missing steps
(the driver's request, no steering correction) - that is a note, not damage, when
the bag's ``diagnostics/events`` (or the caller) holds the plant's fallback event.

Streaming, in bounded memory: the bag is read once, message by message
(:meth:`BagReader.raw_messages`), and each message's few float64 go straight into a
compact ``array('d')`` per topic (:class:`~abgs_ros.io.bag_decode.TopicTrack`, which
decodes the CDR payloads with ``struct``); no list of messages or decoded objects is
kept.  A 200 s run (200 000 steps, 2.4 million messages) needs about two of its
series' size (52 float64 a step, 83 MB) at the peak, where decoding every message
first took 2 GB.

Damage: :func:`read_bag` reads only what is readable and says, in
:attr:`BagSeries.problems`, everything that makes the bag not whole: the reader's
problems (a truncated file, a chunk whose CRC or compression fails, no summary), a
summary section or a ``metadata.yaml`` whose counts differ from what was read,
per-step topics with unequal counts, a message whose stamp is not its step's or
that cannot be decoded (its topic is read up to there), a missing topic, a bag the
recorder closed before the run finished (``custom_data`` abgs_status).  The series
holds the steps every per-step topic has whole (``BagSeries.steps``; a controller's
topics the plant's fallback replaced excepted); ``BagSeries.expected_steps`` is what
the bag claims the run had (None when nothing says, as for a cut file on its own).
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..model.params import Config
from ..ros.transport import contract
from ..sim.timeseries import COLUMNS, TimeSeries
from .bag import BagError, BagReader
from .bag_decode import NS, BadMessage, TopicTrack, bag_name, decode_string

_COL = {name: j for j, name in enumerate(COLUMNS)}


def _cols(*names: str) -> list[int]:
    return [_COL[n] for n in names]


def _wheel_cols(prefix: str) -> list[int]:
    return _cols(*(f"{prefix}_{w}" for w in ("fl", "fr", "rl", "rr")))


_CLOCK = "rosgraph_msgs/msg/Clock"
_ARRAY = "std_msgs/msg/Float64MultiArray"
_FLOAT = "std_msgs/msg/Float64"
_STAMPED = "geometry_msgs/msg/{}Stamped"
_DIAG_COLS = (
    [_COL["yaw_rad"]]
    + list(range(_COL["fz_n_fl"], _COL["susp_zurd_mps"] + 1))
    + _wheel_cols("omega_rps")
    + [_COL["steer_driver_rad"]]
)
_IMU = "sensor_msgs/msg/Imu"
_TWIST_COVARIANCE = "geometry_msgs/msg/TwistWithCovarianceStamped"
#: the ground-speed sensor's covariance[0] (-1: none fitted) + 1 is the series' 0/1 flag
GROUND_SENSOR = _COL["ground_sensor"]

#: per-step topic (bag name without the leading "/", except /clock) ->
#: (type, values in the message, which of them are kept, their columns)
PLANT_TOPICS = {
    "/clock": (_CLOCK, 0, (), []),
    "wheel_speeds": (_ARRAY, 4, (0, 1, 2, 3), _wheel_cols("omega_meas_rps")),
    "imu": (_IMU, 37, (25, 26, 15), _cols("imu_ax_mps2", "imu_ay_mps2", "imu_yaw_rate_rps")),
    "sensors/ground_velocity": (
        _TWIST_COVARIANCE,
        42,
        (0, 1, 6),
        _cols("ground_vx_mps", "ground_vy_mps", "ground_sensor"),
    ),
    "vehicle/twist": (
        _STAMPED.format("Twist"),
        6,
        (0, 1, 5),
        _cols("vx_mps", "vy_mps", "yaw_rate_rps"),
    ),
    "vehicle/pose": (_STAMPED.format("Pose"), 7, (0, 1), _cols("x_m", "y_m")),
    "vehicle/accel": (
        _STAMPED.format("Accel"),
        6,
        (0, 1, 5),
        _cols("ax_mps2", "ay_mps2", "yaw_accel_rps2"),
    ),
    "driver/brake_request": (_ARRAY, 4, (0, 1, 2, 3), _wheel_cols("request_nm")),
    "driver/steering_angle": (_FLOAT, 1, (0,), _cols("steer_meas_rad")),
    "diagnostics/plant": (_ARRAY, 26, tuple(range(26)), _DIAG_COLS),
}
CONTROLLER_TOPICS = {
    "wheel_slip": (_ARRAY, 4, (0, 1, 2, 3), _wheel_cols("slip")),
    "brake_torque": (_ARRAY, 4, (0, 1, 2, 3), _wheel_cols("torque_cmd_nm")),
    "diagnostics/slip_target": (_ARRAY, 4, (0, 1, 2, 3), _wheel_cols("slip_target")),
    "estimate/velocity": (
        _ARRAY,
        3,
        (0, 1, 2),
        _cols("vx_est_mps", "vy_est_mps", "yaw_rate_est_rps"),
    ),
    "steering_correction": (_FLOAT, 1, (0,), _cols("steer_correction_rad")),
}
#: who publishes each controller topic (their fallback event names the controller)
PUBLISHER = {name: contract.BY_NAME[name].publisher for name in CONTROLLER_TOPICS}
EVENTS, RUN_STATUS = contract.EVENTS.name, contract.RUN_STATUS.name


def _name(topic: str) -> str:
    return topic if topic == "/clock" else topic.lstrip("/")


@dataclass
class BagSeries:
    """What :func:`read_bag` read: the series and what is wrong with the bag."""

    series: TimeSeries
    steps: int  # rows of ``series``: the steps every per-step topic has whole
    expected_steps: int | None  # what the summary, metadata.yaml or run status say the run
    # had; None when nothing says (a cut file without metadata.yaml)
    counts: dict[str, int]  # messages read whole per bag topic
    problems: list[str] = field(default_factory=list)  # damage, one sentence each
    notes: list[str] = field(default_factory=list)  # not damage (a controller the plant replaced)
    custom_data: dict[str, str] = field(default_factory=dict)  # the bag's scenario and mode
    fallback_controllers: set[str] = field(default_factory=set)

    @property
    def damaged(self) -> bool:
        return bool(self.problems)

    def steps_read(self) -> str:
        """``read N of M steps`` (or, M unknown, ``read N steps, of how many is not known``)."""
        if self.expected_steps is None:
            return f"read {self.steps} steps, of how many is not known"
        return f"read {self.steps} of {self.expected_steps} steps"

    def headline(self) -> str:
        """``read N of M steps; <problem>; <problem>``."""
        return "; ".join([self.steps_read(), *self.problems])


def count_mismatch(what: str, listed: dict[str, int], read: dict[str, int]) -> str | None:
    """One sentence on the topics whose ``listed`` and ``read`` counts differ, or None."""
    differ = [t for t in sorted(set(listed) | set(read)) if listed.get(t, 0) != read.get(t, 0)]
    if not differ:
        return None
    shown = "; ".join(f"{t}: {listed.get(t, 0)} listed, {read.get(t, 0)} read" for t in differ[:3])
    more = f"; and {len(differ) - 3} more topics" if len(differ) > 3 else ""
    return f"{what} counts differ from the messages read ({shown}{more})"


def read_bag(path: Path, config: Config, fallback_controllers: set[str] | None = None) -> BagSeries:
    """Stream the bag at ``path`` (a bag directory or one .mcap file) into a series.

    ``fallback_controllers``: controllers the caller knows the plant replaced (e.g. from
    metrics.json), added to the fallback events found in the bag.  Raises
    :class:`BagError` for a path that is not a bag or a bag with none of the per-step
    topics; every other problem goes into the result's ``problems``.
    """
    path = Path(path)
    reader = BagReader(path)
    info = reader.topics()
    planned = reader.summary_counts()  # what the writer said it wrote
    problems: list[str] = []
    tracks = _tracks(path, reader, info, round(config.sim.control_period_s * NS), problems)
    events, statuses = _read_messages(reader, info, tracks)
    custom = reader.custom_data()
    events, status = _this_run(custom.get("abgs_run_id"), events, statuses)

    stopped_early = bool(reader.problems)  # then counts at the cut differ by nature
    problems[:0] = reader.problems
    closed_as = custom.get("abgs_status", "complete")
    if closed_as != "complete":  # the recorder closed the bag when the run stopped early
        problems.append(
            f"the recorder closed the bag before the run finished (abgs_status: {closed_as})"
        )
    read_counts = {t: 0 for t in info}  # every topic of the bag, those with none read too
    read_counts.update(reader.read_counts or {})
    counts = dict(read_counts)
    for topic, track in tracks.items():
        counts[topic] = track.count  # decoded whole, up to the first unreadable one
        if track.stopped:
            problems.append(track.stopped)
    listed = _check_stated_counts(reader, planned, read_counts, stopped_early, problems)
    steps, most = _plant_steps(tracks, read_counts, stopped_early, problems)
    plant_names = {bag_name(n) for n in PLANT_TOPICS}
    claims = [
        *(n for t, n in (planned or {}).items() if t in plant_names),
        *(n for t, n in listed.items() if t in plant_names),
    ]
    if status.get("state") == "finished" and isinstance(status.get("steps"), int):
        claims.append(status["steps"])
    fallback = {str(e.get("controller")) for e in events if e.get("kind") == "fallback"}
    fallback |= set(fallback_controllers or ())
    steps, notes = _controller_steps(
        tracks, steps, most, read_counts, fallback, stopped_early, problems
    )
    # what the run had: what the writer, metadata.yaml or the plant said; else, for a file
    # read to its end, what was read; for a cut one, nothing known
    expected = max(claims + [steps]) if claims or not stopped_early else None
    series = _assemble(tracks, steps, config)
    return BagSeries(series, steps, expected, counts, problems, notes, custom, fallback)


def _tracks(
    path: Path, reader: BagReader, info: dict, period_ns: int, problems: list[str]
) -> dict[str, TopicTrack]:
    """A track per per-step topic in ``info`` (the reader's topics), by bag topic; a
    missing plant topic or a topic of another type is a problem.  BagError when the bag
    has none of them."""
    known = {**PLANT_TOPICS, **CONTROLLER_TOPICS}
    present = {_name(t): t for t in info}
    if not set(known) & set(present) and not reader.problems:  # a damaged one may have lost them
        raise BagError(
            f"{path}: none of the per-step topics of a graph run "
            f"(it has {', '.join(sorted(info)) or 'no topics'})"
        )
    tracks: dict[str, TopicTrack] = {}
    absent = [bag_name(n) for n in PLANT_TOPICS if n not in present]
    if absent:
        problems.append(f"the plant's per-step topics {', '.join(absent)} are not in the bag")
    for name, (type_name, size, keep, cols) in known.items():
        if name not in present:
            continue
        got = info[present[name]].type_name
        if got != type_name:
            problems.append(f"{present[name]} has type {got}, not {type_name}; not read")
            continue
        tracks[present[name]] = TopicTrack(name, type_name, size, keep, cols, period_ns)
    return tracks


def _read_messages(
    reader: BagReader, info: dict, tracks: dict[str, TopicTrack]
) -> tuple[list, list]:
    """One pass over the bag: per-step messages into their tracks; the JSON payloads of
    the events and run status topics returned, (events, statuses)."""
    events: list[dict] = []
    statuses: list[dict] = []
    wanted = set(tracks) | {t for t in info if _name(t) in (EVENTS, RUN_STATUS)}
    for topic, data, _ in reader.raw_messages(wanted):
        track = tracks.get(topic)
        if track is not None:
            track.add(data)
            continue
        try:
            payload = json.loads(decode_string(data))
        except (ValueError, struct.error, BadMessage):
            continue  # a status message we cannot read says nothing either way
        if isinstance(payload, dict):
            (events if _name(topic) == EVENTS else statuses).append(payload)
    return events, statuses


def _this_run(run_id: str | None, events: list[dict], statuses: list[dict]) -> tuple[list, dict]:
    """(this run's events, its last status: the last "finished" one if any, else {})."""
    # a domain shared by several graphs: only this run's status and events count
    ours = [p for p in statuses if run_id is None or p.get("run_id") in (None, run_id)]
    events = [e for e in events if run_id is None or e.get("run_id") in (None, run_id)]
    finished = [p for p in ours if p.get("state") == "finished"]
    status = finished[-1] if finished else ours[-1] if ours else {}
    return events, status


def _check_stated_counts(
    reader: BagReader,
    planned: dict[str, int] | None,
    read_counts: dict[str, int],
    stopped_early: bool,
    problems: list[str],
) -> dict[str, int]:
    """Compare what the file's summary and metadata.yaml say the bag holds with what was
    read, each difference a problem; returns metadata.yaml's counts ({} if none)."""
    if planned is None:
        if not stopped_early:
            problems.append(
                "the file has no summary section, so its message counts cannot be checked"
            )
    else:
        problem = count_mismatch("the file's summary section", planned, read_counts)
        if problem:
            problems.append(problem)
    meta, meta_problem = reader.metadata()
    listed: dict[str, int] = {}
    if meta_problem:
        problems.append(meta_problem)
    elif meta is not None:
        try:
            listed = {
                str(t["topic_metadata"]["name"]): int(t["message_count"])
                for t in meta.get("topics_with_message_count") or []
            }
        except (KeyError, TypeError, ValueError) as exc:
            problems.append(f"metadata.yaml: unreadable topic counts ({type(exc).__name__}: {exc})")
        else:
            problem = count_mismatch("metadata.yaml", listed, read_counts)
            if problem:
                problems.append(problem)
    return listed


def _plant_steps(
    tracks: dict[str, TopicTrack],
    read_counts: dict[str, int],
    stopped_early: bool,
    problems: list[str],
) -> tuple[int, int]:
    """(steps every plant topic has whole, the most messages a plant topic has); unequal
    plant topics in a bag read to its end are a problem."""
    plant = {t: tr for t, tr in tracks.items() if tr.name in PLANT_TOPICS}
    steps = min(tr.count for tr in plant.values()) if len(plant) == len(PLANT_TOPICS) else 0
    in_file = {t: read_counts.get(t, 0) for t in plant}  # messages, decodable or not
    most = max(in_file.values(), default=0)
    if min(in_file.values(), default=0) != most and not stopped_early:
        short = ", ".join(f"{t} {n}" for t, n in in_file.items() if n != most)
        problems.append(
            f"the plant's per-step topics have unequal counts ({short}; the others {most})"
        )
    return steps, most


def _controller_steps(
    tracks: dict[str, TopicTrack],
    steps: int,
    most: int,
    read_counts: dict[str, int],
    fallback: set[str],
    stopped_early: bool,
    problems: list[str],
) -> tuple[int, list[str]]:
    """(steps, notes) with the controllers' topics: one the plant's fallback replaced
    (a fallback event names its controller) is a note and leaves the steps as they are;
    any other shortfall is a problem and cuts the steps to it."""
    controllers = {t: tr for t, tr in tracks.items() if tr.name in CONTROLLER_TOPICS}
    replaced = {
        t
        for t, tr in controllers.items()
        if PUBLISHER[tr.name] in fallback and not tr.stopped and tr.count < steps
    }
    for topic, tr in controllers.items():
        if topic in replaced:
            continue
        unequal = tr.count < steps or read_counts.get(topic, 0) > most
        if unequal and not (stopped_early or tr.stopped):  # else already said, or expected
            problems.append(
                f"{topic} has {read_counts.get(topic, 0)} messages, the plant's topics "
                f"{most}, and no fallback event names {PUBLISHER[tr.name]}"
            )
        steps = min(steps, tr.count)  # a shortfall nothing explains: no stand-in values either
    notes = [
        f"{t}: {tr.count} of {steps} steps; {PUBLISHER[tr.name]} stopped answering and the "
        f"plant's fallback stands in from step {tr.count}"
        for t, tr in controllers.items()
        if t in replaced and tr.count < steps
    ]
    return steps, notes


def _assemble(tracks: dict[str, TopicTrack], steps: int, config: Config) -> TimeSeries:
    """The (columns, steps) array from the tracks, freeing each topic's values once
    copied: the peak is about one series plus the largest topic, not two series."""
    data = np.empty((len(COLUMNS), steps), dtype=np.float64)  # pages come as they are written
    data[_COL["time_s"]] = np.arange(steps, dtype=np.float64) * config.sim.control_period_s
    filled = {_COL["time_s"]}
    short: dict[str, int] = {name: 0 for name in CONTROLLER_TOPICS}  # controller topic -> rows read
    for tr in tracks.values():
        n = min(tr.count, steps)
        if tr.cols:
            values = np.frombuffer(tr.values, dtype=np.float64).reshape(-1, len(tr.cols))
            data[tr.cols, :n] = values[:n].T
            del values  # releases the array('d') buffer, so that it can go
            filled.update(tr.cols)
        tr.values = None
        if tr.name in short:
            short[tr.name] = n
    request = _wheel_cols("request_nm")
    for name, n in short.items():  # the plant's fallback, from where a controller stopped
        cols = CONTROLLER_TOPICS[name][3]
        if n >= steps:
            continue
        if name == "brake_torque":
            data[cols, n:] = data[request, n:]  # the driver's request
        else:
            data[cols, n:] = {
                "wheel_slip": np.nan,
                "steering_correction": 0.0,
                "diagnostics/slip_target": config.slip.target_slip,
                "estimate/velocity": np.nan,
            }[name]
        filled.update(cols)
    if GROUND_SENSOR in filled:
        data[GROUND_SENSOR] += 1.0
    missing = sorted(set(range(len(COLUMNS))) - filled)
    if missing:
        data[missing, :] = np.nan  # a plant topic not read: then there are no steps anyway
    return TimeSeries.from_columns(data)


def series_from_bag(path: Path, config: Config) -> TimeSeries:
    """The series of the bag at ``path``: what is readable (:func:`read_bag` says what is
    wrong with it)."""
    return read_bag(Path(path), config).series
