"""Rows of a run at control samples and contact events, stacked into result columns.

One row per control sample and per contact event: time [s], the state y = (q [rad],
v [rad/s], z [N m]) of eqs 1-5, the held torque [N m], the wall force [N] and gap [m] of eq 6,
the tip position [m] and the force sensor's reading [N] (world axes; on an event row, the
last sample's, held like the torque); plus the controller's telemetry per sample.
`pegasus.simulator` turns the columns into a `SimulationResult`. Kept apart from the
integration loop so the loop reads as the algorithm only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.integration.layouts import FORCE, GAP, TIP
from pegasus.integration.plant import _Plant

FloatArray = NDArray[np.float64]


class _Column:
    """One result column: rows appended one by one or in blocks, stacked once.

    Single rows wait in a list and become one block when a block arrives or at the end, so
    the rows keep their order and a long compiled run (blocks of up to 4096 rows) is one
    concatenation instead of a stack of thousands of small arrays.
    """

    def __init__(self) -> None:
        self.blocks: list[np.ndarray] = []
        self.pending: list[Any] = []

    def append(self, row: Any) -> None:
        self.pending.append(row)

    def extend(self, block: np.ndarray) -> None:
        self._flush()
        self.blocks.append(block)

    def _flush(self) -> None:
        if self.pending:
            self.blocks.append(np.array(self.pending))
            self.pending = []

    def stack(self, dtype: type, width: int | None) -> np.ndarray:
        """All rows, shape (N,) or (N, width)."""
        self._flush()
        shape = (-1,) if width is None else (-1, width)
        if not self.blocks:
            return np.zeros((0,) if width is None else (0, width), dtype=dtype)
        return np.concatenate([np.asarray(b, dtype=dtype).reshape(shape) for b in self.blocks])


class _Recorder:
    """Result columns, appended during the run and stacked once at its end."""

    def __init__(self) -> None:
        self.rows: dict[str, _Column] = {
            k: _Column() for k in ("t", "y", "tau", "F", "gap", "tip", "sample", "fm")
        }
        self.tele: dict[str, list[Any]] = {}  # Python controllers: values per sample
        self.tele_t = _Column()
        self.tele_rows = _Column()  # compiled controller: packed rows (4 n + 1,)

    def add(
        self,
        plant: _Plant,
        t: float,
        y: FloatArray,
        tau: FloatArray,
        sample: bool = True,
        sample_info: FloatArray | None = None,
        measured_force: FloatArray | None = None,
    ) -> None:
        n = plant.n
        r = self.rows
        r["fm"].append(np.zeros(3) if measured_force is None else measured_force.copy())
        r["t"].append(t)
        r["y"].append(y.copy())  # the whole state; split in `columns`
        r["tau"].append(tau.copy())
        if sample_info is None:
            q, v = y[:n], y[n : 2 * n]
            g, F, _ = plant.contact(q, v)
            r["F"].append(F)
            r["gap"].append(g)
            r["tip"].append(plant.tip(q).copy())
        else:
            r["F"].append(float(sample_info[FORCE]))
            r["gap"].append(float(sample_info[GAP]))
            r["tip"].append(sample_info[TIP : TIP + 3].copy())
        r["sample"].append(sample)

    def add_rows(
        self, t: FloatArray, Y: FloatArray, tau: FloatArray, sample_info: FloatArray,
        measured_force: FloatArray,
    ) -> None:
        """Control-sample rows in bulk (compiled loop).

        Times (K,), states (K, 3n), torques (K, n), the sample information (K, 5)
        (`pegasus.integration.layouts`), sensor readings (K, 3).
        """
        r = self.rows
        r["fm"].extend(measured_force.copy())
        r["t"].extend(t.copy())
        r["y"].extend(Y.copy())
        r["tau"].extend(tau.copy())
        r["gap"].extend(sample_info[:, GAP].copy())
        r["F"].extend(sample_info[:, FORCE].copy())
        r["tip"].extend(sample_info[:, TIP : TIP + 3].copy())
        r["sample"].extend(np.ones(len(t), dtype=bool))

    def add_telemetry_rows(self, t: FloatArray, rows: FloatArray) -> None:
        """`add_telemetry_row` in bulk: times (K,), rows (K, 4 n + 1)."""
        self.tele_t.extend(t.copy())
        self.tele_rows.extend(rows.copy())

    def add_telemetry(self, t: float, values: dict[str, FloatArray]) -> None:
        if not values:
            return
        self.tele_t.append(t)
        for k, val in values.items():
            self.tele.setdefault(k, []).append(np.array(val, dtype=float, copy=True))

    def add_telemetry_columns(self, t: FloatArray, columns: dict[str, FloatArray]) -> None:
        """Named telemetry of a compiled law in bulk: times (K,), each column (K, n)."""
        self.tele_t.extend(t.copy())
        for k, rows in columns.items():
            self.tele.setdefault(k, []).extend(np.array(rows, dtype=float, copy=True))

    def add_telemetry_extra(self, columns: dict[str, FloatArray]) -> None:
        """More named columns for the rows just added (their times are added already): (K, m)."""
        for k, col in columns.items():
            self.tele.setdefault(k, []).extend(np.array(col, dtype=float, copy=True))

    def add_telemetry_row(self, t: float, row: FloatArray) -> None:
        """Telemetry of the compiled controller: [s, u_inf, x3_hat, x4_hat, F] (4 n + 1,)."""
        self.add_telemetry_rows(np.array([t]), row[None, :])

    def _telemetry(self, n: int) -> dict[str, Any]:
        tele: dict[str, Any] = {}
        ts = self.tele_t.stack(float, None)
        if len(ts):
            tele["t"] = ts
        rows = self.tele_rows.stack(float, 4 * n + 1)
        if len(rows):
            from pegasus.integration.controller_params import split_telemetry

            tele.update(split_telemetry(rows, n))
        for k, vals in self.tele.items():
            try:
                tele[k] = np.array(vals, dtype=float)
            except ValueError:  # ragged telemetry: keep as object array
                tele[k] = np.array(vals, dtype=object)
        return tele

    def columns(self, n: int) -> dict[str, Any]:
        """The rows as the time-major arrays of `SimulationResult` (n joints)."""
        r = self.rows
        Y = r["y"].stack(float, 3 * n)
        return {
            "t": r["t"].stack(float, None),
            "q": Y[:, :n].copy(),
            "v": Y[:, n : 2 * n].copy(),
            "friction_state": Y[:, 2 * n :].copy(),
            "tau": r["tau"].stack(float, n),
            "contact_force": r["F"].stack(float, None),
            "gap": r["gap"].stack(float, None),
            "tip_position": r["tip"].stack(float, 3),
            "is_sample": r["sample"].stack(bool, None),
            "measured_force": r["fm"].stack(float, 3),
            "telemetry": self._telemetry(n),
        }
