"""Matplotlib figures of a `SimulationResult`: the paper's Fig. 3 and Fig. 4 and more.

`plot_result` composes every panel in one figure; each panel is also a function taking a
matplotlib ``Axes`` so notebooks can lay them out freely:

* `plot_joint` — one joint angle against time [deg] with its set point (Fig. 3: q1, q2;
  Fig. 4: q3);
* `plot_force` — the contact force [N] with the desired force F_d (Fig. 4);
* `plot_impact_zoom` — the force around the first cluster of impacts, onsets and releases
  marked by vertical lines;
* `plot_sliding_variable` — the controller's sliding variable s (telemetry "s");
* `plot_comparison` — several controllers overlaid: force and tip position along the wall
  normal, with their rebound counts in the legend.

Figures are built with ``matplotlib.figure.Figure`` (no pyplot state, Agg rendering), so they
work headless. matplotlib is imported only when a function here runs.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import OptionalDependencyMissing, ResultError
from pegasus.viz.meshcat_viewer import VIZ_EXTRA, check_result

if TYPE_CHECKING:
    from pegasus.simulator import SimulationResult

FloatArray = NDArray[np.float64]

#: gap [s] between two contact events that starts a new cluster of impacts
CLUSTER_GAP_S = 0.3
#: time shown after the last event of the first cluster [s]
ZOOM_TAIL_S = 0.3
DPI = 110


def _require_matplotlib() -> Any:
    """Import matplotlib's Figure class, or raise `OptionalDependencyMissing`."""
    try:
        import matplotlib

        if _headless() and "matplotlib.pyplot" not in sys.modules:
            matplotlib.use("Agg")  # headless: no GUI backend to pick
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise OptionalDependencyMissing(
            f"figures need matplotlib ({exc}); install the visualisation extra: {VIZ_EXTRA}"
        ) from None
    return Figure


def _headless() -> bool:
    if sys.platform.startswith(("win", "darwin")):
        return False
    return not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _deg(x: ArrayLike) -> FloatArray:
    return np.degrees(np.asarray(x, dtype=float))


def _q_d(result: SimulationResult, q_d: ArrayLike | None) -> FloatArray | None:
    val = q_d if q_d is not None else result.metadata.get("q_d")
    if val is None:
        return None
    arr = np.asarray(val, dtype=float).reshape(-1)
    if arr.shape != (result.q.shape[1],):
        raise ResultError(
            f"q_d has {arr.size} entries; the robot has {result.q.shape[1]} joints (rad)"
        )
    return arr


def _force_ref(result: SimulationResult, force_ref: float | None) -> float | None:
    val = force_ref if force_ref is not None else result.metadata.get("force_ref_N")
    return None if val is None else float(val)


def _note(ax: Any, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")


# --------------------------------------------------------------------------- panels
def plot_joint(
    ax: Any, result: SimulationResult, joint: int, *, q_d: ArrayLike | None = None
) -> Any:
    """Joint angle ``joint`` (0-based) against time [deg], with q_d dashed if known.

    Args:
        ax: a matplotlib Axes.
        result: the simulation result.
        joint: joint index (0 is the paper's q1).
        q_d: desired joint positions [rad], shape (n,); default ``result.metadata["q_d"]``.

    Returns:
        ``ax``.
    """
    n = result.q.shape[1]
    label = f"q{joint + 1}"
    if joint >= n:
        _note(ax, f"{label}: the robot has only {n} joints")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{label} [deg]")
        return ax
    ax.plot(result.t, _deg(result.q[:, joint]), color="C0", lw=1.2, label=label)
    qd = _q_d(result, q_d)
    if qd is not None:
        ax.axhline(math.degrees(qd[joint]), color="k", ls="--", lw=1.0, label=f"{label},d")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{label} [deg]")
    ax.set_title(f"joint {joint + 1} ({result.robot.joint_names[joint]})", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_force(ax: Any, result: SimulationResult, *, force_ref: float | None = None) -> Any:
    """Contact force against time [N], with the desired force F_d dashed if known.

    Args:
        ax: a matplotlib Axes.
        result: the simulation result.
        force_ref: desired force [N]; default ``result.metadata["force_ref_N"]``.

    Returns:
        ``ax``.
    """
    ax.plot(result.t, result.contact_force, color="C3", lw=1.2, label="F")
    fd = _force_ref(result, force_ref)
    if fd is not None:
        ax.axhline(fd, color="k", ls="--", lw=1.0, label=f"F_d = {fd:g} N")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("contact force [N]")
    ax.set_title("contact force", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def impact_window(
    result: SimulationResult,
    *,
    cluster_gap: float = CLUSTER_GAP_S,
    tail: float = ZOOM_TAIL_S,
) -> tuple[float, float] | None:
    """Time window [s] of the first cluster of impacts, or None without contact.

    The cluster starts at the first onset and takes every following event less than
    ``cluster_gap`` [s] after the previous one; the window ends ``tail`` [s] after its last
    event (clipped to the run).
    """
    events = [e for e in result.events if math.isfinite(e.time)]
    onsets = [i for i, e in enumerate(events) if e.kind == "onset"]
    if not onsets:
        return None
    first = onsets[0]
    last_t = events[first].time
    for e in events[first + 1 :]:
        if e.time - last_t > cluster_gap:
            break
        last_t = e.time
    t0 = events[first].time
    lead = 0.1 * (last_t - t0 + tail)
    lo = max(float(result.t[0]), t0 - lead)
    hi = min(float(result.t[-1]), last_t + tail)
    return lo, max(hi, lo + 1e-6)


def plot_impact_zoom(ax: Any, result: SimulationResult, *, force_ref: float | None = None) -> Any:
    """Contact force [N] around the first cluster of impacts, events marked.

    Onsets are solid green vertical lines, releases dashed grey ones.

    Args:
        ax: a matplotlib Axes.
        result: the simulation result.
        force_ref: desired force [N]; default ``result.metadata["force_ref_N"]``.

    Returns:
        ``ax``.
    """
    ax.set_xlabel("time [s]")
    ax.set_ylabel("contact force [N]")
    ax.set_title("impacts (zoom)", fontsize=10)
    win = impact_window(result)
    if win is None:
        _note(ax, "no contact in this run")
        return ax
    lo, hi = win
    m = (result.t >= lo) & (result.t <= hi)
    ax.plot(result.t[m], result.contact_force[m], color="C3", lw=1.2, marker=".", ms=2, label="F")
    fd = _force_ref(result, force_ref)
    if fd is not None:
        ax.axhline(fd, color="k", ls="--", lw=1.0, label="F_d")
    shown = {"onset": False, "release": False}
    for e in result.events:
        if lo <= e.time <= hi:
            onset = e.kind == "onset"
            ax.axvline(
                e.time,
                color="C2" if onset else "0.5",
                ls="-" if onset else "--",
                lw=0.8,
                label=None if shown[e.kind] else e.kind,
            )
            shown[e.kind] = True
    ax.set_xlim(lo, hi)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_sliding_variable(ax: Any, result: SimulationResult) -> Any:
    """The sliding variable s per joint against time (telemetry "s"), or a note if absent.

    Args:
        ax: a matplotlib Axes.
        result: the simulation result.

    Returns:
        ``ax``.
    """
    ax.set_xlabel("time [s]")
    ax.set_ylabel("sliding variable s [rad/s]")
    ax.set_title("sliding variable", fontsize=10)
    tele = result.telemetry or {}
    s = tele.get("s")
    t = tele.get("t")
    if s is None or t is None or np.asarray(s).dtype == object:
        _note(ax, "telemetry 's' absent (the controller records no sliding variable)")
        return ax
    s2 = np.asarray(s, dtype=float).reshape(len(t), -1)
    for j in range(s2.shape[1]):
        ax.plot(t, s2[:, j], lw=1.0, label=f"s{j + 1}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def tip_normal_position(result: SimulationResult) -> FloatArray:
    """Tip position along -n from the wall plane [m]: -gap (> 0 means penetration)."""
    return -np.asarray(result.gap, dtype=float)


def plot_comparison(
    axes: tuple[Any, Any],
    comparison: Mapping[str, SimulationResult],
    *,
    force_ref: float | None = None,
) -> tuple[Any, Any]:
    """Overlay several runs: contact force [N] and tip position into the wall [mm].

    Args:
        axes: two matplotlib Axes (force, tip position).
        comparison: label -> result; each legend entry carries the run's rebound count
            (`pegasus.metrics.count_rebounds`).
        force_ref: desired force [N] drawn dashed on the force axes if given.

    Returns:
        ``axes``.
    """
    from pegasus.metrics import count_rebounds

    ax_f, ax_x = axes
    for i, (label, res) in enumerate(comparison.items()):
        check_result(res, allow_diverged=True)
        rb = count_rebounds(res)
        tag = f"{label} ({rb} rebound{'s' if rb != 1 else ''})"
        if res.status != "ok":
            tag += " [diverged]"
        ax_f.plot(res.t, res.contact_force, color=f"C{i}", lw=1.0, label=tag)
        ax_x.plot(res.t, 1e3 * tip_normal_position(res), color=f"C{i}", lw=1.0, label=tag)
    if force_ref is not None:
        ax_f.axhline(force_ref, color="k", ls="--", lw=1.0, label=f"F_d = {force_ref:g} N")
    ax_x.axhline(0.0, color="k", lw=0.8)
    ax_f.set_xlabel("time [s]")
    ax_f.set_ylabel("contact force [N]")
    ax_f.set_title("controllers compared: force", fontsize=10)
    ax_x.set_xlabel("time [s]")
    ax_x.set_ylabel("tip into the wall -n.(p - p_W) [mm]")
    ax_x.set_title("controllers compared: tip normal position (0 = wall)", fontsize=10)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    return ax_f, ax_x


# --------------------------------------------------------------------------- composite
def plot_result(
    result: SimulationResult,
    path: str | Path | None = None,
    *,
    q_d: ArrayLike | None = None,
    force_ref: float | None = None,
    comparison: Mapping[str, SimulationResult] | None = None,
    allow_diverged: bool = False,
    dpi: int = DPI,
) -> Any:
    """Compose the result's figure: Fig. 3, Fig. 4, the impact zoom, s, and a comparison.

    Layout (rows of two axes): q1, q2 [deg] (Fig. 3); q3 [deg], contact force [N] (Fig. 4);
    impact zoom, sliding variable s; and, with ``comparison``, force and tip position of
    every run overlaid. So 6 axes, or 8 with a comparison.

    Args:
        result: the simulation result.
        path: save the figure there as PNG (``dpi``) if given.
        q_d: desired joint positions [rad], shape (n,); default ``result.metadata["q_d"]``.
        force_ref: desired force [N]; default ``result.metadata["force_ref_N"]``.
        comparison: label -> result of other controllers to overlay.
        allow_diverged: accept a diverged result.
        dpi: resolution of the saved PNG [dots per inch].

    Returns:
        The matplotlib ``Figure``.

    Raises:
        ResultError: the result is empty, or diverged without ``allow_diverged``.
        OptionalDependencyMissing: matplotlib is not installed.
    """
    check_result(result, allow_diverged=allow_diverged)
    Figure = _require_matplotlib()
    rows = 4 if comparison else 3
    fig = Figure(figsize=(12.0, 3.1 * rows + 0.6), dpi=dpi, layout="constrained")
    axs = fig.subplots(rows, 2, squeeze=False)
    plot_joint(axs[0][0], result, 0, q_d=q_d)
    plot_joint(axs[0][1], result, 1, q_d=q_d)
    plot_joint(axs[1][0], result, 2, q_d=q_d)
    plot_force(axs[1][1], result, force_ref=force_ref)
    plot_impact_zoom(axs[2][0], result, force_ref=force_ref)
    plot_sliding_variable(axs[2][1], result)
    if comparison:
        plot_comparison((axs[3][0], axs[3][1]), comparison, force_ref=_force_ref(result, force_ref))
    status = "" if result.status == "ok" else f" [{result.status}]"
    fig.suptitle(
        f"{result.robot.name}: {result.duration:g} s, {len(result.onsets)} contact"
        f"{'s' if len(result.onsets) != 1 else ''}{status}"
    )
    if path is not None:
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=dpi, format="png")
    return fig
