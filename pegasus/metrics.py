"""Figures of merit of a simulation result: contacts, rebounds, impact, forces.

Definitions:

* contacts: the number of contact onsets.
* rebounds: releases after the first onset whose separation reaches more than
  ``rebound_threshold`` (default 1e-6 m = 1 um) before the next onset or the end of the run,
  so numerical grazing at the wall does not count.
* first_impact_time_s: time of the first onset (None if no contact).
* impact_velocity_m_s: approach speed -n . v_tip at the first onset [m/s].
* peak_force_N: the largest wall force over the run [N].
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from pegasus.simulator import SimulationResult

REBOUND_THRESHOLD_M = 1e-6


def count_rebounds(result: SimulationResult, threshold: float = REBOUND_THRESHOLD_M) -> int:
    """Releases that separate by more than ``threshold`` [m] before the next onset."""
    return sum(
        1
        for e in result.events
        if e.kind == "release" and (np.isnan(e.max_gap_after) or e.max_gap_after > threshold)
    )


def basic_metrics(
    result: SimulationResult, rebound_threshold: float = REBOUND_THRESHOLD_M
) -> dict[str, Any]:
    """Contacts, rebounds, first impact, peak force and run statistics (JSON-ready)."""
    onsets = result.onsets
    first = onsets[0] if onsets else None
    F = result.contact_force
    return {
        "contacts": len(onsets),
        "rebounds": count_rebounds(result, rebound_threshold),
        "first_impact_time_s": None if first is None else float(first.time),
        "impact_velocity_m_s": None if first is None else float(-first.normal_velocity),
        "peak_force_N": float(F.max()) if F.size else 0.0,
        "duration_s": result.duration,
        "control_rate_hz": float(result.control_rate),
        "wall_time_s": result.wall_time,
        "real_time_factor": result.real_time_factor,
        "rhs_evaluations": int(result.info.get("rhs_evaluations", 0)),
        "status": result.status,
    }


def settling_time(result: SimulationResult, force_ref: float, band: float) -> float | None:
    """Earliest time [s] after which |F - F_d| <= band [N] for the rest of the run.

    None if the force is outside the band at the end of the run.
    """
    err = np.abs(result.contact_force - force_ref)
    outside = np.nonzero(err > band)[0]
    if outside.size == 0:
        return float(result.t[0])
    last = int(outside[-1])
    if last == len(err) - 1:
        return None
    return float(result.t[last + 1])


def closed_loop_metrics(
    result: SimulationResult,
    q_d: np.ndarray,
    force_ref: float,
    *,
    window: float = 1.0,
    settling_band: float = 0.5,
) -> dict[str, Any]:
    """`basic_metrics` plus the regulation figures of a closed-loop run.

    * final_force_N: mean wall force over the last ``window`` seconds [N].
    * force_error_N: final_force_N - F_d [N].
    * joint_error_rad: per joint, max |q - q_d| over the last ``window`` seconds [rad].
    * settling_time_s: see `settling_time` (band ``settling_band`` N, default 0.5 N = 2 % of
      the paper's 25 N).
    """
    out = basic_metrics(result)
    tail = result.t >= result.t[-1] - window - 1e-12
    F = result.contact_force[tail]
    final = float(F.mean()) if F.size else float("nan")
    out.update(
        {
            "force_ref_N": float(force_ref),
            "final_force_N": final,
            "force_error_N": final - float(force_ref),
            "force_ripple_N": [float(F.min()), float(F.max())] if F.size else None,
            "joint_error_rad": np.abs(result.q[tail] - q_d).max(axis=0).tolist(),
            "joint_error_deg": np.degrees(np.abs(result.q[tail] - q_d).max(axis=0)).tolist(),
            "settling_time_s": settling_time(result, force_ref, settling_band),
        }
    )
    return out
