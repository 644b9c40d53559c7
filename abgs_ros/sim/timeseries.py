"""A run's time series: one row per control step, the columns named with their units.

The same columns come from the in-process engine (``append``) and from a graph run's
bag (built by the reader from the recorded topics), so metrics are computed from one
representation only.  Written as CSV with a header line (``timeseries.csv``).

Storage is compact: one float64 array of shape ``(len(COLUMNS), capacity)``, column
by column, so :meth:`TimeSeries.arrays` hands out contiguous views and never copies.
Rows appended one at a time wait in a short list (at most ``_BLOCK`` rows) and go
into the array a block at a time: a Python list of 52 floats costs about 1.7 kB a
row, the array 416 bytes, which is what keeps a 200 s run (200 000 steps) at tens of
megabytes instead of hundreds.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

W = ("fl", "fr", "rl", "rr")


def _wheels(prefix: str) -> list[str]:
    return [f"{prefix}_{w}" for w in W]


COLUMNS: tuple[str, ...] = tuple(
    [
        "time_s",
        "x_m",
        "y_m",
        "yaw_rad",
        "vx_mps",
        "vy_mps",
        "yaw_rate_rps",
        "ax_mps2",
        "ay_mps2",
        "yaw_accel_rps2",
    ]
    + _wheels("omega_rps")
    + _wheels("request_nm")
    + ["steer_driver_rad"]
    + _wheels("slip")
    + _wheels("torque_cmd_nm")
    + ["steer_correction_rad"]
    + _wheels("slip_target")
    + _wheels("fz_n")
    + _wheels("torque_applied_nm")
    + _wheels("slip_true")
    + [
        "susp_z_m",
        "susp_zd_mps",
        "susp_theta_rad",
        "susp_thetad_rps",
        "susp_zuf_m",
        "susp_zufd_mps",
        "susp_zur_m",
        "susp_zurd_mps",
    ]
    # what the controllers saw: the sensors' readings and the speed estimate
    + _wheels("omega_meas_rps")
    + [
        "imu_ax_mps2",
        "imu_ay_mps2",
        "imu_yaw_rate_rps",
        "steer_meas_rad",
        "ground_vx_mps",
        "ground_vy_mps",
        "ground_sensor",  # 1 when a ground-speed sensor is fitted (ideal sensing), else 0
        "vx_est_mps",
        "vy_est_mps",
        "yaw_rate_est_rps",
    ]
)
_INDEX = {name: j for j, name in enumerate(COLUMNS)}
#: rows converted to the array at once: large enough that numpy's per-call cost vanishes
#: (about 1 us a row, as one np.asarray of all rows at the end cost before), small
#: enough that the waiting lists stay a few megabytes
_BLOCK = 4096


class TimeSeries:
    def __init__(self):
        self._data = np.empty((len(COLUMNS), 0), dtype=np.float64)  # columns x capacity
        self._n = 0  # rows stored in _data
        self._pending: list[list[float]] = []  # rows appended since the last _flush()
        self._arrays: tuple[int, dict[str, np.ndarray]] | None = None  # (rows then, columns)

    @classmethod
    def from_columns(cls, data: np.ndarray) -> TimeSeries:
        """A series over ``data`` of shape ``(len(COLUMNS), steps)`` (kept, not copied,
        when it already is float64 with contiguous columns)."""
        data = np.ascontiguousarray(data, dtype=np.float64)
        if data.ndim != 2 or data.shape[0] != len(COLUMNS):
            raise ValueError(f"columns must have shape ({len(COLUMNS)}, steps), got {data.shape}")
        ts = cls()
        ts._data, ts._n = data, data.shape[1]
        return ts

    def append(
        self,
        sensors,
        slip: Sequence[float],
        torque: Sequence[float],
        correction: float,
        targets: Sequence[float],
        estimate: Sequence[float],
    ) -> None:
        s = sensors
        m = s.measured
        ground = m.ground_velocity
        self._pending.append(
            [
                s.time_s,
                *s.pose[:2],
                s.pose[2],
                *s.twist,
                *s.accel,
                *s.wheel_speeds,
                *s.brake_request,
                s.steering_angle,
                *slip,
                *torque,
                correction,
                *targets,
                *s.normal_loads,
                *s.applied_torque,
                *s.true_slip,
                *s.suspension,
                *m.wheel_speeds,
                *m.accel,
                m.yaw_rate,
                m.steering_angle,
                *((0.0, 0.0, 0.0) if ground is None else (ground[0], ground[1], 1.0)),
                *estimate,
            ]
        )
        if len(self._pending) >= _BLOCK:
            self._flush()

    def append_row(self, row: Sequence[float]) -> None:
        if len(row) != len(COLUMNS):
            raise ValueError(f"a row has {len(COLUMNS)} columns, got {len(row)}")
        self._pending.append(list(row))
        if len(self._pending) >= _BLOCK:
            self._flush()

    def _flush(self) -> None:
        """Move the waiting rows into the array (grown by doubling: amortized O(1))."""
        if not self._pending:
            return
        block = np.array(self._pending, dtype=np.float64).reshape(-1, len(COLUMNS))
        need = self._n + len(block)
        if need > self._data.shape[1]:
            capacity = max(need, 2 * self._data.shape[1], _BLOCK)
            grown = np.empty((len(COLUMNS), capacity), dtype=np.float64)
            grown[:, : self._n] = self._data[:, : self._n]
            self._data = grown
        self._data[:, self._n : need] = block.T
        self._n = need
        self._pending = []

    def __len__(self) -> int:
        return self._n + len(self._pending)

    @property
    def stored(self) -> int:
        """Rows already in the array (the rest wait in a list until the next block)."""
        return self._n

    def column_block(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start`` to ``stop`` (at most :attr:`stored`) as one contiguous float64
        array of shape ``(len(COLUMNS), stop - start)``, column after column: a copy of
        the array's own layout, no float converted (the live view sends these on)."""
        return np.ascontiguousarray(self._data[:, start:stop])

    def pending_bytes(self, start: int) -> bytes:
        """Rows ``start`` (at least :attr:`stored`) to the end, the waiting ones, as
        float64 bytes row after row, without moving them into the array."""
        rows = self._pending[start - self._n :]
        return np.array(rows, dtype=np.float64).tobytes() if rows else b""

    def columns(self) -> np.ndarray:
        """The series as one ``(len(COLUMNS), steps)`` array (a view, not a copy)."""
        self._flush()
        return self._data[:, : self._n]

    @property
    def rows(self) -> list[list[float]]:
        """The rows as lists of floats (a copy: for tests and pickling, not for long runs)."""
        return self.columns().T.tolist()

    @rows.setter
    def rows(self, rows: Sequence[Sequence[float]]) -> None:
        data = np.array(rows, dtype=np.float64).reshape(-1, len(COLUMNS))
        self._data, self._n = np.ascontiguousarray(data.T), len(data)
        self._pending, self._arrays = [], None

    def arrays(self) -> dict[str, np.ndarray]:
        """Column name -> array; built once per length of the series, not per call."""
        data = self.columns()
        if self._arrays is None or self._arrays[0] != self._n:
            self._arrays = (self._n, {name: data[j] for j, name in enumerate(COLUMNS)})
        return self._arrays[1]

    def wheels(self, prefix: str) -> np.ndarray:
        """(steps, 4) array of a per-wheel column group (a copy: the four are adjacent)."""
        j = _INDEX[f"{prefix}_fl"]
        return self.columns()[j : j + 4].T.copy()

    def write_csv(self, path: Path) -> None:
        """Write the CSV whole or not at all (outputs.write_atomic: a temporary name,
        fsync, rename); an OSError becomes a RunFailed naming ``path``."""
        from ..outputs import write_atomic

        data = self.columns()

        def write(temp: Path) -> None:
            with open(temp, "w", newline="") as fh:
                writer = csv.writer(fh)
                writer.writerow(COLUMNS)
                for start in range(0, self._n, _BLOCK):  # Python floats one block at a time
                    for row in data[:, start : start + _BLOCK].T.tolist():
                        writer.writerow([repr(v) for v in row])  # repr round-trips float64

        write_atomic(Path(path), write)

    @classmethod
    def read_csv(cls, path: Path) -> TimeSeries:
        ts = cls()
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader)
            if tuple(header) != COLUMNS:
                raise ValueError(f"{path}: not an abgs time series (unexpected columns)")
            for line, row in enumerate(reader, start=2):
                if len(row) != len(COLUMNS):
                    raise ValueError(
                        f"{path}: line {line} has {len(row)} values, not {len(COLUMNS)}"
                    )
                ts.append_row([float(v) for v in row])
        return ts
