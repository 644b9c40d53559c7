"""The 3D view of a run: visualization_msgs/MarkerArray in the odom frame.

Each array holds the car's body (a box around the axles, as long as the wheelbase plus
a metre), its four wheels (cylinders on the track width, the front ones turned by the
road-wheel angle, driver's plus correction), each coloured by its true slip against
the slip controller's target (green at none, yellow at the target, red at twice it
and beyond), the driven path and the driver's intended path from brake onset (as
sim/metrics.py's intended_path: curvature delta_driver / (L + K_us v^2) along the
distance travelled).  Paths keep a point every :data:`PATH_SPACING_M`.

:class:`MarkerFeed` makes them from the bag's own messages as they pass (io/run_tee.py):
it looks at the steps on a :data:`MARKER_RATE_HZ` grid of simulated time only, and
returns an array once every input of such a step has come.  Nothing here reads the
per-step topics of other steps, so the cost is that of 20 arrays per simulated second.
"""

from __future__ import annotations

import math

from ..ros.transport import cdr
from .msgdefs import dict_encoder

TYPE_NAME = "visualization_msgs/msg/MarkerArray"
TOPIC = "/markers"
#: arrays per second of simulated time (a viewer's frame rate, not the control rate)
MARKER_RATE_HZ = 20.0
#: driven and intended path: a new point once the car moved this far [m]
PATH_SPACING_M = 0.25
#: at most this many points per path (the newest kept)
PATH_POINTS_MAX = 4000
FRAME = "odom"
#: the bag topics a marker needs, each at its step
INPUTS = (
    "/vehicle/pose",
    "/vehicle/twist",
    "/diagnostics/plant",
    "/diagnostics/slip_target",
    "/steering_correction",
)
_CUBE, _CYLINDER, _LINE_STRIP = 1, 3, 4
_NS = 1_000_000_000
_DIAG_YAW, _DIAG_SLIP, _DIAG_STEER = 0, 9, 25  # contract.PLANT_DIAGNOSTICS_LAYOUT


def marker_geometry(config, scenario_name: str) -> dict:
    """The plain numbers a :class:`MarkerFeed` needs (picklable, for a helper process)."""
    from ..sim.scenario import Driver

    v = config.vehicle
    scenario = config.scenario(scenario_name)
    return {
        "lf_m": v.cg_to_front_axle_m,
        "lr_m": v.cg_to_rear_axle_m,
        "track_m": v.track_width_m,
        "wheel_radius_m": v.wheel_radius_m,
        "understeer_gradient_s2pm": Driver.for_scenario(config, scenario).understeer_gradient,
        "brake_onset_s": scenario.brake_onset_s,
        "period_ns": round(config.sim.control_period_s * _NS),
    }


def _quat_yaw(yaw: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def _quat_wheel(yaw: float) -> dict:
    """A cylinder (axis z) lying on its side, axis along the wheel's axle, at ``yaw``."""
    c, s, h = math.cos(yaw / 2), math.sin(yaw / 2), math.sqrt(0.5)
    return {"x": c * h, "y": s * h, "z": s * h, "w": c * h}


def slip_colour(slip: float, target: float) -> dict:
    """Green (no slip) - yellow (|slip| = |target|) - red (twice the target or more)."""
    ratio = abs(slip) / max(abs(target), 1e-3)
    if ratio <= 1.0:
        return {"r": ratio, "g": 1.0, "b": 0.0, "a": 1.0}
    return {"r": 1.0, "g": max(0.0, 2.0 - ratio), "b": 0.0, "a": 1.0}


class _Path:
    def __init__(self):
        self.points: list[dict] = []

    def add(self, x: float, y: float, force: bool = False) -> None:
        last = self.points[-1] if self.points else None
        if force or last is None or math.hypot(x - last["x"], y - last["y"]) >= PATH_SPACING_M:
            self.points.append({"x": x, "y": y, "z": 0.05})
            del self.points[:-PATH_POINTS_MAX]


class MarkerFeed:
    """Markers from the messages of the steps on the marker grid, as they come."""

    def __init__(self, geometry: dict):
        self.g = geometry
        self.every_ns = max(geometry["period_ns"], round(_NS / MARKER_RATE_HZ))
        self._pending: dict[int, dict[str, bytes]] = {}
        self.driven = _Path()
        self.intended = _Path()
        self._intent: tuple | None = None  # (x, y, heading, curvature, last x, last y)

    def take(self, topic: str, data: bytes, log_time_ns: int) -> list[tuple[int, bytes]]:
        """(log time, MarkerArray) of every step this message completes (none mostly)."""
        if topic not in INPUTS or log_time_ns % self.every_ns:
            return []
        got = self._pending.setdefault(log_time_ns, {})
        got[topic] = data
        if len(got) < len(INPUTS):
            return []
        del self._pending[log_time_ns]
        for stale in [t for t in self._pending if t < log_time_ns - 100 * self.every_ns]:
            del self._pending[stale]  # a step whose controller topics will never come
        return [(log_time_ns, self.array(log_time_ns, got))]

    def array(self, stamp_ns: int, got: dict[str, bytes]) -> bytes:
        g = self.g
        _, pose = cdr.decode_stamped(got["/vehicle/pose"], 7)
        _, twist = cdr.decode_stamped(got["/vehicle/twist"], 6)
        diag = cdr.decode_array(got["/diagnostics/plant"])
        targets = cdr.decode_array(got["/diagnostics/slip_target"])
        correction = cdr.decode_float64(got["/steering_correction"])
        x, y, yaw = pose[0], pose[1], diag[_DIAG_YAW]
        steer = diag[_DIAG_STEER]
        self.driven.add(x, y)
        self._follow_intent(stamp_ns, x, y, yaw, twist[0], twist[1], steer)
        header = {"stamp": {"sec": stamp_ns // _NS, "nanosec": stamp_ns % _NS}, "frame_id": FRAME}
        lf, lr, track, r = g["lf_m"], g["lr_m"], g["track_m"], g["wheel_radius_m"]
        cos, sin = math.cos(yaw), math.sin(yaw)

        def at(dx: float, dy: float, z: float) -> dict:
            return {"x": x + dx * cos - dy * sin, "y": y + dx * sin + dy * cos, "z": z}

        body = _marker(header, "body", 0, _CUBE)
        body["pose"] = {"position": at((lf - lr) / 2, 0.0, 0.75), "orientation": _quat_yaw(yaw)}
        body["scale"] = {"x": lf + lr + 1.0, "y": track, "z": 0.9}
        body["color"] = {"r": 0.55, "g": 0.6, "b": 0.7, "a": 0.6}
        markers = [body]
        corners = ((lf, track / 2), (lf, -track / 2), (-lr, track / 2), (-lr, -track / 2))
        for i, (dx, dy) in enumerate(corners):
            wheel = _marker(header, "wheels", i, _CYLINDER)
            turn = yaw + (steer + correction if i < 2 else 0.0)
            wheel["pose"] = {"position": at(dx, dy, r), "orientation": _quat_wheel(turn)}
            wheel["scale"] = {"x": 2 * r, "y": 2 * r, "z": 0.22}
            wheel["color"] = slip_colour(diag[_DIAG_SLIP + i], targets[i])
            markers.append(wheel)
        for ns, path, colour in (
            ("driven_path", self.driven, {"r": 0.2, "g": 0.5, "b": 1.0, "a": 1.0}),
            ("intended_path", self.intended, {"r": 1.0, "g": 1.0, "b": 1.0, "a": 0.8}),
        ):
            line = _marker(header, ns, 0, _LINE_STRIP)
            line["scale"] = {"x": 0.08, "y": 0.0, "z": 0.0}
            line["color"] = colour
            line["points"] = list(path.points)
            markers.append(line)
        return dict_encoder(TYPE_NAME)({"markers": markers})

    def _follow_intent(self, stamp_ns, x, y, yaw, vx, vy, steer) -> None:
        """The intended path one sample on: from brake onset, the driver's curvature
        integrated over the distance the car travelled (trapezoidal, midpoint heading)."""
        if stamp_ns < self.g["brake_onset_s"] * _NS:
            return
        g = self.g
        wheelbase = g["lf_m"] + g["lr_m"]
        kappa = steer / (wheelbase + g["understeer_gradient_s2pm"] * (vx * vx + vy * vy))
        if self._intent is None:
            self._intent = (x, y, yaw + math.atan2(vy, vx) if vx or vy else yaw, kappa, x, y)
            self.intended.add(x, y, force=True)
            return
        ix, iy, heading, kappa0, lx, ly = self._intent
        ds = math.hypot(x - lx, y - ly)
        new_heading = heading + 0.5 * (kappa0 + kappa) * ds
        mid = 0.5 * (heading + new_heading)
        ix, iy = ix + math.cos(mid) * ds, iy + math.sin(mid) * ds
        self._intent = (ix, iy, new_heading, kappa, x, y)
        self.intended.add(ix, iy)


def _marker(header: dict, ns: str, marker_id: int, kind: int) -> dict:
    return {"header": header, "ns": ns, "id": marker_id, "type": kind, "action": 0}
