"""Several runs overlaid: contact force and tip position along the wall normal.

The full runs and a zoom on their impacts side by side; one legend, in its own axes (or
outside the plots), carrying each run's rebound count, so it covers no data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from pegasus.errors import ParameterError
from pegasus.viz._mpl import FloatArray
from pegasus.viz.figures_run import impact_window
from pegasus.viz.frames import check_result

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult


def tip_normal_position(result: SimulationResult) -> FloatArray:
    """Tip position along -n from the wall plane [m]: -gap (> 0 means penetration)."""
    return -np.asarray(result.gap, dtype=float)


def comparison_window(comparison: Mapping[str, SimulationResult]) -> tuple[float, float] | None:
    """Time window [s] holding every run's first cluster of impacts, or None if none hits.

    The union of `pegasus.viz.figures_run.impact_window` over the runs.
    """
    wins = [w for r in comparison.values() if (w := impact_window(r)) is not None]
    if not wins:
        return None
    return min(w[0] for w in wins), max(w[1] for w in wins)


def _label(name: str, res: SimulationResult) -> str:
    from pegasus.metrics import count_rebounds

    rb = count_rebounds(res)
    tag = f"{name} ({rb} rebound{'s' if rb != 1 else ''})"
    return tag + (" [diverged]" if res.status != "ok" else "")


def plot_comparison(
    axes: Sequence[Any],
    comparison: Mapping[str, SimulationResult],
    *,
    force_ref: float | None = None,
    legend_ax: Any = None,
) -> tuple[Any, ...]:
    """Overlay several runs: contact force [N] and tip position into the wall [mm].

    Args:
        axes: two matplotlib Axes (force, tip position over the whole run), or four (those,
            then force and tip position zoomed on the impacts, `comparison_window`).
        comparison: label -> result; each legend entry carries the run's rebound count
            (`pegasus.metrics.count_rebounds`).
        force_ref: desired force [N] drawn dashed on the force axes if given.
        legend_ax: an Axes to hold the legend alone (its frame is hidden); None puts the
            legend outside the right edge of the first axes.

    Returns:
        ``tuple(axes)``.

    Raises:
        ParameterError: ``axes`` does not have 2 or 4 entries, or ``comparison`` is empty.
    """
    axes = tuple(axes)
    if len(axes) not in (2, 4):
        raise ParameterError(f"plot_comparison takes 2 or 4 axes, got {len(axes)}")
    if not comparison:
        raise ParameterError("plot_comparison needs at least one run in comparison")
    win = comparison_window(comparison) if len(axes) == 4 else None
    handles = []
    for i, (name, res) in enumerate(comparison.items()):
        check_result(res, allow_diverged=True)
        tag = _label(name, res)
        x_mm = 1e3 * tip_normal_position(res)
        for k, ax in enumerate(axes):
            y = res.contact_force if k % 2 == 0 else x_mm
            if k >= 2 and win is not None:
                m = (res.t >= win[0]) & (res.t <= win[1])
                (line,) = ax.plot(res.t[m], y[m], color=f"C{i}", lw=1.0, label=tag)
            else:
                (line,) = ax.plot(res.t, y, color=f"C{i}", lw=1.0, label=tag)
            if k == 0:
                handles.append(line)
    for k, ax in enumerate(axes):
        zoom = k >= 2
        if k % 2 == 0:
            if force_ref is not None:
                ref = ax.axhline(force_ref, color="k", ls="--", lw=1.0,
                                 label=f"F_d = {force_ref:g} N")
                if k == 0:
                    handles.append(ref)
            ax.set_ylabel("contact force [N]")
            ax.set_title("force" + (": impacts (zoom)" if zoom else ""), fontsize=9)
        else:
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_ylabel("tip into the wall [mm]")
            ax.set_title("tip normal position, 0 = wall" + (": impacts (zoom)" if zoom else ""),
                         fontsize=9)
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        if zoom:
            if win is None:
                ax.text(0.5, 0.5, "no contact in any run", transform=ax.transAxes,
                        ha="center", va="center", color="0.4")
            else:
                ax.set_xlim(*win)
    labels = [h.get_label() for h in handles]
    if legend_ax is not None:
        legend_ax.axis("off")
        legend_ax.legend(handles, labels, loc="center left", fontsize=8, frameon=False,
                         title="controllers compared")
    else:
        axes[0].legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                       fontsize=8, borderaxespad=0.0)
    return axes
