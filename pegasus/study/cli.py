"""The ``sweep``, ``tune``, ``heatmap``, ``rebounds`` and ``robustness`` commands of ``pegasus``.

`add_commands` registers them on the main parser's subparsers; each command function takes the
parsed namespace and returns an exit status. Errors are `pegasus.errors` types, which the main
CLI prints as one line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from pegasus.errors import ParameterError, PegasusError


def add_commands(subparsers: Any) -> None:
    """Register ``sweep``, ``tune``, ``heatmap``, ``rebounds`` and ``robustness``."""
    p = subparsers.add_parser(
        "sweep", help="run a parameter sweep (grid or random) of a scenario: CSV table"
    )
    p.add_argument("spec", metavar="SPEC.toml", help="sweep spec (docs/rebound-study.md)")
    p.add_argument("--out", required=True, metavar="CSV", help="results table (CSV)")
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local worker processes (default: one per core; 1 runs in this process)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a dask.distributed scheduler, e.g. tcp://host:8786 (needs pegasus[dask])",
    )
    p.add_argument(
        "--resume", action="store_true", help="continue an interrupted table: skip its run ids"
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing table")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--oversubscribe",
        action="store_true",
        help="allow more than 4 local workers per core",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a field of the base scenario, e.g. --set wall.stiffness_N_m=3e4; "
        "repeatable",
    )
    p.set_defaults(func=cmd_sweep)

    p = subparsers.add_parser(
        "tune", help="tune the sliding-mode gains for fewer rebounds (vs the base gains)"
    )
    p.add_argument("spec", metavar="SPEC.toml", help="tuning spec (docs/rebound-study.md)")
    p.add_argument("--json", metavar="PATH|-", help="write the result as JSON (- = stdout)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler")
    p.add_argument(
        "--oversubscribe",
        action="store_true",
        help="allow more than 4 local workers per core",
    )
    p.set_defaults(func=cmd_tune)

    p = subparsers.add_parser("heatmap", help="plot a metric of a sweep table over two fields")
    p.add_argument("table", metavar="RESULTS.csv", help="a table written by pegasus sweep")
    p.add_argument("--x", required=True, metavar="FIELD", help="column on the x axis")
    p.add_argument("--y", required=True, metavar="FIELD", help="column on the y axis")
    p.add_argument("--metric", default="rebounds", metavar="COLUMN", help="default: rebounds")
    p.add_argument("--out", required=True, metavar="PNG", help="image file to write")
    p.set_defaults(func=cmd_heatmap)
    add_rebounds_command(subparsers)
    add_robustness_command(subparsers)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``pegasus sweep``."""
    from pegasus.study.sweep import check_workers, load_sweep_spec, run_sweep

    check_workers(args.workers, args.oversubscribe)
    spec = load_sweep_spec(args.spec)
    if args.set:
        import dataclasses

        from pegasus.scenario_tools import parse_overrides

        spec = dataclasses.replace(spec, base=spec.base.replace(**parse_overrides(args.set)))
        spec.validate_points()
    res = run_sweep(
        spec,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=False if args.no_progress else None,
        oversubscribe=args.oversubscribe,
    )
    extra = f" and {res.parquet}" if res.parquet else ""
    torn = f", {res.torn} torn row(s) re-run" if res.torn else ""
    print(
        f"{res.total} runs ({res.skipped} resumed, {res.ran} run, {res.failed} failed{torn}) "
        f"-> {res.path}{extra}"
    )
    if res.error_log is not None:
        print(f"pegasus: warning: unexpected errors, tracebacks in {res.error_log}",
              file=sys.stderr)
    if res.rows and res.failed == len(res.rows):
        first = res.rows[0].get("error", "")
        raise PegasusError(
            f"every run of the sweep failed (run 0: {first}); the table {res.path} holds "
            "the error of each run"
        )
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """``pegasus tune``."""
    from pegasus.study.sweep import check_workers
    from pegasus.study.tune import GAINS, load_tune_spec, tune

    check_workers(args.workers)
    spec = load_tune_spec(args.spec)
    res = tune(spec, workers=args.workers, scheduler=args.scheduler,
               oversubscribe=args.oversubscribe)
    out = res.as_dict()
    if args.json:
        text = json.dumps(out, indent=2, default=str)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n")
        if args.json == "-":
            return 0

    def fmt(m: dict[str, Any], key: str, spec_: str = ".3f") -> str:
        v = m.get(key)
        return "-" if v is None else format(v, spec_)

    print(f"condition: {out['condition']['overrides'] or 'base scenario'}")
    print("| gains | lambda | mu | nu | beta | rebounds | peak force [N] | settling [s] | J |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, g, m, j in (
        ("base", res.baseline_gains, res.baseline_metrics, res.baseline_objective),
        ("tuned", res.gains, res.metrics, res.objective),
    ):
        cols = " | ".join(",".join(f"{x:.3g}" for x in g[k]) for k in GAINS)
        print(
            f"| {label} | {cols} | {m.get('rebounds', '-')} | {fmt(m, 'peak_force_N', '.2f')} "
            f"| {fmt(m, 'settling_time_s')} | {j:.4g} |"
        )
    bb = res.best_baseline
    if bb:
        m = bb["metrics"]
        print(
            f"| best baseline: {bb['controller']} | - | - | - | - | {m.get('rebounds', '-')} | "
            f"{fmt(m, 'peak_force_N', '.2f')} | {fmt(m, 'settling_time_s')} | "
            f"{bb['objective']:.4g} |"
        )
    c = res.constraints
    print(
        f"constraints ok: {c['ok']} (Hurwitz {c['sliding_poles_hurwitz']}, beta > N "
        f"{c['reaching_beta_gt_N']}, gamma feasible {c.get('gamma_feasible', 'n/a')}); "
        f"{res.evaluations} simulations"
    )
    return 0


def cmd_heatmap(args: argparse.Namespace) -> int:
    """``pegasus heatmap``."""
    from pegasus.study.sweep import read_table

    rows = read_table(args.table)
    if not rows:
        raise ParameterError(f"{args.table!r} has no rows")
    for col in (args.x, args.y, args.metric):
        if col not in rows[0]:
            raise ParameterError(
                f"{args.table!r} has no column {col!r}; columns: {', '.join(rows[0])}"
            )
    grid, xs, ys = heatmap_grid(rows, args.x, args.y, args.metric)
    from pegasus.viz.figures import plot_heatmap

    plot_heatmap(
        grid,
        xs,
        ys,
        x_label=args.x,
        y_label=args.y,
        metric_label=args.metric + " (mean over other fields)",
        path=args.out,
    )
    print(f"{args.metric} over {args.x} x {args.y} ({len(rows)} rows) -> {args.out}")
    return 0


MAX_CELLS = 12  # distinct values per heatmap axis; a continuous axis is binned beyond
MAX_CATEGORIES = 60  # distinct text values per heatmap axis (they cannot be binned)


def heatmap_grid(
    rows: list[dict[str, Any]], x: str, y: str, metric: str
) -> tuple[list[list[float]], list[Any], list[Any]]:
    """Mean of ``metric`` per (y, x) cell (rows failed or without a value are left out: NaN).

    An axis with more than `MAX_CELLS` distinct numbers (a random sweep) is cut into
    `MAX_CELLS` equal bins, labelled by their centres (log-spaced bins if its values are
    positive, span more than two decades and their median is nearer the geometric than the
    arithmetic middle, as for a ``log = true`` range); other axes keep one cell per value.
    """
    xs, xkey = _axis(rows, x)
    ys, ykey = _axis(rows, y)
    sums: dict[tuple[Any, Any], list[float]] = {}
    for r in rows:
        v = r.get(metric)
        if isinstance(v, bool):
            v = float(v)
        if isinstance(v, int | float) and r[x] is not None and r[y] is not None:
            sums.setdefault((ykey(r[y]), xkey(r[x])), []).append(float(v))
    grid = [
        [float(sum(c) / len(c)) if (c := sums.get((yy, xx))) else math.nan for xx in xs]
        for yy in ys
    ]
    return grid, xs, ys


def _axis(rows: list[dict[str, Any]], col: str) -> tuple[list[Any], Any]:
    """The axis labels of a column and the map from a cell value to its label."""
    import numpy as np

    vals = {r[col] for r in rows if r[col] is not None}
    if not vals:
        raise PegasusError(f"column {col!r} has no values")
    nums = [v for v in vals if isinstance(v, int | float) and not isinstance(v, bool)]
    if len(vals) <= MAX_CELLS or len(nums) != len(vals):
        if len(vals) > MAX_CATEGORIES:
            raise ParameterError(
                f"column {col!r} has {len(vals)} distinct non-numeric values; a heatmap axis "
                f"holds at most {MAX_CATEGORIES}: choose another column"
            )
        labels = sorted(vals, key=_sort_key)
        return labels, lambda v: v
    arr = np.array(nums, dtype=float)
    lo, hi = float(arr.min()), float(arr.max())
    log = False
    if lo > 0 and hi / lo > 100:  # log bins if the values look log-spaced: the median is
        med = float(np.median(arr))  # nearer the geometric than the arithmetic mid-range
        log = abs(math.log(med / math.sqrt(lo * hi))) < abs(math.log(med / (0.5 * (lo + hi))))
    edges = np.geomspace(lo, hi, MAX_CELLS + 1) if log else np.linspace(lo, hi, MAX_CELLS + 1)
    centres = np.sqrt(edges[:-1] * edges[1:]) if log else 0.5 * (edges[:-1] + edges[1:])
    labels = [float(c) for c in centres]

    def key(v: Any) -> Any:
        i = int(np.clip(np.searchsorted(edges, float(v), side="right") - 1, 0, MAX_CELLS - 1))
        return labels[i]

    return labels, key


def _sort_key(v: Any) -> tuple[int, Any]:
    return (0, v) if isinstance(v, int | float) else (1, str(v))


def _floats(text: str | None, name: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ParameterError(f"{name} must be comma-separated numbers, got {text!r}") from None


def _names(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(x.strip() for x in text.split(",") if x.strip())


def add_rebounds_command(subparsers: Any) -> None:
    """Register ``rebounds`` (the rebound benchmark, `pegasus.study.rebounds`)."""
    p = subparsers.add_parser(
        "rebounds",
        help="rebound benchmark: every controller x wall stiffness x approach x rate x mode",
    )
    p.add_argument("scenario", nargs="?", metavar="SCENARIO.toml|NAME",
                   help="base scenario (default: the paper's)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="directory for rebounds.csv, rebounds.png and the per-approach tables")
    p.add_argument("--controllers", metavar="LIST",
                   help="default: smc-hinf,smc,computed-torque,pd,impedance,admittance,parallel")
    p.add_argument("--modes", metavar="LIST", help="default: output,full")
    p.add_argument("--stiffness", metavar="LIST", help="wall k [N/m], default: 1e3,1e4,3e4,5e4")
    p.add_argument("--approaches", metavar="LIST", help="start,rest,speed (default: all)")
    p.add_argument("--rates", metavar="LIST", help="control rates [Hz], default: 250,500,1000")
    p.add_argument("--duration", type=float, metavar="S", help="per run [s], default 1.5")
    p.add_argument("--rest-gap", type=float, metavar="M", help="rest start gap [m], default 0.002")
    p.add_argument("--speed-gap", type=float, metavar="M",
                   help="speed start gap [m], default 0.005")
    p.add_argument("--approach-speed", type=float, metavar="M_S",
                   help="speed start's tip speed toward the wall [m/s], default 0.1")
    p.add_argument("--no-plot", action="store_true", help="do not draw rebounds.png")
    _add_study_run_options(p)
    p.set_defaults(func=cmd_rebounds)


def _add_study_run_options(p: Any) -> None:
    """Where and how a study's sweeps run (shared by ``rebounds`` and ``robustness``)."""
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler")
    p.add_argument("--resume", action="store_true", help="keep finished runs, run the rest")
    p.add_argument("--overwrite", action="store_true", help="replace existing tables")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_rebounds(args: argparse.Namespace) -> int:
    """``pegasus rebounds``."""
    from pegasus.scenario import load_scenario
    from pegasus.study.rebounds import grid_from_options, run_rebounds, summary_markdown

    grid = grid_from_options(
        controllers=_names(args.controllers),
        modes=_names(args.modes),
        stiffness_N_m=_floats(args.stiffness, "--stiffness"),
        approaches=_names(args.approaches),
        control_rates_hz=_floats(args.rates, "--rates"),
        duration_s=args.duration,
        rest_gap_m=args.rest_gap,
        speed_gap_m=args.speed_gap,
        approach_speed_m_s=args.approach_speed,
    )
    res = run_rebounds(
        load_scenario(args.scenario),
        args.out,
        grid,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=False if args.no_progress else None,
        figure=not args.no_plot,
    )
    print(summary_markdown(res.summary))
    fig = f" and {res.figure}" if res.figure else ""
    print(f"{len(res.rows)} runs ({res.failed} failed) -> {res.csv}{fig}")
    return 0


def add_robustness_command(subparsers: Any) -> None:
    """Register ``robustness`` (a wrong wall model, `pegasus.study.robustness`)."""
    p = subparsers.add_parser(
        "robustness",
        help="every controller with a wrong wall model (offset, stiffness): force error table",
    )
    p.add_argument("scenario", nargs="?", metavar="SCENARIO.toml|NAME",
                   help="base scenario (default: the paper's)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="directory for robustness.csv, robustness.md and the per-error tables")
    p.add_argument("--controllers", metavar="LIST", help="default: every controller")
    p.add_argument("--modes", metavar="LIST", help="default: output")
    p.add_argument("--force-feedback", metavar="LIST",
                   help="none,integral (default both: the paper's law also with force "
                   "feedback, rows smc-hinf+fi, smc+fi)")
    p.add_argument("--stiffness", metavar="LIST", help="true wall k [N/m], default: 1e3,1e4")
    p.add_argument("--offsets", metavar="LIST",
                   help="model wall offsets [m] (> 0: the wall is nearer than the model), "
                   "default: -5e-3,-1e-3,1e-3,5e-3")
    p.add_argument("--scales", metavar="LIST",
                   help="model stiffness / true stiffness, default: 0.5,2")
    p.add_argument("--duration", type=float, metavar="S",
                   help="per run [s], default: the scenario's (10 s for the paper)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a field of the base scenario, e.g. --set "
                   "controller.force_integral_gain=5; repeatable")
    _add_study_run_options(p)
    p.set_defaults(func=cmd_robustness)


def cmd_robustness(args: argparse.Namespace) -> int:
    """``pegasus robustness``."""
    from pegasus.scenario import load_scenario
    from pegasus.study.robustness import grid_from_options, run_robustness, summary_markdown

    grid = grid_from_options(
        controllers=_names(args.controllers),
        modes=_names(args.modes),
        force_feedback=_names(args.force_feedback),
        stiffness_N_m=_floats(args.stiffness, "--stiffness"),
        wall_offsets_m=_floats(args.offsets, "--offsets"),
        stiffness_scales=_floats(args.scales, "--scales"),
        duration_s=args.duration,
    )
    scenario = load_scenario(args.scenario)
    if args.set:
        from pegasus.scenario_tools import parse_overrides

        scenario = scenario.replace(**parse_overrides(args.set))
    res = run_robustness(
        scenario,
        args.out,
        grid,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=False if args.no_progress else None,
    )
    print(summary_markdown(res.rows))
    print(f"{len(res.rows)} runs ({res.failed} failed) -> {res.csv} and {res.markdown}")
    if res.rows and res.failed == len(res.rows):
        raise PegasusError(
            f"every run of the study failed (first: {res.rows[0].get('error', '')}); "
            f"{res.csv} holds the error of each run"
        )
    return 0
