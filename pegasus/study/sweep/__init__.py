"""Parameter sweeps over scenario fields, run on any `concurrent.futures.Executor`.

A sweep spec is a TOML file::

    [sweep]
    base = "paper"            # a bundled scenario name or a scenario file (relative to the spec)
    controller = "smc-hinf"   # optional override of controller.kind
    mode = "output"           # optional override of controller.mode
    duration_s = 2.0          # optional override of simulation.duration_s
    kind = "grid"             # "grid" (cartesian product) or "random" (seeded draws)
    samples = 20              # random only: number of runs
    seed = 0                  # random only

    [overrides]               # optional: fixed changes applied to every run
    "wall.stiffness_N_m" = 3e4

    [parameters]              # any scenario field by its dotted file name (Scenario.replace)
    "controller.beta" = [0.5, 1.0, 2.0]                  # values (grid) or choices (random)
    "initial.v_deg_s" = [[0, 0, 0], [0, 60, 0]]          # a per-joint list per value
    "wall.stiffness_N_m" = {low = 1e3, high = 5e4, log = true, num = 3}
    "controller.lambda" = {low = 5, high = 80, size = 3} # random: one draw per joint

A scalar value of a per-joint field broadcasts to every joint (as in scenario files). A range
``{low, high}`` is sampled uniformly (``log = true``: log-uniformly) in a random sweep, and
gives ``num`` evenly (log-evenly) spaced values in a grid; ``integer = true`` rounds.

Results: one CSV row per run with ``run`` (index in the expansion order of this spec),
``run_id`` (a stable hash of the parameter values, the base scenario's text, the bytes of its
URDF, the pegasus version, and the controller, mode and duration),
``status`` ("ok", "diverged" or "error"), ``error`` (the one-line message of a failed run),
the parameters and the metrics of `pegasus.metrics.rebound_metrics` (per-joint lists
flattened to ``name_0 .. name_{n-1}``; the machine-dependent timing metrics are left out so
that the same spec gives the same table) and, last, ``row_sha`` (a checksum of the row's
cells, `pegasus.study._rows`). Rows are appended, flushed and fsynced as runs finish (in
completion order); at the end the file is rewritten sorted by ``run`` (atomically), so the
same spec and seed give a byte-identical CSV. ``resume=True`` reads an interrupted CSV, drops
the rows whose checksum does not match (torn by a kill or a full disk), renumbers the others
from this spec's points and skips their run ids. The output is locked (``OUT.lock``) while a
sweep writes it. A Parquet copy (``.parquet`` next to the CSV) is written
when pyarrow is installed.

The package has one module per concept: :mod:`~pegasus.study.sweep.spec` (the spec file, its
parameters and points), :mod:`~pegasus.study.sweep.table` (the results table),
:mod:`~pegasus.study.sweep.executors` (in process, process pools, Dask) and
:mod:`~pegasus.study.sweep.runner` (one run, and the sweep itself); every name imports from
``pegasus.study.sweep`` as before.
"""

from __future__ import annotations

from pegasus.study.sweep.executors import (
    WORKERS_PER_CORE,
    ExecutorHandle,
    InlineExecutor,
    check_workers,
    make_executor,
)
from pegasus.study.sweep.runner import SweepResult, evaluate, run_point, run_sweep
from pegasus.study.sweep.spec import (
    ParamSpec,
    RunPoint,
    SpecError,
    SweepSpec,
    check_field,
    load_sweep_spec,
    run_id,
    scenario_fields,
)
from pegasus.study.sweep.table import (
    FIXED_COLUMNS,
    ResultTable,
    flatten_row,
    read_table,
    write_parquet,
)

__all__ = [
    "FIXED_COLUMNS",
    "SpecError",
    "scenario_fields",
    "check_field",
    "ParamSpec",
    "RunPoint",
    "SweepSpec",
    "load_sweep_spec",
    "run_id",
    "flatten_row",
    "evaluate",
    "run_point",
    "InlineExecutor",
    "ExecutorHandle",
    "WORKERS_PER_CORE",
    "check_workers",
    "make_executor",
    "ResultTable",
    "write_parquet",
    "SweepResult",
    "run_sweep",
    "read_table",
]
