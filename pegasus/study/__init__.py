"""Rebound studies: parameter sweeps and gain tuning on scenarios (docs/rebound-study.md).

`pegasus.study.sweep` expands a sweep spec (grid or seeded random) over any scenario field and
runs it on a `concurrent.futures.Executor` (local processes or a dask.distributed cluster),
writing one CSV row per run as runs finish; `pegasus.study.tune` searches sliding-mode gains
that minimise rebounds inside the stability conditions. Metrics come from
`pegasus.metrics.rebound_metrics`.
"""

from __future__ import annotations

from pegasus.study.sweep import (
    RunPoint,
    SpecError,
    SweepResult,
    SweepSpec,
    load_sweep_spec,
    run_sweep,
)
from pegasus.study.tune import TuneResult, TuneSpec, load_tune_spec, tune

__all__ = [
    "RunPoint",
    "SpecError",
    "SweepResult",
    "SweepSpec",
    "TuneResult",
    "TuneSpec",
    "load_sweep_spec",
    "load_tune_spec",
    "run_sweep",
    "tune",
]
