"""Matplotlib figures of a `SimulationResult`: the paper's Fig. 3 and Fig. 4 and more.

`plot_result` composes every panel in one figure, laid out for the robot's n joints; each
panel is also a function taking a matplotlib ``Axes`` so notebooks can lay them out freely:

* `plot_joint` — one joint angle against time [deg] with its set point (Fig. 3: q1, q2;
  Fig. 4: q3);
* `plot_force` — the contact force [N] with the desired force F_d (Fig. 4);
* `plot_impact_zoom` — the force around the first cluster of impacts, onsets and releases
  marked by vertical lines;
* `plot_joint_error` — |q - q_d| of every joint [deg] on a log axis;
* `plot_sliding_variable` — the controller's sliding variable s (telemetry "s");
* `plot_comparison` — several controllers overlaid: force and tip position along the wall
  normal, whole runs and zoomed on the impacts, their rebound counts in the legend;
* `plot_heatmap` — a metric of a sweep over two fields.

Figures are ``matplotlib.figure.Figure`` objects (no pyplot state, Agg when headless) that
Jupyter shows when they end a cell. matplotlib is imported only when a function here runs.
The panels live in `pegasus.viz.figures_run`, `pegasus.viz.figures_compare` and
`pegasus.viz.figures_heatmap`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from numpy.typing import ArrayLike

from pegasus.viz._mpl import DPI, figure_class, resolve_force_ref, save_png
from pegasus.viz.figures_compare import comparison_window, plot_comparison, tip_normal_position
from pegasus.viz.figures_heatmap import plot_heatmap
from pegasus.viz.figures_run import (
    CLUSTER_GAP_S,
    ZOOM_TAIL_S,
    impact_window,
    joint_errors_deg,
    plot_force,
    plot_impact_zoom,
    plot_joint,
    plot_joint_error,
    plot_sliding_variable,
    sliding_variable,
)
from pegasus.viz.frames import check_result

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult

__all__ = [
    "CLUSTER_GAP_S",
    "DPI",
    "ZOOM_TAIL_S",
    "comparison_window",
    "figure_title",
    "impact_window",
    "joint_errors_deg",
    "plot_comparison",
    "plot_force",
    "plot_heatmap",
    "plot_impact_zoom",
    "plot_joint",
    "plot_joint_error",
    "plot_result",
    "plot_sliding_variable",
    "tip_normal_position",
]

COLUMNS = 3  #: panels per row
ROW_HEIGHT_IN = 2.5  #: height of one row of panels [in]
MODE_NAMES = {"output": "output feedback", "full": "full state"}


def figure_title(
    result: SimulationResult, *, controller: str | None = None, mode: str | None = None
) -> str:
    """The figure's title: robot, controller and mode, duration, contacts and rebounds.

    ``controller`` and ``mode`` default to ``result.metadata["controller"]`` and
    ``["mode"]`` (set by `pegasus.run_scenario`); a raw `pegasus.simulate` result without
    them says "controller not named".
    """
    from pegasus.metrics import count_rebounds

    ctrl = controller if controller is not None else result.metadata.get("controller")
    md = mode if mode is not None else result.metadata.get("mode")
    who = str(ctrl) if ctrl else "controller not named"
    if md:
        who += f", {MODE_NAMES.get(str(md), str(md))}"
    nc, nr = len(result.onsets), count_rebounds(result)
    status = "" if result.status == "ok" else f" [{result.status}]"
    return (
        f"{result.robot.name}: {who}; {result.duration:g} s, {nc} contact"
        f"{'s' if nc != 1 else ''}, {nr} rebound{'s' if nr != 1 else ''}{status}"
    )


def plot_result(
    result: SimulationResult,
    path: str | Path | None = None,
    *,
    q_d: ArrayLike | None = None,
    force_ref: float | None = None,
    controller: str | None = None,
    mode: str | None = None,
    comparison: Mapping[str, SimulationResult] | None = None,
    allow_diverged: bool = False,
    dpi: int = DPI,
) -> Any:
    """Compose the result's figure for its n joints, and optionally a comparison.

    Layout, three panels a row: the joints q1..qn [deg] with q_d (ceil(n/3) rows; Fig. 3
    and 4 for the Pegasus); the contact force [N] with F_d, the impact zoom, the joint
    errors |q - q_d| [deg] (log axis); the sliding variable s1..sn, one axes each
    (ceil(n/3) rows; one note panel if the controller records no s); with ``comparison``,
    two rows: force and tip position of every run, whole and zoomed on the impacts, and
    their legend in its own panel. Each axes has a label naming it (``ax.get_label()``:
    "q1".., "force", "impact zoom", "joint error", "s1".., "compare force", "compare tip",
    "compare force zoom", "compare tip zoom", "compare legend").

    Args:
        result: the simulation result (`pegasus.simulate` or `pegasus.run_scenario`).
        path: save the figure there as PNG (``dpi``) if given.
        q_d: desired joint positions [rad], shape (n,); default ``result.metadata["q_d"]``.
        force_ref: desired force F_d [N]; default ``result.metadata["force_ref_N"]``.
        controller: the controller's name for the title; default
            ``result.metadata["controller"]``.
        mode: "output" or "full" (or any text) for the title; default
            ``result.metadata["mode"]``.
        comparison: label -> result of other controllers to overlay.
        allow_diverged: accept a diverged result.
        dpi: resolution of the saved PNG [dots per inch].

    Returns:
        The matplotlib ``Figure`` (shown as a PNG when it ends a Jupyter cell).

    Raises:
        ResultError: the result is empty, diverged without ``allow_diverged``, or q_d does
            not have n finite entries.
        ParameterError: force_ref is not a finite number.
        OptionalDependencyMissing: matplotlib is not installed.
    """
    check_result(result, allow_diverged=allow_diverged)
    fd = resolve_force_ref(result, force_ref)
    Figure = figure_class()
    n = int(result.q.shape[1])
    ts = sliding_variable(result)
    m = ts[1].shape[1] if ts is not None else 0
    rows_q = math.ceil(n / COLUMNS)
    rows_s = math.ceil(m / COLUMNS) if m else 1
    rows = rows_q + 1 + rows_s + (2 if comparison else 0)
    fig = Figure(figsize=(13.0, ROW_HEIGHT_IN * rows + 0.5), dpi=dpi, layout="constrained")
    gs = fig.add_gridspec(rows, COLUMNS)

    def cell(r: int, c: int | slice, label: str, sharex: Any = None) -> Any:
        ax = fig.add_subplot(gs[r, c], sharex=sharex)
        ax.set_label(label)
        return ax

    for j in range(n):
        plot_joint(cell(j // COLUMNS, j % COLUMNS, f"q{j + 1}"), result, j, q_d=q_d)
    r = rows_q
    plot_force(cell(r, 0, "force"), result, force_ref=fd)
    plot_impact_zoom(cell(r, 1, "impact zoom"), result, force_ref=fd)
    plot_joint_error(cell(r, 2, "joint error"), result, q_d=q_d)
    r += 1
    if m:
        for j in range(m):
            plot_sliding_variable(cell(r + j // COLUMNS, j % COLUMNS, f"s{j + 1}"), result, j)
    else:
        plot_sliding_variable(cell(r, slice(None), "s"), result)
    r += rows_s
    if comparison:
        axes = (
            cell(r, 0, "compare force"),
            cell(r + 1, 0, "compare tip"),
            cell(r, 1, "compare force zoom"),
            cell(r + 1, 1, "compare tip zoom"),
        )
        legend_ax = fig.add_subplot(gs[r : r + 2, 2])
        legend_ax.set_label("compare legend")
        plot_comparison(axes, comparison, force_ref=fd, legend_ax=legend_ax)
    title = figure_title(result, controller=controller, mode=mode)
    if comparison:
        title += f"; bottom rows: {len(comparison)} runs compared"
    fig.suptitle(title)
    save_png(fig, path, dpi)
    return fig
