"""Panels of one run: joints, force, impact zoom, joint error, sliding variable.

Each panel is a function drawing into a matplotlib ``Axes`` and returning it, so notebooks
can lay them out freely; `pegasus.viz.figures.plot_result` composes them for n joints.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from pegasus.viz._mpl import FloatArray, deg, note, resolve_force_ref, resolve_q_d

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult

#: gap [s] between two contact events that starts a new cluster of impacts
CLUSTER_GAP_S = 0.3
#: time shown after the last event of the first cluster [s]
ZOOM_TAIL_S = 0.3
#: floor of the joint-error panel's log axis [deg] (errors below are drawn at it)
ERROR_FLOOR_DEG = 1e-4
#: the joint-error panel draws the largest error in each of this many time bins
ERROR_BINS = 500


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
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{label} [deg]")
    if joint >= n:
        note(ax, f"{label}: the robot has only {n} joints")
        return ax
    ax.plot(result.t, deg(result.q[:, joint]), color="C0", lw=1.2, label=label)
    qd = resolve_q_d(result, q_d)
    if qd is not None:
        ax.axhline(math.degrees(qd[joint]), color="k", ls="--", lw=1.0, label=f"{label},d")
    ax.set_title(f"joint {joint + 1} ({result.robot.joint_names[joint]})", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    return ax


def plot_force(ax: Any, result: SimulationResult, *, force_ref: float | None = None) -> Any:
    """Contact force against time [N], with the desired force F_d dashed if known.

    With a force sensor in the run (``result.info["force_sensor"]``), its reading along the
    wall normal, ``measured_force . n`` at the control samples, is drawn dashed beside the
    true force F.

    Args:
        ax: a matplotlib Axes.
        result: the simulation result.
        force_ref: desired force [N]; default ``result.metadata["force_ref_N"]``.

    Returns:
        ``ax``.
    """
    ax.plot(result.t, result.contact_force, color="C3", lw=1.2, label="F")
    fm = measured_normal_force(result)
    if fm is not None:
        ax.plot(fm[0], fm[1], color="C1", lw=1.0, ls="--", label="F measured")
    fd = resolve_force_ref(result, force_ref)
    if fd is not None:
        ax.axhline(fd, color="k", ls="--", lw=1.0, label=f"F_d = {fd:g} N")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("contact force [N]")
    ax.set_title("contact force", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    return ax


def measured_normal_force(result: SimulationResult) -> tuple[FloatArray, FloatArray] | None:
    """(t, measured_force . n) at the control samples [s, N], or None without a sensor or wall.

    n is the real wall's unit normal (the force the wall exerts is F n, so the reading along
    n is the measured F).
    """
    if not result.info.get("force_sensor") or result.wall is None:
        return None
    fm = np.asarray(result.measured_force, dtype=float)
    if fm.shape != (len(result.t), 3):
        return None
    m = np.asarray(result.is_sample, dtype=bool)
    return np.asarray(result.t)[m], fm[m] @ np.asarray(result.wall.n, dtype=float)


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


def mark_events(ax: Any, result: SimulationResult, lo: float, hi: float) -> None:
    """Onsets as solid green and releases as dashed grey vertical lines in [lo, hi] [s]."""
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
    ax.set_title("impacts (zoom)", fontsize=9)
    win = impact_window(result)
    if win is None:
        note(ax, "no contact in this run")
        return ax
    lo, hi = win
    m = (result.t >= lo) & (result.t <= hi)
    ax.plot(result.t[m], result.contact_force[m], color="C3", lw=1.2, marker=".", ms=2, label="F")
    fd = resolve_force_ref(result, force_ref)
    if fd is not None:
        ax.axhline(fd, color="k", ls="--", lw=1.0, label="F_d")
    mark_events(ax, result, lo, hi)
    ax.set_xlim(lo, hi)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    return ax


def joint_errors_deg(result: SimulationResult, q_d: ArrayLike) -> FloatArray:
    """|q - q_d| per joint [deg], shape (N, n)."""
    qd = np.asarray(q_d, dtype=float).reshape(1, -1)
    return np.abs(deg(np.asarray(result.q, dtype=float) - qd))


def binned_max(t: FloatArray, y: FloatArray, bins: int) -> tuple[FloatArray, FloatArray]:
    """The largest ``y`` per column in each of ``bins`` equal time bins.

    Args:
        t: sample times [s], shape (N,), nondecreasing.
        y: values, shape (N, m).
        bins: number of bins (>= 1).

    Returns:
        (bin edges [s] shape (B + 1,), maxima shape (B, m)) over the B non-empty bins, for a
        ``stairs`` plot; an empty bin repeats the previous one's maximum.
    """
    edges = np.linspace(float(t[0]), float(t[-1]), bins + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, bins - 1)
    out = np.full((bins, y.shape[1]), np.nan)
    np.fmax.at(out, idx, y)
    for b in range(1, bins):
        if np.isnan(out[b, 0]):
            out[b] = out[b - 1]
    return edges, out


def plot_joint_error(ax: Any, result: SimulationResult, *, q_d: ArrayLike | None = None) -> Any:
    """|q_i - q_d,i| of every joint against time [deg], on a log axis, or a note without q_d.

    The log axis shows the approach (tens of degrees) and the steady state (the README's
    0.02-0.2 deg) in one panel. Each line is the largest error in each of `ERROR_BINS`
    time bins (the README's metric is the largest error over the last second), so chattering
    does not fill the panel; errors below `ERROR_FLOOR_DEG` are drawn at the floor.

    Args:
        ax: a matplotlib Axes.
        result: the simulation result.
        q_d: desired joint positions [rad], shape (n,); default ``result.metadata["q_d"]``.

    Returns:
        ``ax``.
    """
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|q - q_d| [deg]")
    ax.set_title("joint errors", fontsize=9)
    qd = resolve_q_d(result, q_d)
    if qd is None:
        note(ax, "no q_d: pass q_d=... [rad]")
        return ax
    err = np.maximum(joint_errors_deg(result, qd), ERROR_FLOOR_DEG)
    edges, peak = binned_max(np.asarray(result.t, dtype=float), err, ERROR_BINS)
    for j in range(err.shape[1]):
        ax.stairs(peak[:, j], edges, baseline=None, color=f"C{j}", lw=0.9, label=f"q{j + 1}")
    ax.set_yscale("log")
    ax.set_ylabel("max |q - q_d| per bin [deg]")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, ncols=2 if err.shape[1] > 3 else 1)
    return ax


def sliding_variable(result: SimulationResult) -> tuple[FloatArray, FloatArray] | None:
    """The telemetry's (t [s], s [rad/s] shape (K, n)), or None if the run recorded no s."""
    tele = result.telemetry or {}
    s = tele.get("s")
    t = tele.get("t")
    if s is None or t is None or np.asarray(s).dtype == object:
        return None
    t1 = np.asarray(t, dtype=float).reshape(-1)
    return t1, np.asarray(s, dtype=float).reshape(len(t1), -1)


def plot_sliding_variable(
    ax: Any, result: SimulationResult, joint: int | None = None
) -> Any:
    """The sliding variable s (telemetry "s") against time [rad/s], or a note if absent.

    Args:
        ax: a matplotlib Axes.
        result: the simulation result.
        joint: draw only s_{joint+1} (0-based); None overlays every component (each on the
            same axis: a large one can hide the others, `plot_result` uses one axes each).

    Returns:
        ``ax``.
    """
    ax.set_xlabel("time [s]")
    name = "s" if joint is None else f"s{joint + 1}"
    ax.set_ylabel(f"{name} [rad/s]")
    ax.set_title("sliding variable" if joint is None else f"sliding variable {name}",
                 fontsize=9)
    ts = sliding_variable(result)
    if ts is None:
        note(ax, "telemetry 's' absent (the controller records no sliding variable)")
        return ax
    t, s2 = ts
    cols = range(s2.shape[1]) if joint is None else [joint]
    for j in cols:
        if j >= s2.shape[1]:
            note(ax, f"{name}: the telemetry has {s2.shape[1]} components")
            return ax
        ax.plot(t, s2[:, j], color=f"C{j}", lw=0.7, label=f"s{j + 1}")
    ax.grid(True, alpha=0.3)
    if joint is None:
        ax.legend(loc="best", fontsize=7)
    return ax
