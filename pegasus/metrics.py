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
