"""A run's time series: one row per control step, the columns named with their units.

The same columns come from the in-process engine (``append``) and from a graph run's
bag (built by the reader from the recorded topics), so metrics are computed from one
representation only.  Written as CSV with a header line (``timeseries.csv``).
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import numpy as np

W = ("fl", "fr", "rl", "rr")


def _wheels(prefix: str) -> list[str]:
    return [f"{prefix}_{w}" for w in W]


COLUMNS: tuple[str, ...] = tuple(
    ["time_s", "x_m", "y_m", "yaw_rad", "vx_mps", "vy_mps", "yaw_rate_rps",
     "ax_mps2", "ay_mps2", "yaw_accel_rps2"]
    + _wheels("omega_rps") + _wheels("request_nm") + ["steer_driver_rad"]
    + _wheels("slip") + _wheels("torque_cmd_nm") + ["steer_correction_rad"]
    + _wheels("slip_target") + _wheels("fz_n") + _wheels("torque_applied_nm") + _wheels("slip_true")
    + ["susp_z_m", "susp_zd_mps", "susp_theta_rad", "susp_thetad_rps",
       "susp_zuf_m", "susp_zufd_mps", "susp_zur_m", "susp_zurd_mps"])


class TimeSeries:
    def __init__(self):
        self.rows: list[list[float]] = []
        self._arrays: tuple[int, dict[str, np.ndarray]] | None = None  # (rows then, columns)

    def append(self, sensors, slip: Sequence[float], torque: Sequence[float], correction: float,
               targets: Sequence[float]) -> None:
        s = sensors
        self.rows.append([s.time_s, *s.pose[:2], s.pose[2], *s.twist, *s.accel, *s.wheel_speeds,
                          *s.brake_request, s.steering_angle, *slip, *torque, correction, *targets,
                          *s.normal_loads, *s.applied_torque, *s.true_slip, *s.suspension])

    def append_row(self, row: Sequence[float]) -> None:
        if len(row) != len(COLUMNS):
            raise ValueError(f"a row has {len(COLUMNS)} columns, got {len(row)}")
        self.rows.append(list(row))

    def __len__(self) -> int:
        return len(self.rows)

    def arrays(self) -> dict[str, np.ndarray]:
        """Column name -> array; built once per length of the series, not per call."""
        if self._arrays is None or self._arrays[0] != len(self.rows):
            data = np.asarray(self.rows, dtype=np.float64).reshape(-1, len(COLUMNS))
            self._arrays = (len(self.rows), {name: data[:, j] for j, name in enumerate(COLUMNS)})
        return self._arrays[1]

    def wheels(self, prefix: str) -> np.ndarray:
        """(steps, 4) array of a per-wheel column group."""
        a = self.arrays()
        return np.stack([a[c] for c in _wheels(prefix)], axis=1)

    def write_csv(self, path: Path) -> None:
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(COLUMNS)
            for row in self.rows:
                writer.writerow([repr(float(v)) for v in row])  # repr round-trips float64 exactly

    @classmethod
    def read_csv(cls, path: Path) -> "TimeSeries":
        ts = cls()
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader)
            if tuple(header) != COLUMNS:
                raise ValueError(f"{path}: not an abgs time series (unexpected columns)")
            for row in reader:
                ts.rows.append([float(v) for v in row])
        return ts
