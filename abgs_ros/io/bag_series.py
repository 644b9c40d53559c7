"""A graph run's bag back into the run's time series (the columns of sim/timeseries.py).

The n-th message on each per-step topic is step n; time is n * control_period, as in
the in-process engine, so both engines' series compare exactly.  Messages are decoded
with mcap-ros2-support's CDR decoder from the bag's own ros2msg schemas (no ROS
needed).  A controller that died leaves its topics short: the plant's fallback stands
in for the missing steps (the driver's request, no steering correction).
"""
from __future__ import annotations

from pathlib import Path

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from ..model.params import Config
from ..sim.timeseries import TimeSeries
from .bag import BagReader
from .msgdefs import message_definition


class _Decoders:
    def __init__(self):
        self.factory = DecoderFactory()
        self.cache = {}

    def __call__(self, type_name: str):
        if type_name not in self.cache:
            text = message_definition(type_name).text
            schema = Schema(id=len(self.cache) + 1, name=type_name, encoding="ros2msg", data=text.encode())
            self.cache[type_name] = self.factory.decoder_for("cdr", schema)
        return self.cache[type_name]


def read_topics(path: Path) -> tuple[dict[str, list], list[str]]:
    """Decoded messages per topic (leading '/' stripped except /clock), and reader problems."""
    reader = BagReader(path)
    decode = _Decoders()
    per_topic: dict[str, list] = {}
    for m in reader.messages():
        name = m.topic if m.topic == "/clock" else m.topic.lstrip("/")
        per_topic.setdefault(name, []).append(decode(m.type_name)(m.data))
    return per_topic, list(reader.problems)


def series_from_bag(path: Path, config: Config) -> TimeSeries:
    topics, _problems = read_topics(Path(path))
    period = config.sim.control_period_s
    steps = len(topics.get("/clock", []))
    needed = ("vehicle/twist", "vehicle/pose", "vehicle/accel", "wheel_speeds", "driver/brake_request",
              "driver/steering_angle", "diagnostics/plant")
    for name in needed:
        steps = min(steps, len(topics.get(name, [])))
    series = TimeSeries()
    slip = topics.get("wheel_slip", [])
    torque = topics.get("brake_torque", [])
    target = topics.get("diagnostics/slip_target", [])
    correction = topics.get("steering_correction", [])
    default_target = [config.slip.target_slip] * 4
    for k in range(steps):
        tw = topics["vehicle/twist"][k].twist
        pose = topics["vehicle/pose"][k].pose.position
        acc = topics["vehicle/accel"][k].accel
        request = list(topics["driver/brake_request"][k].data)
        diag = list(topics["diagnostics/plant"][k].data)
        row = [k * period, pose.x, pose.y, diag[0], tw.linear.x, tw.linear.y, tw.angular.z,
               acc.linear.x, acc.linear.y, acc.angular.z,
               *topics["wheel_speeds"][k].data, *request, topics["driver/steering_angle"][k].data,
               *(slip[k].data if k < len(slip) else [float("nan")] * 4),
               *(torque[k].data if k < len(torque) else request),
               correction[k].data if k < len(correction) else 0.0,
               *(target[k].data if k < len(target) else default_target),
               *diag[1:]]
        series.append_row([float(v) for v in row])
    return series
