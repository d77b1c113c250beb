"""The rebound benchmark: every controller over wall stiffness x approach x control rate x mode.

``pegasus rebounds [SCENARIO] --out DIR`` (`run_rebounds`) asks the paper's title question of
every controller under the same conditions. The grid (`ReboundGrid`) is the cartesian product
of

* controller: ``smc-hinf`` (the paper), ``smc`` (without the H-infinity term),
  ``computed-torque`` and ``pd`` (the baselines of `pegasus.control.baselines`);
* mode: ``output`` (only q measured, the rig) and ``full`` (true velocity and Dahl state);
* wall stiffness k [N/m];
* approach: ``start`` (the scenario's own initial state: Table 2's start for the paper),
  ``rest`` (at rest ``rest_gap_m`` before the wall) and ``speed`` (``speed_gap_m`` before
  the wall, moving toward it at ``approach_speed_m_s``);
* control rate [Hz].

The ``rest`` and ``speed`` postures are the contact posture of eq (9) for zero force on a
plane moved ``gap`` out of the wall (the paper's wall; `desired_configuration` for any
other robot), and the ``speed`` joint velocity is the least-norm one giving the tip velocity
-V n (toward the wall). Each approach is one `SweepSpec` (its initial state as overrides, the
other axes as grid parameters) run by `run_sweep` on one shared executor (a process pool, or a
dask cluster), into ``DIR/rebounds-<approach>.csv``; ``DIR/rebounds.csv`` joins them with an
``approach`` column, ``DIR/rebounds.png`` draws one small heatmap (k x rate, colour and label:
rebounds) per controller and approach/mode, and `summary_rows` gives the short table.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pegasus.errors import ParameterError
from pegasus.scenario import CONTROLLERS, MODES, Scenario
from pegasus.study._rows_io import number, write_rows_csv

APPROACHES = ("start", "rest", "speed")
"""Valid approach names of the benchmark."""


@dataclass(frozen=True)
class ReboundGrid:
    """The benchmark's axes and run settings (defaults: 288 runs, about a minute on 2 cores).

    Attributes:
        controllers: controller kinds (from `pegasus.scenario.CONTROLLERS`).
        modes: "output" and/or "full".
        stiffness_N_m: wall stiffnesses k > 0 [N/m].
        approaches: from `APPROACHES`.
        control_rates_hz: control rates > 0 [Hz].
        duration_s: simulated time per run > 0 [s].
        rest_gap_m: distance of the ``rest`` start from the wall > 0 [m].
        speed_gap_m: distance of the ``speed`` start from the wall > 0 [m].
        approach_speed_m_s: tip speed toward the wall of the ``speed`` start > 0 [m/s].
    """

    controllers: tuple[str, ...] = CONTROLLERS
    modes: tuple[str, ...] = MODES
    stiffness_N_m: tuple[float, ...] = (1e3, 1e4, 3e4, 5e4)
    approaches: tuple[str, ...] = APPROACHES
    control_rates_hz: tuple[float, ...] = (250.0, 500.0, 1000.0)
    duration_s: float = 1.5
    rest_gap_m: float = 0.002
    speed_gap_m: float = 0.005
    approach_speed_m_s: float = 0.1

    def __post_init__(self) -> None:
        for name, values, valid in (
            ("controllers", self.controllers, CONTROLLERS),
            ("modes", self.modes, MODES),
            ("approaches", self.approaches, APPROACHES),
        ):
            object.__setattr__(self, name, tuple(values))
            if not values:
                raise ParameterError(f"{name} is empty; choose from {', '.join(valid)}")
            bad = [v for v in values if v not in valid]
            if bad:
                raise ParameterError(
                    f"unknown {name} {', '.join(map(repr, bad))}; valid: {', '.join(valid)}"
                )
        for name in ("stiffness_N_m", "control_rates_hz"):
            vals = tuple(float(v) for v in getattr(self, name))
            if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
                raise ParameterError(f"{name} must be a non-empty list of numbers > 0, got {vals}")
            object.__setattr__(self, name, vals)
        for name in ("duration_s", "rest_gap_m", "speed_gap_m", "approach_speed_m_s"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {v!r}")

    @property
    def runs(self) -> int:
        """Number of runs of the grid."""
        return (len(self.controllers) * len(self.modes) * len(self.stiffness_N_m)
                * len(self.approaches) * len(self.control_rates_hz))


def approach_state(
    scenario: Scenario, approach: str, grid: ReboundGrid
) -> tuple[list[float], list[float]]:
    """Initial joint positions and velocities [deg, deg/s] (file units) of an approach.

    Args:
        scenario: the base scenario (robot, wall, initial state).
        approach: one of `APPROACHES`.
        grid: gaps and approach speed.

    Returns:
        (q_deg, v_deg_s), each a list of n floats.
    """
    from pegasus.control.reference import desired_configuration, pegasus_desired_configuration
    from pegasus.dynamics import Wall
    from pegasus.scenario import build

    if approach not in APPROACHES:
        raise ParameterError(f"unknown approach {approach!r}; valid: {', '.join(APPROACHES)}")
    setup = build(scenario, controller="pd")
    robot, wall = setup.robot, setup.wall
    if approach == "start":
        return [math.degrees(x) for x in setup.q0], [math.degrees(x) for x in setup.v0]
    gap = grid.rest_gap_m if approach == "rest" else grid.speed_gap_m
    near = Wall(point=wall.p + gap * wall.n, normal=wall.n, stiffness=wall.stiffness)
    ref = scenario.reference
    if scenario.robot.model == "pegasus" and scenario.wall.x0_m is not None:
        q = pegasus_desired_configuration(
            0.0, near, q_d1=math.radians(ref.q_d1_deg), q_d3=math.radians(ref.q_d3_deg)
        )
    else:
        q = desired_configuration(robot, near, 0.0, q_init=setup.q0,
                                  contact_point=ref.contact_point_m,
                                  posture_weight=ref.posture_weight)
    v = np.zeros(robot.n)
    if approach == "speed":
        v = np.linalg.pinv(robot.tip_jacobian(q)) @ (-grid.approach_speed_m_s * wall.n)
    return [math.degrees(x) for x in q], [math.degrees(x) for x in v]


def approach_spec(scenario: Scenario, approach: str, grid: ReboundGrid) -> Any:
    """The `SweepSpec` of one approach: its initial state fixed, the other axes a grid."""
    q_deg, v_deg = approach_state(scenario, approach, grid)
    return _spec(scenario, q_deg, v_deg, grid, approach)


def _spec(
    scenario: Scenario, q_deg: list[float], v_deg: list[float], grid: ReboundGrid, approach: str
) -> Any:
    from pegasus.study.sweep import ParamSpec, SweepSpec

    where = f"rebounds ({approach})"
    params = tuple(
        ParamSpec.parse(path, values, "grid", where)
        for path, values in (
            ("controller.kind", list(grid.controllers)),
            ("controller.mode", list(grid.modes)),
            ("wall.stiffness_N_m", list(grid.stiffness_N_m)),
            ("simulation.control_rate_hz", list(grid.control_rates_hz)),
        )
    )
    overrides = {"initial.q_deg": q_deg, "initial.v_deg_s": v_deg}
    spec = SweepSpec(scenario, params, "grid", duration_s=grid.duration_s, overrides=overrides,
                     source=where)
    spec.validate_points()
    return spec


@dataclass
class ReboundBenchmark:
    """What `run_rebounds` wrote and measured.

    Attributes:
        csv: the joined table (one row per run, with ``approach``).
        figure: the heatmap grid (PNG), or None if not drawn.
        rows: the table's rows (dicts, cells parsed).
        summary: `summary_rows` of the rows.
        failed: number of runs that did not finish ("diverged" or "error").
    """

    csv: Path
    figure: Path | None
    rows: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    failed: int


def run_rebounds(
    scenario: Scenario,
    out_dir: str | Path,
    grid: ReboundGrid | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool | None = None,
    figure: bool = True,
) -> ReboundBenchmark:
    """Run the benchmark and write ``rebounds.csv``, per-approach tables and ``rebounds.png``.

    Args:
        scenario: the base scenario (the paper's for ``pegasus rebounds``).
        out_dir: output directory (created).
        grid: the axes (default `ReboundGrid()`).
        workers: local worker processes (default one per core; 1 runs in this process).
        scheduler: a dask.distributed scheduler address instead of local processes.
        resume: keep the rows already in the per-approach tables, run the rest.
        overwrite: replace existing tables.
        progress: a progress bar on stderr (None: only on a terminal).
        figure: draw ``rebounds.png`` (needs matplotlib).
    """
    from pegasus.study.sweep import SpecError, check_workers, make_executor, run_sweep

    g = grid or ReboundGrid()
    check_workers(workers)
    out = Path(out_dir)
    joined = out / "rebounds.csv"
    if joined.exists() and not (resume or overwrite):
        raise SpecError(
            f"{str(joined)!r} exists; pass --resume to continue it or --overwrite to replace it"
        )
    specs = {a: approach_spec(scenario, a, g) for a in g.approaches}
    out.mkdir(parents=True, exist_ok=True)
    handle = make_executor(workers, scheduler)
    rows: list[dict[str, Any]] = []
    try:
        for a, spec in specs.items():
            res = run_sweep(spec, out / f"rebounds-{a}.csv", executor=handle.executor,
                            resume=resume, overwrite=overwrite, progress=progress,
                            parquet=False)
            rows += [{"approach": a, **r} for r in res.rows]
    finally:
        handle.close()
    write_rows_csv(joined, rows)
    fig_path = None
    if figure:
        fig_path = plot_rebounds(rows, out / "rebounds.png", g)
    failed = sum(r.get("status") != "ok" for r in rows)
    return ReboundBenchmark(joined, fig_path, rows, summary_rows(rows), failed)


def _joint_error_deg(r: dict[str, Any]) -> float | None:
    errs = [number(v) for k, v in r.items() if k.startswith("joint_error_deg_")]
    vals = [e for e in errs if e is not None]
    return max(vals) if vals else None


def summary_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The short table: per controller and mode, how often and how much it rebounds.

    Returns one dict per (controller, mode), in first-seen order, with ``runs``,
    ``runs_with_rebounds``, ``rebounds_total``, ``rebounds_max``, ``failed``,
    ``impact_speed_median_m_s``, ``peak_force_max_N``, ``force_error_max_abs_N`` (largest
    |final force - F_d| over the runs) and ``joint_error_max_deg`` (largest final joint error).
    """
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((str(r["controller.kind"]), str(r["controller.mode"])), []).append(r)
    out = []
    for (kind, mode), rs in groups.items():
        ok = [r for r in rs if r.get("status") == "ok"]
        reb = [int(number(r.get("rebounds")) or 0) for r in ok]
        imp = [v for r in ok if (v := number(r.get("impact_velocity_m_s"))) is not None]
        pk = [v for r in ok if (v := number(r.get("peak_force_N"))) is not None]
        fe = [abs(v) for r in ok if (v := number(r.get("force_error_N"))) is not None]
        je = [v for r in ok if (v := _joint_error_deg(r)) is not None]
        out.append({
            "controller": kind,
            "mode": mode,
            "runs": len(rs),
            "runs_with_rebounds": sum(x > 0 for x in reb),
            "rebounds_total": sum(reb),
            "rebounds_max": max(reb, default=0),
            "failed": len(rs) - len(ok),
            "impact_speed_median_m_s": float(np.median(imp)) if imp else None,
            "peak_force_max_N": max(pk, default=None),
            "force_error_max_abs_N": max(fe, default=None),
            "joint_error_max_deg": max(je, default=None),
        })
    return out


def summary_markdown(summary: Sequence[dict[str, Any]]) -> str:
    """`summary_rows` as a Markdown table (counts, impact speed and peak force).

    The final-force and joint errors of `summary_rows` are left out: at the benchmark's short
    runs they are transients on a stiff wall, not steady-state errors (see `pegasus compare`).
    """

    def f(v: Any, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    lines = [
        "| controller | mode | runs | runs with rebounds | rebounds (total, max) | failed | "
        "median impact speed [m/s] | max peak force [N] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['controller']} | {s['mode']} | {s['runs']} | {s['runs_with_rebounds']} | "
            f"{s['rebounds_total']}, {s['rebounds_max']} | {s['failed']} | "
            f"{f(s['impact_speed_median_m_s'], '.3f')} | {f(s['peak_force_max_N'], '.1f')} |"
        )
    return "\n".join(lines)


def plot_rebounds(rows: Sequence[dict[str, Any]], path: str | Path, grid: ReboundGrid) -> Path:
    """One small heatmap per controller (rows) and approach x mode (columns).

    Each cell is a (wall stiffness, control rate) pair coloured by its rebound count (0:
    white; a failed run is marked "x"), the count written in it.
    """
    from pegasus.viz._mpl import figure_class

    figure_cls = figure_class()
    from matplotlib.colors import BoundaryNorm, ListedColormap

    cols = [(a, m) for a in grid.approaches for m in grid.modes]
    nr, nc = len(grid.controllers), len(cols)
    fig = figure_cls(figsize=(2.2 * nc + 1.2, 1.9 * nr + 0.8))
    axes = fig.subplots(nr, nc, squeeze=False)
    levels = [0, 1, 2, 4, 8, 16, 1e9]
    cmap = ListedColormap(["#ffffff", "#fde0c5", "#facba6", "#f59e72", "#e0603c", "#a1291e"])
    norm = BoundaryNorm(levels, cmap.N)
    ks, rates = grid.stiffness_N_m, grid.control_rates_hz
    index = {
        (str(r["controller.kind"]), str(r["controller.mode"]), str(r["approach"]),
         float(r["wall.stiffness_N_m"]), float(r["simulation.control_rate_hz"])): r
        for r in rows
    }
    for i, kind in enumerate(grid.controllers):
        for j, (a, m) in enumerate(cols):
            ax = axes[i][j]
            img = np.full((len(rates), len(ks)), np.nan)
            for yi, rate in enumerate(rates):
                for xi, k in enumerate(ks):
                    r = index.get((kind, m, a, k, rate))
                    if r is None:
                        continue
                    if r.get("status") != "ok":
                        ax.text(xi, yi, "x", ha="center", va="center", fontsize=8)
                        continue
                    n_reb = int(number(r.get("rebounds")) or 0)
                    img[yi, xi] = n_reb
                    ax.text(xi, yi, str(n_reb), ha="center", va="center", fontsize=7)
            ax.imshow(img, cmap=cmap, norm=norm, origin="lower", aspect="auto")
            ax.set_xticks(range(len(ks)), [f"{k:.0e}".replace("e+0", "e") for k in ks],
                          fontsize=6)
            ax.set_yticks(range(len(rates)), [f"{r:g}" for r in rates], fontsize=6)
            if i == 0:
                ax.set_title(f"{a}, {m}", fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{kind}\nrate [Hz]", fontsize=8)
            if i == nr - 1:
                ax.set_xlabel("k [N/m]", fontsize=7)
    fig.suptitle("rebounds per run (0 = none); x = run failed", fontsize=9)
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=110)
    return p


def grid_from_options(**options: Any) -> ReboundGrid:
    """A `ReboundGrid` from the options given (None keeps the default)."""
    return dataclasses.replace(
        ReboundGrid(), **{k: v for k, v in options.items() if v is not None}
    )


def switching_evidence(run: Any) -> dict[str, Any]:
    """Why a sliding-mode run rebounds: impact speed, sliding variable and switching term.

    Args:
        run: a `ScenarioRun` of an ``smc`` or ``smc-hinf`` scenario.

    Returns:
        JSON-ready dict: ``rebounds``, ``contacts``, ``impact_velocity_m_s``; over the
        control samples from the first onset to the end, per joint, ``s_max_rad_s`` (max |s|),
        ``band_rad_s`` (the sampled sign's predicted quasi-sliding band
        Ts sum_j |(M^-1(q_d) beta)_ij| / (2 - lambda_i Ts), notes "Sampled-data") and
        ``switch_swing`` (mean |sw_k - sw_{k-1}| / 2 of the switching term sw = sgn(s) or
        sat(s / phi): the share of samples on which the switching torque beta sw swings by
        its full 2 beta; 1 is a limit cycle at half the sample rate, 0 a still term);
        ``penetration_at_F_d_mm`` = F_d / k, the compression a release must undo.

    Raises:
        ParameterError: if the run's controller has no sliding variable.
    """
    ctrl = run.setup.controller
    tele = run.result.telemetry
    if "s" not in tele or not hasattr(ctrl, "gains"):
        raise ParameterError("switching_evidence needs a run of the smc or smc-hinf controller")
    m = run.metrics
    t, s = np.asarray(tele["t"]), np.asarray(tele["s"])
    onsets = run.result.onsets
    t0 = onsets[0].time if onsets else math.inf
    tail = t >= t0
    g = ctrl.gains
    ts = 1.0 / float(run.result.control_rate)
    minv = np.linalg.inv(run.setup.robot.mass_matrix(run.setup.q_d))
    band = ts * np.abs(minv * np.asarray(g.beta)[None, :]).sum(axis=1) / (
        2 - np.asarray(g.lambda_) * ts)
    if ctrl.switching == "sign":
        sw = np.sign(s[tail])
    else:
        sw = np.clip(s[tail] / np.asarray(ctrl.phi)[None, :], -1.0, 1.0)
    swing = (np.abs(np.diff(sw, axis=0)).mean(axis=0) / 2 if sw.shape[0] > 1
             else np.zeros(s.shape[1]))
    wall = run.setup.wall
    return {
        "rebounds": m["rebounds"],
        "contacts": m["contacts"],
        "impact_velocity_m_s": m["impact_velocity_m_s"],
        "s_max_rad_s": np.abs(s[tail]).max(axis=0).tolist() if tail.any() else None,
        "band_rad_s": band.tolist(),
        "switch_swing": np.asarray(swing).tolist(),
        "penetration_at_F_d_mm": 1e3 * run.setup.force_ref / wall.stiffness,
    }
