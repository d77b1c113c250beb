"""Rows of a run at control samples and contact events, stacked into result columns.

One row per control sample and per contact event: time [s], the state y = (q [rad],
v [rad/s], z [N m]) of eqs 1-5, the held torque [N m], the wall force [N] and gap [m] of eq 6
and the tip position [m]; plus the controller's telemetry per sample. `pegasus.simulator`
turns the columns into a `SimulationResult`. Kept apart from the integration loop so the loop
reads as the algorithm only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.integration.plant import _Plant

FloatArray = NDArray[np.float64]


class _Recorder:
    """Per-row lists, appended during the run and stacked once at its end."""

    def __init__(self) -> None:
        self.rows: dict[str, list[Any]] = {
            k: [] for k in ("t", "q", "v", "z", "tau", "F", "gap", "tip", "sample")
        }
        self.tele: dict[str, list[Any]] = {}
        self.tele_rows: list[FloatArray] = []

    def add(
        self,
        plant: _Plant,
        t: float,
        y: FloatArray,
        tau: FloatArray,
        sample: bool = True,
        sample_info: FloatArray | None = None,
    ) -> None:
        n = plant.n
        r = self.rows
        r["t"].append(t)
        r["q"].append(y.copy())  # the whole state; split in `result`
        r["tau"].append(tau.copy())
        if sample_info is None:
            q, v = y[:n], y[n : 2 * n]
            g, F, _ = plant.contact(q, v)
            r["F"].append(F)
            r["gap"].append(g)
            r["tip"].append(plant.tip(q).copy())
        else:
            r["F"].append(float(sample_info[1]))
            r["gap"].append(float(sample_info[0]))
            r["tip"].append(sample_info[2:5].copy())
        r["sample"].append(sample)

    def add_rows(
        self, t: FloatArray, Y: FloatArray, tau: FloatArray, sample_info: FloatArray
    ) -> None:
        """Control-sample rows in bulk (compiled loop).

        Times (K,), states (K, 3n), torques (K, n), [gap, force, tip] (K, 5).
        """
        r = self.rows
        r["t"].extend(t.tolist())
        r["q"].extend(Y.copy())
        r["tau"].extend(tau.copy())
        r["gap"].extend(sample_info[:, 0].tolist())
        r["F"].extend(sample_info[:, 1].tolist())
        r["tip"].extend(sample_info[:, 2:5].copy())
        r["sample"].extend([True] * len(t))

    def add_telemetry_rows(self, t: FloatArray, rows: FloatArray) -> None:
        """`add_telemetry_row` in bulk: times (K,), rows (K, 4 n + 1)."""
        self.tele.setdefault("t", []).extend(t.tolist())
        self.tele_rows.extend(rows.copy())

    def add_telemetry(self, t: float, values: dict[str, FloatArray]) -> None:
        if not values:
            return
        self.tele.setdefault("t", []).append(t)
        for k, val in values.items():
            self.tele.setdefault(k, []).append(np.array(val, dtype=float, copy=True))

    def add_telemetry_row(self, t: float, row: FloatArray) -> None:
        """Telemetry of the compiled controller: [s, u_inf, x3_hat, x4_hat, F] (4 n + 1,)."""
        self.add_telemetry_rows(np.array([t]), row[None, :])

    def _split_telemetry_rows(self, n: int) -> None:
        if not self.tele_rows:
            return
        from pegasus.integration.controller_params import split_telemetry

        for key, col in split_telemetry(np.array(self.tele_rows, dtype=float), n).items():
            self.tele[key] = list(col)
        self.tele_rows = []

    def columns(self, n: int) -> dict[str, Any]:
        """The rows as the time-major arrays of `SimulationResult` (n joints)."""
        r = self.rows
        N = len(r["t"])
        self._split_telemetry_rows(n)

        def stack(key: str, width: int) -> FloatArray:
            return np.array(r[key], dtype=float).reshape(N, width)

        Y = stack("q", 3 * n)
        tele = {}
        for k, vals in self.tele.items():
            try:
                tele[k] = np.array(vals, dtype=float)
            except ValueError:  # ragged telemetry: keep as object array
                tele[k] = np.array(vals, dtype=object)
        return {
            "t": np.array(r["t"], dtype=float),
            "q": Y[:, :n].copy(),
            "v": Y[:, n : 2 * n].copy(),
            "friction_state": Y[:, 2 * n :].copy(),
            "tau": stack("tau", n),
            "contact_force": np.array(r["F"], dtype=float),
            "gap": np.array(r["gap"], dtype=float),
            "tip_position": stack("tip", 3),
            "is_sample": np.array(r["sample"], dtype=bool),
            "telemetry": tele,
        }
