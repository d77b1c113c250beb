"""Robustness to a wrong wall model: every controller when the wall is not where it believes.

``pegasus robustness [SCENARIO] --out DIR`` (`run_robustness`) gives each controller a wrong
model of the wall (the scenario keys ``controller.model_wall_offset_m`` and
``controller.model_stiffness_scale``, docs/rebound-study.md, "A wrong wall model") while the
plant keeps the true one, and measures how well it still regulates the contact force. The
grid (`RobustnessGrid`) is

* controller: every kind of `pegasus.scenario.CONTROLLERS` (read when the grid is made, so
  a controller added there is in the study);
* force feedback: the paper's law (``smc-hinf``, ``smc``) also with
  ``controller.force_feedback = "integral"`` (the extension of docs/force-feedback.md), a
  row labelled ``smc-hinf+fi`` (``smc+fi``);
* mode: ``output`` by default (only q measured, the rig);
* true wall stiffness k [N/m]: 1e3 and 1e4 by default;
* wall error, one at a time: the model plane offset by -5, -1, +1, +5 mm with the true k
  (offset > 0: the controller's plane lies that far beyond the true one, along -n, so the
  real wall is *nearer* than the controller believes), and the model stiffness scaled by
  0.5 and 2 with the true plane; plus the exact model (offset 0, scale 1) as the reference.

The wall errors are two `SweepSpec` grids (``offset``: controller x mode x k x offset;
``scale``: controller x mode x k x scale) run by `run_sweep` on one shared executor (a
process pool, or dask with ``scheduler``), into ``DIR/robustness-offset.csv`` and
``DIR/robustness-scale.csv`` (and ``robustness-offset-fi.csv``, ``robustness-scale-fi.csv``
for the force-feedback rows); ``DIR/robustness.csv`` joins them with a ``case`` column, and
`summary_markdown` / `full_markdown` give the tables (also written to ``DIR/robustness.md``).
Each run is the scenario's own duration (10 s for the paper): the final force is the mean
over the scenario's last ``metrics_window_s``, as in ``pegasus compare``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pegasus.errors import StudyError
from pegasus.scenario import CONTROLLERS, MODES, Scenario
from pegasus.study._rows_io import number, write_rows_csv

OFFSET_KEY = "controller.model_wall_offset_m"
SCALE_KEY = "controller.model_stiffness_scale"
FEEDBACK_KEY = "controller.force_feedback"
FEEDBACK_KINDS = ("smc-hinf", "smc")
"""The controllers that take ``controller.force_feedback = "integral"`` (the paper's law)."""
TARGET_REL = 0.01
"""The force target of issue 13: the final force within 1 % of F_d."""


def _controllers() -> tuple[str, ...]:
    return tuple(CONTROLLERS)


@dataclass(frozen=True)
class RobustnessGrid:
    """The study's axes (default: 9 controller rows x 2 walls x 7 wall models = 126 runs).

    The rows: the 7 controllers, and the paper's two laws with force feedback.

    Attributes:
        controllers: controller kinds (default: all of `pegasus.scenario.CONTROLLERS`).
        force_feedback: "none" and/or "integral": with "integral", the kinds of
            `FEEDBACK_KINDS` among ``controllers`` also run with force feedback.
        modes: "output" and/or "full" (default: output, the rig's).
        stiffness_N_m: true wall stiffnesses k > 0 [N/m].
        wall_offsets_m: model plane offsets [m] (finite, non-zero), with the true k.
        stiffness_scales: k_model / k (finite, > 0, not 1), with the true plane.
        include_exact: also run the exact model (offset 0, scale 1) as the reference.
        duration_s: simulated time per run > 0 [s]; None: the scenario's.
    """

    controllers: tuple[str, ...] = field(default_factory=_controllers)
    modes: tuple[str, ...] = ("output",)
    force_feedback: tuple[str, ...] = ("none", "integral")
    stiffness_N_m: tuple[float, ...] = (1e3, 1e4)
    wall_offsets_m: tuple[float, ...] = (-5e-3, -1e-3, 1e-3, 5e-3)
    stiffness_scales: tuple[float, ...] = (0.5, 2.0)
    include_exact: bool = True
    duration_s: float | None = None

    def __post_init__(self) -> None:
        for name, valid in (("controllers", CONTROLLERS), ("modes", MODES),
                            ("force_feedback", ("none", "integral"))):
            values = tuple(getattr(self, name))
            object.__setattr__(self, name, values)
            if not values:
                raise StudyError(f"{name} is empty; choose from {', '.join(valid)}")
            bad = [v for v in values if v not in valid]
            if bad:
                raise StudyError(
                    f"unknown {name} {', '.join(map(repr, bad))}; valid: {', '.join(valid)}"
                )
        ks = _numbers("stiffness_N_m", self.stiffness_N_m)
        if not ks or not all(k > 0 for k in ks):
            raise StudyError(f"stiffness_N_m must be a non-empty list of numbers > 0, got {ks}")
        object.__setattr__(self, "stiffness_N_m", ks)
        offs = _numbers("wall_offsets_m", self.wall_offsets_m)
        if any(o == 0.0 for o in offs):
            raise StudyError("wall_offsets_m: 0 is the exact model; leave it out "
                             "(include_exact runs it)")
        object.__setattr__(self, "wall_offsets_m", offs)
        scales = _numbers("stiffness_scales", self.stiffness_scales)
        if not all(s > 0 for s in scales) or any(s == 1.0 for s in scales):
            raise StudyError(
                f"stiffness_scales must be numbers > 0 other than 1 (1 is the exact model), "
                f"got {scales}"
            )
        object.__setattr__(self, "stiffness_scales", scales)
        if not (offs or scales or self.include_exact):
            raise StudyError("no wall model to run: give wall_offsets_m or stiffness_scales")
        if self.force_feedback == ("integral",) and not self.feedback_controllers:
            raise StudyError(
                f"force_feedback 'integral' alone needs one of {', '.join(FEEDBACK_KINDS)} "
                "among the controllers (the paper's law is the one with force feedback)")
        if self.duration_s is not None:
            d = _numbers("duration_s", (self.duration_s,))[0]
            if d <= 0:
                raise StudyError(f"duration_s must be > 0 s, got {d}")
            object.__setattr__(self, "duration_s", d)

    @property
    def cases(self) -> list[tuple[float, float]]:
        """The wall models as (offset [m], scale), the exact one first if included."""
        out = [(0.0, 1.0)] if self.include_exact else []
        out += [(o, 1.0) for o in sorted(self.wall_offsets_m)]
        out += [(0.0, s) for s in sorted(self.stiffness_scales)]
        return out

    @property
    def feedback_controllers(self) -> tuple[str, ...]:
        """The controllers run with force feedback (if "integral" is in ``force_feedback``)."""
        return tuple(c for c in self.controllers if c in FEEDBACK_KINDS)

    @property
    def runs(self) -> int:
        """Number of runs of the grid."""
        rows = len(self.controllers) if "none" in self.force_feedback else 0
        if "integral" in self.force_feedback:
            rows += len(self.feedback_controllers)
        return rows * len(self.modes) * len(self.stiffness_N_m) * len(self.cases)


def _numbers(name: str, values: Sequence[Any]) -> tuple[float, ...]:
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise StudyError(f"{name} must be numbers, got {v!r}")
        if not math.isfinite(float(v)):
            raise StudyError(f"{name} must be finite, got {v!r}")
        out.append(float(v))
    return tuple(out)


def case_label(offset_m: float, scale: float) -> str:
    """A case's short name: ``exact``, ``offset +1 mm``, ``k x0.5``."""
    if offset_m != 0.0:
        return f"offset {1e3 * offset_m:+g} mm"
    if scale != 1.0:
        return f"k x{scale:g}"
    return "exact"


def robustness_specs(scenario: Scenario, grid: RobustnessGrid) -> dict[str, Any]:
    """The `SweepSpec`s of the study: ``offset`` (with the exact model) and ``scale``."""
    from pegasus.study.sweep import ParamSpec, SweepSpec

    axes: dict[str, tuple[str, list[float]]] = {}
    offsets = ([0.0] if grid.include_exact else []) + sorted(grid.wall_offsets_m)
    if offsets:
        axes["offset"] = (OFFSET_KEY, offsets)
    if grid.stiffness_scales:
        axes["scale"] = (SCALE_KEY, sorted(grid.stiffness_scales))
    base = scenario.replace(**{OFFSET_KEY: 0.0, SCALE_KEY: 1.0, FEEDBACK_KEY: "none"})
    variants: list[tuple[str, list[str], list[tuple[str, list[str]]]]] = []
    if "none" in grid.force_feedback:
        variants.append(("", list(grid.controllers), []))
    if "integral" in grid.force_feedback and grid.feedback_controllers:
        variants.append(("-fi", list(grid.feedback_controllers),
                         [(FEEDBACK_KEY, ["integral"])]))
    specs = {}
    for suffix, kinds, extra in variants:
        for name, (key, values) in axes.items():
            where = f"robustness ({name}{suffix})"
            params = tuple(
                ParamSpec.parse(path, vals, "grid", where)
                for path, vals in (
                    ("controller.kind", kinds),
                    *extra,
                    ("controller.mode", list(grid.modes)),
                    ("wall.stiffness_N_m", list(grid.stiffness_N_m)),
                    (key, values),
                )
            )
            spec = SweepSpec(base, params, "grid", duration_s=grid.duration_s, source=where)
            spec.validate_points()
            specs[name + suffix] = spec
    return specs


def controller_label(row: dict[str, Any]) -> str:
    """A row's controller: its kind, with ``+fi`` for force feedback (``smc-hinf+fi``)."""
    kind = str(row["controller.kind"])
    return kind + "+fi" if row.get(FEEDBACK_KEY) == "integral" else kind


@dataclass
class RobustnessStudy:
    """What `run_robustness` wrote and measured.

    Attributes:
        csv: the joined table (one row per run, with ``case`` and ``force_error_pct``).
        markdown: ``robustness.md`` (the summary and the full table).
        rows: the joined rows (dicts, cells parsed: numbers are numbers).
        failed: number of runs that did not finish ("diverged" or "error").
    """

    csv: Path
    markdown: Path
    rows: list[dict[str, Any]]
    failed: int


def run_robustness(
    scenario: Scenario,
    out_dir: str | Path,
    grid: RobustnessGrid | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool | None = None,
) -> RobustnessStudy:
    """Run the study and write ``robustness.csv``, the per-error tables and ``robustness.md``.

    Args:
        scenario: the base scenario (the paper's for ``pegasus robustness``); its own wall
            model errors are reset to the exact model before the grid's are applied.
        out_dir: output directory (created).
        grid: the axes (default `RobustnessGrid()`).
        workers: local worker processes (default one per core; 1 runs in this process).
        scheduler: a dask.distributed scheduler address instead of local processes.
        resume: keep the rows already in the per-error tables, run the rest.
        overwrite: replace existing tables.
        progress: a progress bar on stderr (None: only on a terminal).

    Raises:
        SpecError: ``DIR/robustness.csv`` exists and neither ``resume`` nor ``overwrite``.
    """
    from pegasus.study.sweep import (
        SpecError,
        check_workers,
        make_executor,
        read_table,
        run_sweep,
    )

    g = grid or RobustnessGrid()
    check_workers(workers)
    out = Path(out_dir)
    joined = out / "robustness.csv"
    if joined.exists() and not (resume or overwrite):
        raise SpecError(
            f"{str(joined)!r} exists; pass --resume to continue it or --overwrite to replace it"
        )
    specs = robustness_specs(scenario, g)
    out.mkdir(parents=True, exist_ok=True)
    handle = make_executor(workers, scheduler)
    rows: list[dict[str, Any]] = []
    try:
        for name, spec in specs.items():
            table = out / f"robustness-{name}.csv"
            run_sweep(spec, table, executor=handle.executor, resume=resume,
                      overwrite=overwrite, progress=progress, parquet=False)
            rows += [_joined_row(r) for r in read_table(table)]
    finally:
        handle.close()
    write_rows_csv(joined, rows)
    md = out / "robustness.md"
    md.write_text(summary_markdown(rows) + "\n\n" + full_markdown(rows) + "\n")
    failed = sum(r.get("status") != "ok" for r in rows)
    return RobustnessStudy(joined, md, rows, failed)


def _joined_row(r: dict[str, Any]) -> dict[str, Any]:
    off = number(r.get(OFFSET_KEY)) or 0.0
    scale = number(r.get(SCALE_KEY))
    scale = 1.0 if scale is None else scale
    err, ref = number(r.get("force_error_N")), number(r.get("force_ref_N"))
    pct = None if err is None or not ref else 100.0 * err / ref
    lead = {"case": case_label(off, scale), OFFSET_KEY: off, SCALE_KEY: scale,
            FEEDBACK_KEY: r.get(FEEDBACK_KEY) or "none", "force_error_pct": pct}
    return {**lead, **{k: v for k, v in r.items() if k not in lead}}


def within_target(row: dict[str, Any]) -> bool:
    """Whether a run ended within `TARGET_REL` (1 %) of F_d with no rebound."""
    err, ref = number(row.get("force_error_N")), number(row.get("force_ref_N"))
    reb = number(row.get("rebounds"))
    return (row.get("status") == "ok" and err is not None and ref is not None
            and abs(err) <= TARGET_REL * abs(ref) and reb == 0)


def _groups(rows: Sequence[dict[str, Any]]) -> dict[tuple[str, str, float], list[dict[str, Any]]]:
    out: dict[tuple[str, str, float], list[dict[str, Any]]] = {}
    for r in rows:
        key = (controller_label(r), str(r["controller.mode"]), float(r["wall.stiffness_N_m"]))
        out.setdefault(key, []).append(r)
    return out


def _cases(rows: Sequence[dict[str, Any]]) -> list[str]:
    seen: list[str] = []
    for r in rows:
        if r["case"] not in seen:
            seen.append(r["case"])
    return seen


def _f(v: Any, spec: str) -> str:
    x = number(v)
    return "-" if x is None else format(x, spec)


def summary_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The short table: per controller, mode and wall, the final force error of each case.

    Columns: final force - F_d [N] per wall model (a failed run: ``fail``), then over the
    wall errors only (the exact model left out): runs within 1 % of F_d with no rebound,
    runs with rebounds, the largest peak force [N] and the largest |force error| [N].
    """
    cases = _cases(rows)
    wrong = [c for c in cases if c != "exact"]
    head = ("| controller | mode | k [N/m] | " + " | ".join(cases)
            + f" | within 1 % (of {len(wrong)}) | with rebounds | max peak [N] "
            "| max \\|error\\| [N] |")
    lines = [head, "|" + "---|" * (3 + len(cases) + 4)]
    for (kind, mode, k), rs in _groups(rows).items():
        by_case = {r["case"]: r for r in rs}
        cells = []
        for c in cases:
            r = by_case.get(c)
            if r is None:
                cells.append("")
            elif r.get("status") != "ok":
                cells.append("fail")
            else:
                reb = int(number(r.get("rebounds")) or 0)
                cells.append(_f(r.get("force_error_N"), "+.2f") + (f" ({reb} reb.)" if reb
                                                                   else ""))
        bad = [by_case[c] for c in wrong if c in by_case]
        ok = [r for r in bad if r.get("status") == "ok"]
        peaks = [v for r in ok if (v := number(r.get("peak_force_N"))) is not None]
        errs = [abs(v) for r in ok if (v := number(r.get("force_error_N"))) is not None]
        n_reb = sum((number(r.get("rebounds")) or 0) > 0 for r in ok)
        lines.append(
            f"| {kind} | {mode} | {k:.0e} | " + " | ".join(cells)
            + f" | {sum(within_target(r) for r in bad)} | {n_reb} | "
            f"{_f(max(peaks, default=None), '.1f')} | {_f(max(errs, default=None), '.2f')} |"
        )
    return "\n".join(lines).replace("e+03", "e3").replace("e+04", "e4")


def full_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """Every run: final force, its error (N and % of F_d), rebounds, peak force, settling."""
    lines = [
        "| controller | mode | k [N/m] | wall model | final force [N] | error [N] | error [%] "
        "| rebounds | contacts | peak force [N] | settling [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (kind, mode, k), rs in _groups(rows).items():
        for r in rs:
            if r.get("status") != "ok":
                lines.append(f"| {kind} | {mode} | {k:.0e} | {r['case']} | "
                             f"{r.get('status')}: {r.get('error', '')} |  |  |  |  |  |  |")
                continue
            lines.append(
                f"| {kind} | {mode} | {k:.0e} | {r['case']} | {_f(r.get('final_force_N'), '.3f')}"
                f" | {_f(r.get('force_error_N'), '+.3f')} | {_f(r.get('force_error_pct'), '+.1f')}"
                f" | {r.get('rebounds')} | {r.get('contacts')} | {_f(r.get('peak_force_N'), '.1f')}"
                f" | {_f(r.get('settling_time_s'), '.2f')} |"
            )
    return "\n".join(lines).replace("e+03", "e3").replace("e+04", "e4")


def grid_from_options(**options: Any) -> RobustnessGrid:
    """A `RobustnessGrid` from the options given (None keeps the default)."""
    return dataclasses.replace(
        RobustnessGrid(), **{k: v for k, v in options.items() if v is not None}
    )
