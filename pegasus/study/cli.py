"""The ``sweep``, ``tune`` and ``heatmap`` subcommands of the ``pegasus`` command.

`add_commands` registers them on the main parser's subparsers; each command function takes the
parsed namespace and returns an exit status. Errors are `pegasus.errors` types, which the main
CLI prints as one line.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from pegasus.errors import OptionalDependencyMissing, ParameterError, PegasusError


def add_commands(subparsers: Any) -> None:
    """Register ``sweep``, ``tune`` and ``heatmap`` on an argparse subparsers object."""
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
    p.set_defaults(func=cmd_tune)

    p = subparsers.add_parser("heatmap", help="plot a metric of a sweep table over two fields")
    p.add_argument("table", metavar="RESULTS.csv", help="a table written by pegasus sweep")
    p.add_argument("--x", required=True, metavar="FIELD", help="column on the x axis")
    p.add_argument("--y", required=True, metavar="FIELD", help="column on the y axis")
    p.add_argument("--metric", default="rebounds", metavar="COLUMN", help="default: rebounds")
    p.add_argument("--out", required=True, metavar="PNG", help="image file to write")
    p.set_defaults(func=cmd_heatmap)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``pegasus sweep``."""
    from pegasus.study.sweep import check_workers, load_sweep_spec, run_sweep

    check_workers(args.workers)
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
    )
    extra = f" and {res.parquet}" if res.parquet else ""
    print(
        f"{res.total} runs ({res.skipped} resumed, {res.ran} run, {res.failed} failed) "
        f"-> {res.path}{extra}"
    )
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """``pegasus tune``."""
    from pegasus.study.sweep import check_workers
    from pegasus.study.tune import GAINS, load_tune_spec, tune

    check_workers(args.workers)
    spec = load_tune_spec(args.spec)
    res = tune(spec, workers=args.workers, scheduler=args.scheduler)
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
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise OptionalDependencyMissing(
            "heatmap needs matplotlib: pip install 'pegasus[viz]'"
        ) from None
    import numpy as np

    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(xs), 1.2 + 0.6 * len(ys)), dpi=120)
    arr = np.array(grid, dtype=float)
    im = ax.imshow(arr, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{x:g}" if isinstance(x, float) else str(x) for x in xs])
    ax.set_yticks(range(len(ys)), [f"{y:g}" if isinstance(y, float) else str(y) for y in ys])
    ax.set_xlabel(args.x)
    ax.set_ylabel(args.y)
    for (i, j), v in np.ndenumerate(arr):
        if math.isfinite(v):
            ax.text(j, i, f"{v:.3g}", ha="center", va="center", color="w", fontsize=8)
    fig.colorbar(im, ax=ax, label=args.metric + " (mean over other fields)")
    fig.tight_layout()
    fig.savefig(args.out)
    plt.close(fig)
    print(f"{args.metric} over {args.x} x {args.y} ({len(rows)} rows) -> {args.out}")
    return 0


def heatmap_grid(
    rows: list[dict[str, Any]], x: str, y: str, metric: str
) -> tuple[list[list[float]], list[Any], list[Any]]:
    """Mean of ``metric`` per (y, x) cell (rows failed or without a value are left out: NaN)."""
    xs = sorted({r[x] for r in rows if r[x] is not None}, key=_sort_key)
    ys = sorted({r[y] for r in rows if r[y] is not None}, key=_sort_key)
    if not xs or not ys:
        raise PegasusError(f"columns {x!r} and {y!r} have no values")
    sums: dict[tuple[Any, Any], list[float]] = {}
    for r in rows:
        v = r.get(metric)
        if isinstance(v, bool):
            v = float(v)
        if isinstance(v, int | float):
            sums.setdefault((r[y], r[x]), []).append(float(v))
    grid = [
        [float(sum(c) / len(c)) if (c := sums.get((yy, xx))) else math.nan for xx in xs]
        for yy in ys
    ]
    return grid, xs, ys


def _sort_key(v: Any) -> tuple[int, Any]:
    return (0, v) if isinstance(v, int | float) else (1, str(v))
