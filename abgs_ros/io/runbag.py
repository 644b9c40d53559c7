"""A graph run's bag written from an in-process time series, without the node graph.

:func:`write_run_bag` lays out a bag exactly as the recorder node does (the
per-step topics of ``ros/transport/contract.py``, one message per step with log time
``k * control_period``, then ``/diagnostics/run_status`` "finished", the same as a
``/diagnostics`` DiagnosticArray, and the custom metadata; the 3D view's ``/markers``
are left out), encoding each row of a :class:`~abgs_ros.sim.timeseries.TimeSeries` back
into the messages the plant and the controllers would have published.  Reading it
back with :func:`abgs_ros.io.bag_series.series_from_bag` gives the same rows.

It exists so that tests and measurements (damaged bags, memory on a 200 s run) can
have a realistic bag in seconds instead of a ROS graph run of minutes.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from ..ros.transport import cdr, contract, messages
from ..sim.timeseries import COLUMNS, TimeSeries
from .bag import BagWriter, qos_profiles_yaml
from .diagnostics import RunDiagnostics


def _bag_topics(topics) -> tuple[tuple[str, str], ...]:
    """(bag topic, type) of contract topics: their names as the recorder writes them."""
    return tuple(("/" + t.name.lstrip("/"), t.type_name) for t in topics)


#: in the order the recorder writes one step
STEP_TOPICS = _bag_topics(contract.STEP_TOPICS)
STATUS_TOPICS = _bag_topics((contract.EVENTS, contract.RUN_STATUS, contract.DIAGNOSTICS))
_HISTORY_DEPTH = contract.LOCKSTEP_HISTORY_DEPTH  # what the recorder offers


def _col(name: str) -> int:
    return COLUMNS.index(name)


def _wheels(prefix: str) -> slice:
    start = _col(f"{prefix}_fl")
    return slice(start, start + 4)


def encode_string(text: str) -> bytes:
    """A serialized std_msgs/String (CDR little endian)."""
    data = text.encode() + b"\x00"
    return cdr.HEADER + len(data).to_bytes(4, "little") + data


def step_messages(k: int, row: list[float], period_ns: int) -> list[tuple[str, bytes]]:
    """The per-step messages of step ``k`` whose series row is ``row``."""
    t = k * period_ns
    yaw = row[_col("yaw_rad")]
    diag = [
        yaw,
        *row[_col("fz_n_fl") : _col("susp_zurd_mps") + 1],
        *row[_wheels("omega_rps")],
        row[_col("steer_driver_rad")],
    ]
    ground = None
    if row[_col("ground_sensor")] == 1.0:
        ground = (row[_col("ground_vx_mps")], row[_col("ground_vy_mps")])
    imu = [row[_col(name)] for name in ("imu_ax_mps2", "imu_ay_mps2", "imu_yaw_rate_rps")]
    estimate = [row[_col(name)] for name in ("vx_est_mps", "vy_est_mps", "yaw_rate_est_rps")]
    return [
        ("/clock", cdr.encode_clock(t)),
        ("/wheel_speeds", cdr.encode_array(row[_wheels("omega_meas_rps")])),
        ("/imu", messages.encode_imu(t, imu[:2], imu[2])),
        ("/sensors/ground_velocity", messages.encode_ground_velocity(t, ground)),
        (
            "/vehicle/twist",
            cdr.encode_twist(
                t,
                "base_link",
                (row[_col("vx_mps")], row[_col("vy_mps")], 0.0),
                (0.0, 0.0, row[_col("yaw_rate_rps")]),
            ),
        ),
        (
            "/vehicle/pose",
            cdr.encode_pose(
                t,
                "odom",
                (row[_col("x_m")], row[_col("y_m")], 0.0),
                (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)),
            ),
        ),
        (
            "/vehicle/accel",
            cdr.encode_twist(
                t,
                "base_link",
                (row[_col("ax_mps2")], row[_col("ay_mps2")], 0.0),
                (0.0, 0.0, row[_col("yaw_accel_rps2")]),
            ),
        ),
        ("/driver/brake_request", cdr.encode_array(row[_wheels("request_nm")])),
        ("/driver/steering_angle", cdr.encode_float64(row[_col("steer_meas_rad")])),
        ("/diagnostics/plant", cdr.encode_array(diag, "value")),
        ("/wheel_slip", cdr.encode_array(row[_wheels("slip")])),
        ("/brake_torque", cdr.encode_array(row[_wheels("torque_cmd_nm")])),
        ("/diagnostics/slip_target", cdr.encode_array(row[_wheels("slip_target")])),
        ("/estimate/velocity", messages.estimate_array(estimate)),
        ("/steering_correction", cdr.encode_float64(row[_col("steer_correction_rad")])),
    ]


def write_run_bag(
    series: TimeSeries,
    directory: str | os.PathLike[str],
    period_s: float,
    scenario: str,
    mode: str,
    *,
    chunk_size: int = 1024 * 1024,
    compression: str = "zstd",
    metrics: dict | None = None,
) -> Path:
    """Write ``series`` as the recorder's bag in ``directory`` (replacing a bag there);
    with ``metrics``, also ``metrics.json`` (written last, as the recorder does), its
    ``messages`` set to the bag's counts.  Returns the .mcap path."""
    directory = Path(directory)
    period_ns = round(period_s * cdr.NS)
    writer = BagWriter(directory, overwrite=True, chunk_size=chunk_size, compression=compression)
    try:
        for topic, type_name in STEP_TOPICS:
            writer.add_topic(topic, type_name, qos_profiles_yaml(_HISTORY_DEPTH))
        for topic, type_name in STATUS_TOPICS:
            writer.add_topic(topic, type_name, qos_profiles_yaml(100, durability="transient_local"))
        steps = len(series)
        data = series.columns()
        block = 4096  # rows as Python floats a block at a time: never the whole series as lists
        for start in range(0, steps, block):
            for i, row in enumerate(
                np.ascontiguousarray(data[:, start : start + block].T).tolist()
            ):
                for topic, payload in step_messages(start + i, row, period_ns):
                    writer.write(topic, payload, (start + i) * period_ns)
        status = {"state": "finished", "steps": steps, "sim_time_s": (steps - 1) * period_s}
        last_ns = max(steps - 1, 0) * period_ns
        writer.write("/diagnostics/run_status", encode_string(json.dumps(status)), last_ns)
        diagnostics = RunDiagnostics("", scenario, mode)
        diagnostics.state, diagnostics.steps = "finished", steps
        writer.write("/diagnostics", diagnostics.encode(last_ns), last_ns)
        counts = writer.message_counts()
        writer.close({"abgs_scenario": scenario, "abgs_mode": mode})
    finally:
        writer.close()
    if metrics is not None:
        metrics = dict(metrics, messages=counts, missing_messages={}, events=[])
        tmp = directory / "metrics.json.tmp"
        tmp.write_text(json.dumps(metrics, indent=2) + "\n")
        os.replace(tmp, directory / "metrics.json")
    return writer.mcap_path
