"""Running a sweep: one run per point, rows written as runs finish, under the output's lock.

:func:`run_point` is the worker entry point (one point -> one flat row, failures become
error rows), :func:`run_sweep` expands the spec, skips the run ids already in a resumed
table, submits the points to the executor and returns a :class:`SweepResult`.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import os
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pegasus import _safe_io
from pegasus.errors import (
    PegasusError,
    SimulationDiverged,
)
from pegasus.scenario import Scenario
from pegasus.study.sweep.executors import _one_line, _result, check_workers, make_executor
from pegasus.study.sweep.spec import SpecError, SweepSpec
from pegasus.study.sweep.table import (
    FIXED_COLUMNS,
    TRACEBACK_KEY,
    ResultTable,
    _param_columns,
    flatten_row,
    write_parquet,
)

__all__ = [
    "SweepResult",
    "evaluate",
    "run_point",
    "run_sweep",
]


def evaluate(
    scenario: Scenario,
    *,
    controller: str | None = None,
    mode: str | None = None,
    duration: float | None = None,
) -> dict[str, Any]:
    """Run one scenario and return its `rebound_metrics` (raises on failure)."""
    from pegasus.metrics import rebound_metrics
    from pegasus.scenario import run_scenario

    run = run_scenario(scenario, controller=controller, mode=mode, duration=duration)
    s = run.setup
    return rebound_metrics(run.result, s.q_d, s.force_ref, setup=s)


def run_point(task: dict[str, Any]) -> dict[str, Any]:
    """Worker entry point: one sweep run -> one flat row (never raises a PegasusError).

    ``task`` holds the base scenario TOML, the parameter changes, the run index and id and
    the controller, mode and duration overrides (plain data, so it pickles to any worker).
    """
    from pegasus import __version__
    from pegasus.metrics import TIMING_KEYS

    row: dict[str, Any] = {
        "pegasus_version": __version__,  # the version that computed the row, as saved results
        "run": task["index"],
        "run_id": task["run_id"],
        "status": "ok",
        "error": "",
    }
    row.update(flatten_row(task["params"]))
    try:
        scenario = Scenario.from_toml_text(task["base_toml"]).replace(**task["params"])
        metrics = evaluate(
            scenario,
            controller=task.get("controller"),
            mode=task.get("mode"),
            duration=task.get("duration"),
        )
    except SimulationDiverged as exc:
        row.update(status="diverged", error=f"SimulationDiverged: {_one_line(exc)}")
        return row
    except PegasusError as exc:
        row.update(status="error", error=f"{type(exc).__name__}: {_one_line(exc)}")
        return row
    except Exception as exc:  # noqa: BLE001 - a bug must not abort the sweep: an error row
        import traceback

        row.update(
            status="error",
            error=f"internal error {type(exc).__name__}: {_one_line(exc)} (a pegasus bug: "
            "traceback in the sweep's .errors.log; please report it)",
        )
        row[TRACEBACK_KEY] = traceback.format_exc()
        return row
    metrics.pop("status", None)
    for k in TIMING_KEYS:
        metrics.pop(k, None)
    row.update(flatten_row(metrics))
    return row


@dataclass
class SweepResult:
    """What `run_sweep` did: the sorted rows (as written) and counts."""

    path: Path
    rows: list[dict[str, Any]]
    total: int
    skipped: int
    ran: int
    failed: int
    parquet: Path | None = None
    torn: int = 0  # rows of a resumed table that were torn (checksum mismatch) and re-run
    error_log: Path | None = None  # tracebacks of runs that hit an unexpected exception


def _use_progress(progress: bool | None) -> bool:
    if progress is not None:
        return progress
    return sys.stderr.isatty()


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: cf.Executor | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool | None = None,
    parquet: bool = True,
    oversubscribe: bool = False,
) -> SweepResult:
    """Run every point of ``spec`` and write the results table ``out`` (CSV).

    Args:
        spec: the validated sweep.
        out: CSV path. It must not exist unless ``resume`` or ``overwrite``.
        workers: local worker processes (default os.cpu_count(); 1 runs in this process).
        scheduler: a dask.distributed scheduler address (e.g. "tcp://host:8786") instead of
            local processes.
        executor: any `concurrent.futures.Executor` (overrides workers and scheduler; not
            shut down here).
        resume: keep the rows of an existing ``out`` and run only the missing run ids.
        overwrite: replace an existing ``out``.
        progress: a tqdm progress bar on stderr (None: only if stderr is a terminal).
        parquet: also write ``out`` with suffix .parquet when pyarrow is installed.
        oversubscribe: allow more than `WORKERS_PER_CORE` local workers per core.

    The output is locked (``out.lock`` beside it) for the whole sweep: a second sweep on the
    same output fails at once instead of mixing its rows in.
    """
    check_workers(workers, oversubscribe)
    path = Path(out)
    if path.is_dir():
        raise SpecError(f"--out {str(path)!r} is a folder; give a CSV file name")
    path.parent.mkdir(parents=True, exist_ok=True)
    with _safe_io.exclusive_lock(path):  # a second sweep on this output fails at once
        return _run_sweep_locked(spec, path, workers, scheduler, executor, resume, overwrite,
                                 progress, parquet, oversubscribe)


def _run_sweep_locked(
    spec: SweepSpec,
    path: Path,
    workers: int | None,
    scheduler: str | None,
    executor: cf.Executor | None,
    resume: bool,
    overwrite: bool,
    progress: bool | None,
    parquet: bool,
    oversubscribe: bool,
) -> SweepResult:
    dropped = 0
    if path.exists() and resume:
        # every id (1M points: ~17 s); a fresh run builds its points only as they are run
        index = {p.run_id: p.index for p in spec.iter_points()}
        table = ResultTable.read(path)
        dropped = table.dropped
        foreign = [r["run_id"] for r in table.rows if r["run_id"] not in index]
        if foreign:
            raise SpecError(
                f"--resume: {str(path)!r} has {len(foreign)} row(s) whose run ids are not in "
                f"this spec (e.g. {foreign[0]}): it was written by another spec, or the "
                "scenario, its URDF or the pegasus version changed since; use --overwrite"
            )
        for r in table.rows:  # run numbers come from this spec's points (an extended grid)
            r["run"] = str(index[r["run_id"]])
    elif path.exists() and not overwrite:
        raise SpecError(
            f"{str(path)!r} exists; pass --resume to continue it or --overwrite to replace it"
        )
    else:
        table = ResultTable(path, list(FIXED_COLUMNS) + _param_columns(spec))
    done = {r["run_id"] for r in table.rows}
    base_toml = spec.scenario.to_toml()
    tasks = (
        {
            "index": p.index,
            "run_id": p.run_id,
            "params": p.params,
            "base_toml": base_toml,
            "controller": spec.controller,
            "mode": spec.mode,
            "duration": spec.duration_s,
        }
        for p in spec.iter_points()
        if p.run_id not in done
    )
    n_todo = spec.count() - len(done)  # an upper bound (a random spec drops duplicates)
    # the executor first: a scheduler that cannot be reached leaves the output untouched
    handle = None if executor is not None else make_executor(workers, scheduler, oversubscribe)
    ex = executor if executor is not None else handle.executor  # type: ignore[union-attr]
    table.start()
    from tqdm import tqdm  # type: ignore[import-untyped, unused-ignore]

    bar = tqdm(
        total=n_todo,
        desc="sweep",
        unit="run",
        disable=not _use_progress(progress),
        dynamic_ncols=True,
    )
    failed = ran = 0
    cancelled = False
    log = path.with_name(path.name + ".errors.log")
    try:
        window = 4 * max(1, workers or os.cpu_count() or 1)
        for row in _results(ex, tasks, lazy=handle is not None and handle.lazy, window=window):
            tb = row.pop(TRACEBACK_KEY, None)
            if tb:
                with log.open("a") as fh:
                    fh.write(f"run {row['run']} (run_id {row['run_id']}):\n{tb}\n")
            table.add(row)
            ran += 1
            failed += row["status"] != "ok"
            bar.update(1)
            bar.set_postfix(failed=failed, refresh=False)
    except BaseException:
        cancelled = True
        raise
    finally:
        bar.close()
        if handle is not None:
            handle.close(cancel=cancelled)
    table.finalize(_param_columns(spec))
    pq_path = write_parquet(path) if parquet else None
    return SweepResult(
        path,
        table.rows,
        total=len(table.rows),
        skipped=len(table.rows) - ran,
        ran=ran,
        failed=sum(r["status"] != "ok" for r in table.rows),
        parquet=pq_path,
        torn=dropped,
        error_log=log if log.exists() else None,
    )


def _results(
    ex: cf.Executor, tasks: Iterable[dict[str, Any]], lazy: bool, window: int = 64
) -> Iterator[dict[str, Any]]:
    """Rows in completion order, at most ``window`` tasks submitted and not yet done.

    Points are built as they are needed, not all before the first run.
    """
    if lazy:  # in-process: run one at a time so rows are flushed as they finish
        for t in tasks:
            yield run_point(t)
        return
    it = iter(tasks)
    pending: set[cf.Future[Any]] = set()
    try:
        while True:
            for t in itertools.islice(it, window - len(pending)):
                pending.add(ex.submit(run_point, t))
            if not pending:
                return
            done, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                yield _result(fut)
    finally:
        for fut in pending:
            fut.cancel()
