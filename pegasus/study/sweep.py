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
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pegasus import _safe_io
from pegasus.errors import (
    OptionalDependencyMissing,
    ParameterError,
    PegasusError,
    ScenarioError,
    SimulationDiverged,
)
from pegasus.scenario import CONTROLLERS, MODES, Scenario, load_scenario
from pegasus.study import _rows

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

FIXED_COLUMNS = ("run", "run_id", "status", "error")
TRACEBACK_KEY = "_traceback"  # in a worker's row only: written to <out>.errors.log


class SpecError(ScenarioError):
    """A sweep or tuning spec is invalid (unknown field, empty range, low >= high, ...)."""


# ------------------------------------------------------------------------------ fields
def scenario_fields() -> dict[str, Any]:
    """Every settable scenario field, ``"section.key"`` -> its type hint (file names)."""
    import typing

    from pegasus.scenario import _section_types, _toml_key

    out: dict[str, Any] = {"name": str, "description": str}
    for sec, cls in _section_types().items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            out[f"{sec}.{_toml_key(f.name)}"] = hints[f.name]
    return out


def check_field(path: str, where: str) -> None:
    """Raise `SpecError` if ``path`` is not a scenario field, listing the section's keys."""
    fields = scenario_fields()
    if path in fields:
        return
    sec = path.split(".")[0]
    keys = [k for k in fields if k.startswith(sec + ".")]
    hint = (
        f"; valid keys of [{sec}]: {', '.join(k.split('.', 1)[1] for k in keys)}"
        if keys
        else (
            f"; valid sections: {', '.join(sorted({k.split('.')[0] for k in fields if '.' in k}))}"
        )
    )
    raise SpecError(f"{where}: unknown scenario field {path!r}{hint}")


def _flatten_table(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"controller": {"beta": v}}`` (unquoted dotted TOML keys) -> ``{"controller.beta": v}``."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict) and not ({"low", "high"} & set(value)):
            out.update(_flatten_table(value, path + "."))
        else:
            out[path] = value
    return out


# ------------------------------------------------------------------------------ parameters
@dataclass(frozen=True)
class ParamSpec:
    """One swept field: explicit ``values`` or a range ``low``-``high``."""

    path: str
    values: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None
    log: bool = False
    num: int | None = None
    size: int | None = None
    integer: bool = False

    @classmethod
    def parse(cls, path: str, raw: Any, kind: str, where: str) -> ParamSpec:
        """Validate one ``[parameters]`` entry."""
        check_field(path, where)
        if isinstance(raw, list):
            if not raw:
                raise SpecError(f"{where} {path!r}: empty list of values")
            for v in raw:
                _check_value(v, f"{where} {path!r}")
            return cls(path, values=tuple(raw))
        if isinstance(raw, dict):
            allowed = {"low", "high", "log", "num", "size", "integer"}
            unknown = set(raw) - allowed
            if unknown:
                raise SpecError(
                    f"{where} {path!r}: unknown range key(s) {', '.join(sorted(unknown))}; "
                    f"valid: {', '.join(sorted(allowed))}"
                )
            if "low" not in raw or "high" not in raw:
                raise SpecError(f"{where} {path!r}: a range needs both low and high")
            low, high = raw["low"], raw["high"]
            for name, x in (("low", low), ("high", high)):
                if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                    raise SpecError(f"{where} {path!r}: {name} must be a finite number, got {x!r}")
            if not low < high:
                raise SpecError(
                    f"{where} {path!r}: empty range, low ({low}) must be < high ({high})"
                )
            log = raw.get("log", False)
            integer = raw.get("integer", False)
            for name, x in (("log", log), ("integer", integer)):
                if not isinstance(x, bool):
                    raise SpecError(f"{where} {path!r}: {name} must be true or false, got {x!r}")
            if log and low <= 0:
                raise SpecError(f"{where} {path!r}: log = true needs low > 0, got {low}")
            num = raw.get("num")
            size = raw.get("size")
            for name, x in (("num", num), ("size", size)):
                if x is not None and (isinstance(x, bool) or not isinstance(x, int) or x < 1):
                    raise SpecError(f"{where} {path!r}: {name} must be an integer >= 1, got {x!r}")
            if kind == "grid" and num is None:
                raise SpecError(
                    f"{where} {path!r}: a range in a grid sweep needs num = N (how many values)"
                )
            if kind == "grid" and size is not None:
                raise SpecError(f"{where} {path!r}: size = N is for random sweeps only")
            return cls(path, None, float(low), float(high), log, num, size, integer)
        _check_value(raw, f"{where} {path!r}")
        return cls(path, values=(raw,))

    def grid_values(self) -> list[Any]:
        """The values of a grid axis."""
        if self.values is not None:
            return list(self.values)
        assert self.low is not None and self.high is not None and self.num is not None
        if self.log:
            xs = np.geomspace(self.low, self.high, self.num)
        else:
            xs = np.linspace(self.low, self.high, self.num)
        return [self._cast(float(x)) for x in xs]

    def draw(self, rng: np.random.Generator) -> Any:
        """One random value (a choice among ``values``, or a draw in the range)."""
        if self.values is not None:
            return self.values[int(rng.integers(len(self.values)))]
        assert self.low is not None and self.high is not None
        k = 1 if self.size is None else self.size
        if self.log:
            xs = np.exp(rng.uniform(math.log(self.low), math.log(self.high), k))
        else:
            xs = rng.uniform(self.low, self.high, k)
        vals = [self._cast(float(x)) for x in xs]
        return vals[0] if self.size is None else vals

    def _cast(self, x: float) -> Any:
        return int(round(x)) if self.integer else x


def _check_value(v: Any, where: str) -> None:
    if isinstance(v, list):
        if not v:
            raise SpecError(f"{where}: empty per-joint list")
        for x in v:
            _check_value(x, where)
        return
    if isinstance(v, float) and not math.isfinite(v):
        raise SpecError(f"{where}: values must be finite, got {v!r}")
    if not isinstance(v, int | float | str | bool):
        raise SpecError(f"{where}: unsupported value {v!r}")


# ------------------------------------------------------------------------------ spec
@dataclass(frozen=True)
class RunPoint:
    """One run of a sweep: its index, stable id and the scenario changes."""

    index: int
    run_id: str
    params: dict[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: base scenario, overrides, parameters and how to expand them."""

    base: Scenario
    parameters: tuple[ParamSpec, ...]
    kind: str = "grid"
    samples: int | None = None
    seed: int = 0
    controller: str | None = None
    mode: str | None = None
    duration_s: float | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    source: str = "spec"

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSpec:
        """Read and validate a sweep spec file."""
        p = Path(path)
        return cls.from_dict(_read_toml(p), base_dir=p.parent, source=str(p))

    @classmethod
    def from_dict(
        cls, data: dict[str, Any], *, base_dir: str | Path = ".", source: str = "spec"
    ) -> SweepSpec:
        """Validate a nested dict as read from TOML."""
        _only_keys(data, {"sweep", "parameters", "overrides"}, source)
        sw = data.get("sweep", {})
        if not isinstance(sw, dict):
            raise SpecError(f"{source}: [sweep] must be a table")
        _only_keys(
            sw,
            {"base", "controller", "mode", "duration_s", "kind", "samples", "seed"},
            f"{source}: [sweep]",
        )
        kind = sw.get("kind", "grid")
        if kind not in ("grid", "random"):
            raise SpecError(f"{source}: [sweep] kind = {kind!r}; choose grid or random")
        samples = sw.get("samples")
        if kind == "random":
            if samples is None:
                raise SpecError(f"{source}: [sweep] kind = 'random' needs samples = N")
        if samples is not None and (
            isinstance(samples, bool) or not isinstance(samples, int) or samples < 1
        ):
            raise SpecError(f"{source}: [sweep] samples must be an integer >= 1, got {samples!r}")
        seed = sw.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SpecError(f"{source}: [sweep] seed must be an integer >= 0, got {seed!r}")
        ctrl, mode, duration = _run_options(sw, f"{source}: [sweep]")
        base = _load_base(sw.get("base", "paper"), base_dir, f"{source}: [sweep] base")
        overrides = _parse_overrides(data.get("overrides", {}), f"{source}: [overrides]")
        raw_params = data.get("parameters", {})
        if not isinstance(raw_params, dict) or not raw_params:
            raise SpecError(f"{source}: [parameters] must list at least one scenario field")
        params = tuple(
            ParamSpec.parse(k, v, kind, f"{source}: [parameters]")
            for k, v in _flatten_table(raw_params).items()
        )
        for k in overrides:
            if any(p.path == k for p in params):
                raise SpecError(f"{source}: {k!r} is both in [overrides] and in [parameters]")
        spec = cls(base, params, kind, samples, seed, ctrl, mode, duration, overrides, source)
        _rows.check_sweep_size(spec.count(), source)
        spec.validate_points()
        return spec

    @property
    def scenario(self) -> Scenario:
        """The base scenario with the overrides applied."""
        return self.base.replace(**self.overrides) if self.overrides else self.base

    def context(self) -> dict[str, Any]:
        """What besides the parameters defines a run (part of its id).

        The scenario text, the robot files' bytes and the pegasus version
        (`_rows.inputs_digest`), and the controller, mode and duration overrides.
        """
        return {
            "inputs": _rows.inputs_digest(self.scenario),
            "controller": self.controller,
            "mode": self.mode,
            "duration_s": self.duration_s,
        }

    def count(self) -> int:
        """How many points the spec draws (duplicates included), without building them."""
        if self.kind == "random":
            return int(self.samples or 0)
        return math.prod(
            len(p.values) if p.values is not None else int(p.num or 0) for p in self.parameters
        )

    def iter_points(self) -> Iterator[RunPoint]:
        """The runs, lazily, in index order (grid: cartesian product in the file's order).

        A random sweep draws ``samples`` points from ``numpy.random.default_rng(seed)``,
        parameter by parameter in file order; identical points (possible with choices) are
        run once (the first index is kept).
        """
        combos: Iterable[tuple[Any, ...]]
        if self.kind == "grid":
            combos = itertools.product(*(p.grid_values() for p in self.parameters))
        else:
            rng = np.random.default_rng(self.seed)
            combos = (
                tuple(p.draw(rng) for p in self.parameters) for _ in range(int(self.samples or 0))
            )
        ctx = self.context()
        seen: set[str] = set()
        for combo in combos:
            params = {p.path: v for p, v in zip(self.parameters, combo, strict=True)}
            rid = run_id(params, ctx)
            if rid in seen:
                continue
            seen.add(rid)
            yield RunPoint(len(seen) - 1, rid, params)

    def expand(self) -> list[RunPoint]:
        """`iter_points` as a list."""
        return list(self.iter_points())

    def validate_points(self) -> None:
        """Apply the points to the scenario (no simulation) so bad values fail first.

        Up to `FULL_CHECK` points, every point; beyond, every value of every axis alone (a
        range: its ends) and the first point, so a million-point spec is checked in
        milliseconds; an invalid combination then becomes that run's error row.
        """
        base = self.scenario
        if self.count() <= FULL_CHECK:
            points: Iterable[RunPoint] = self.iter_points()
        else:
            points = itertools.chain(itertools.islice(self.iter_points(), 1), (
                RunPoint(-1, "", {p.path: v})
                for p in self.parameters for v in _axis_probe(p)))
        for pt in points:
            try:
                base.replace(**pt.params)
            except ScenarioError as exc:
                what = f"run {pt.index}" if pt.index >= 0 else "value"
                raise SpecError(
                    f"{self.source}: {what} {_short(pt.params)} is not a valid "
                    f"scenario: {exc}"
                ) from None


FULL_CHECK = 1000  # points validated one by one at load time, at most


def _axis_probe(p: ParamSpec) -> list[Any]:
    """The values of one axis that stand for all of them in a check (a range: its ends)."""
    if p.values is not None:
        return list(p.values)
    assert p.low is not None and p.high is not None
    ends = [p._cast(p.low), p._cast(p.high)]
    return ends if p.size is None else [[x] * p.size for x in ends]


def load_sweep_spec(path: str | Path) -> SweepSpec:
    """`SweepSpec.from_toml`."""
    return SweepSpec.from_toml(path)


def run_id(params: dict[str, Any], context: dict[str, Any] | None = None) -> str:
    """A stable 12-hex-digit id of a run: SHA-256 of the canonical JSON of its inputs."""
    text = json.dumps({"params": params, "context": context or {}}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _short(params: dict[str, Any]) -> str:
    return "(" + ", ".join(f"{k}={v}" for k, v in params.items()) + ")"


def _read_toml(p: Path) -> dict[str, Any]:
    if p.is_dir():
        raise SpecError(f"spec file {str(p)!r} is a folder; give a .toml file")
    if not p.is_file():
        raise SpecError(f"spec file {str(p)!r} does not exist")
    try:
        return tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"spec file {str(p)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise SpecError(f"spec file {str(p)!r} nests arrays or tables too deeply") from None


def _only_keys(data: Any, allowed: set[str], where: str) -> None:
    if not isinstance(data, dict):
        raise SpecError(f"{where} must be a table")
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise SpecError(
            f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
            f"valid: {', '.join(sorted(allowed))}"
        )


def _run_options(sw: dict[str, Any], where: str) -> tuple[str | None, str | None, float | None]:
    ctrl = sw.get("controller")
    if ctrl is not None and ctrl not in CONTROLLERS:
        raise SpecError(f"{where} controller = {ctrl!r}; choose one of {', '.join(CONTROLLERS)}")
    mode = sw.get("mode")
    if mode is not None and mode not in MODES:
        raise SpecError(f"{where} mode = {mode!r}; choose one of {', '.join(MODES)}")
    duration = sw.get("duration_s")
    if duration is not None:
        if (
            isinstance(duration, bool)
            or not isinstance(duration, int | float)
            or not (math.isfinite(duration) and duration > 0)
        ):
            raise SpecError(f"{where} duration_s must be a number > 0 s, got {duration!r}")
        duration = float(duration)
    return ctrl, mode, duration


def _load_base(base: Any, base_dir: str | Path, where: str) -> Scenario:
    if not isinstance(base, str):
        raise SpecError(f"{where} must be a scenario name or path, got {base!r}")
    p = Path(base_dir) / base
    try:
        return load_scenario(p if p.is_file() else base)
    except ScenarioError as exc:
        raise SpecError(f"{where}: {exc}") from None


def _parse_overrides(raw: Any, where: str) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise SpecError(f"{where} must be a table of scenario fields")
    out = _flatten_table(raw)
    for k, v in out.items():
        check_field(k, where)
        _check_value(v, f"{where} {k!r}")
    return out


# ------------------------------------------------------------------------------ one run
def flatten_row(d: dict[str, Any]) -> dict[str, Any]:
    """Lists to ``key_0 .. key_{n-1}`` columns, None to "" (CSV-ready, one level)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, list | tuple | np.ndarray):
            for i, x in enumerate(list(v)):
                out[f"{k}_{i}"] = _cell(x)
        else:
            out[k] = _cell(v)
    return out


def _cell(x: Any) -> Any:
    if x is None:
        return ""
    if isinstance(x, np.generic):
        return x.item()
    return x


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


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


# ------------------------------------------------------------------------------ executors
class InlineExecutor(cf.Executor):
    """Runs each task at submit time in this process (``workers = 1``; for debugging)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        """Run ``fn`` now and return a finished future."""
        fut: cf.Future[Any] = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller via the future
            fut.set_exception(exc)
        return fut


@dataclass
class ExecutorHandle:
    """An executor plus how to close it (the dask client, if any)."""

    executor: cf.Executor
    description: str
    closers: list[Callable[[], Any]] = field(default_factory=list)
    lazy: bool = False

    def close(self, cancel: bool = False) -> None:
        """Shut the executor down (cancelling pending work if ``cancel``) and close clients."""
        try:
            self.executor.shutdown(wait=not cancel, cancel_futures=cancel)
        except TypeError:  # dask's ClientExecutor.shutdown(wait=True) only
            self.executor.shutdown(wait=not cancel)
        for c in self.closers:
            c()


WORKERS_PER_CORE = 4  # local worker processes per core, at most, without oversubscribe


def check_workers(workers: int | None, oversubscribe: bool = False) -> None:
    """Raise `ParameterError` unless ``workers`` is None or a valid worker count.

    Valid: an integer in 1 .. `WORKERS_PER_CORE` x cores (any integer >= 1 with
    ``oversubscribe``).
    """
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"the worker count must be an integer >= 1, got {workers!r}")
    cap = WORKERS_PER_CORE * (os.cpu_count() or 1)
    if workers > cap and not oversubscribe:
        raise ParameterError(
            f"--workers {workers} is more than {WORKERS_PER_CORE} per core ({cap} on this "
            f"machine): each worker is a process of ~150 MB; pass --oversubscribe to start "
            "them anyway"
        )


def make_executor(
    workers: int | None = None, scheduler: str | None = None, oversubscribe: bool = False
) -> ExecutorHandle:
    """The executor of a sweep or a tuning run.

    A local process pool (``workers`` processes, default os.cpu_count()), an in-process
    executor for ``workers = 1``, or a dask.distributed executor for a scheduler address.
    """
    check_workers(workers, oversubscribe)
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise OptionalDependencyMissing(
                "--scheduler needs dask.distributed: pip install 'pegasus[dask]'"
            ) from None
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(
                f"cannot connect to the dask scheduler {scheduler!r}: {_one_line(exc)}"
            ) from None
        return ExecutorHandle(client.get_executor(), f"dask {scheduler}", [client.close])
    n = workers or os.cpu_count() or 1
    if n == 1:
        return ExecutorHandle(InlineExecutor(), "in-process", lazy=True)
    import multiprocessing

    # Workers never fork the caller (no inherited threads from tqdm, dask or BLAS): they fork
    # from a single-threaded fork server that has imported and warmed pegasus once
    # (`pegasus.study._warm_worker`), so a worker starts in milliseconds instead of ~1 s;
    # spawn where there is no fork server (Windows).
    ctx: multiprocessing.context.BaseContext
    if "forkserver" in multiprocessing.get_all_start_methods():
        fs = multiprocessing.get_context("forkserver")
        fs.set_forkserver_preload(["pegasus.study._warm_worker"])
        ctx = fs
    else:  # pragma: no cover - Windows
        ctx = multiprocessing.get_context("spawn")
    return ExecutorHandle(
        cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx), f"{n} local processes"
    )


# ------------------------------------------------------------------------------ table
class ResultTable:
    """A CSV file of sweep rows, appended, flushed and fsynced row by row.

    Every row ends with ``row_sha``, the checksum of its cells (`pegasus.study._rows`), so a
    row torn by a kill or a full disk is detected on reading (`dropped` counts them) and
    re-run. A row with new columns rewrites the file with the extended header (columns are
    only added). `finalize` rewrites it sorted by ``run`` with a canonical column order,
    through a temporary file and `os.replace`, so the file is always a valid CSV.
    """

    def __init__(self, path: str | Path, columns: Iterable[str] = FIXED_COLUMNS) -> None:
        self.path = Path(path)
        self.columns: list[str] = _rows.canonical_columns(columns, list(FIXED_COLUMNS))
        self.rows: list[dict[str, Any]] = []
        self.dropped = 0

    @classmethod
    def read(cls, path: str | Path) -> ResultTable:
        """Load an existing table (cells as strings); torn or altered rows are dropped."""
        p = Path(path)
        if p.is_dir():
            raise SpecError(f"{str(p)!r} is a folder, not a sweep results table")
        table = cls(p)
        try:
            with p.open(newline="") as fh:
                reader = csv.DictReader(fh)
                if reader.fieldnames is None or "run_id" not in reader.fieldnames:
                    raise SpecError(f"{str(p)!r} is not a sweep results table (no run_id column)")
                table.columns = list(reader.fieldnames)
                sealed = _rows.ROW_SHA in table.columns
                for row in reader:
                    if sealed and not _rows.is_sealed(row):
                        table.dropped += 1
                    elif row.get("run_id"):
                        table.rows.append(dict(row))
        except (UnicodeDecodeError, csv.Error) as exc:
            raise SpecError(f"{str(p)!r} is not a readable CSV table ({exc})") from None
        if not sealed:  # a table of an older pegasus: no checksums; its ids differ anyway
            table.columns = _rows.canonical_columns(table.columns, list(FIXED_COLUMNS))
        return table

    def start(self) -> None:
        """Write the file from the rows held (header included)."""
        self._rewrite(self.rows)

    def add(self, row: dict[str, Any]) -> None:
        """Append one row, flush and fsync; rewrite the file if the row has new columns."""
        cells = _rows.seal(row)
        self.rows.append(cells)
        new = [k for k in cells if k not in self.columns]
        if new:
            self.columns = _rows.canonical_columns(self.columns + new, list(FIXED_COLUMNS))
            self._rewrite(self.rows)
            return
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, self.columns, restval="").writerow(cells)
            fh.flush()
            os.fsync(fh.fileno())

    def finalize(self, lead: list[str]) -> None:
        """Rewrite the file sorted by run index, ``lead`` columns first.

        The column order is canonical: the same rows give the same file whatever order
        they came in.
        """
        self.rows.sort(key=lambda r: int(r["run"]))
        rest: dict[str, None] = {}
        for r in self.rows:
            rest.update(dict.fromkeys(r))
        self.columns = _rows.canonical_columns(rest, list(FIXED_COLUMNS) + lead)
        self._rewrite(self.rows)

    def _rewrite(self, rows: list[dict[str, Any]]) -> None:
        text = io.StringIO(newline="")
        w = csv.DictWriter(text, self.columns, restval="")
        w.writeheader()
        w.writerows(_rows.seal(r) for r in rows)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        _safe_io.atomic_write(self.path, text.getvalue().encode())


def write_parquet(csv_path: str | Path) -> Path | None:
    """A Parquet copy of a results CSV (same stem) if pyarrow is installed, else None."""
    try:
        import pyarrow.csv as pacsv  # type: ignore[import-not-found, import-untyped, unused-ignore]
        import pyarrow.parquet as pq  # type: ignore[import-not-found, import-untyped, unused-ignore]
    except ImportError:
        return None
    out = Path(csv_path).with_suffix(".parquet")
    pq.write_table(pacsv.read_csv(str(csv_path)), str(out))
    return out


# ------------------------------------------------------------------------------ sweep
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


def _result(fut: cf.Future[Any]) -> Any:
    try:
        return fut.result()
    except BrokenProcessPool as exc:
        raise PegasusError(
            f"a worker process died ({_one_line(exc)}); a script that starts a sweep must guard "
            "its entry point with `if __name__ == '__main__':` (workers are spawned)"
        ) from None


def _map(ex: cf.Executor, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
    """``[fn(x) for x in items]`` on the executor, in order."""
    return [_result(f) for f in [ex.submit(fn, x) for x in items]]


def _param_columns(spec: SweepSpec) -> list[str]:
    for p in itertools.islice(spec.iter_points(), 1):
        return list(flatten_row(p.params))
    return []


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a results CSV with numbers parsed (cells that are not numbers stay text)."""
    return [{k: _parse_cell(v) for k, v in r.items()} for r in ResultTable.read(path).rows]


def _parse_cell(v: str) -> Any:
    if v == "":
        return None
    if v in ("True", "False"):
        return v == "True"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v
