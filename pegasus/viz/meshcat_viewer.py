"""Meshcat playback of a `SimulationResult`, live or as a self-contained HTML file.

`show_result` plays a result in a live viewer (real time or slowed down) and, from a script,
waits for Enter so the viewer's URL can be opened; `export_html` writes an HTML file that
replays it offline with animation time equal to simulated time.

The pieces live in modules by concept, re-exported here: `pegasus.viz.markers` (placement of
the wall, spring and force arrow: pure geometry), `pegasus.viz.framing` (camera and floor),
`pegasus.viz.frames` (checks and resampling), `pegasus.viz.scene` (the `ResultViewer` scene)
and `pegasus.viz.export` (HTML). Only `pegasus.viz` imports meshcat and
``pinocchio.visualize``, when a function runs, never at ``import pegasus`` time.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

from pegasus.viz.export import decode_scene_commands, export_html, read_export_metadata
from pegasus.viz.frames import (
    VIZ_EXTRA,
    Frames,
    check_result,
    default_rest_length,
    frame_count,
    resample,
)
from pegasus.viz.framing import CameraFraming, floor_height, frame_camera, robot_points
from pegasus.viz.markers import (
    ARROW_HEAD_LENGTH,
    DEFAULT_FORCE_SCALE,
    ROOT,
    MarkerPose,
    marker_poses,
    wall_slab_pose,
)
from pegasus.viz.scene import ResultViewer, close_viewer, legend_html

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult

__all__ = [
    "ARROW_HEAD_LENGTH",
    "DEFAULT_FORCE_SCALE",
    "ROOT",
    "VIZ_EXTRA",
    "CameraFraming",
    "Frames",
    "MarkerPose",
    "ResultViewer",
    "check_result",
    "close_viewer",
    "decode_scene_commands",
    "default_rest_length",
    "export_html",
    "floor_height",
    "frame_camera",
    "frame_count",
    "in_interactive_shell",
    "legend_html",
    "marker_poses",
    "read_export_metadata",
    "resample",
    "robot_points",
    "show_result",
    "wall_slab_pose",
]


def in_interactive_shell() -> bool:
    """Whether the code runs in IPython or Jupyter (an interactive shell keeps the viewer)."""
    ipython = sys.modules.get("IPython")
    get = getattr(ipython, "get_ipython", None)
    return bool(get is not None and get() is not None)


def show_result(
    result: SimulationResult,
    *,
    speed: float = 1.0,
    viewer: Any = None,
    open: bool = False,
    frame_rate: float = 30.0,
    wait: bool | None = None,
    allow_diverged: bool = False,
    **options: Any,
) -> Any:
    """Play ``result`` in a live Meshcat viewer, in real time or slowed down.

    From a script (``wait`` True) the call prints the viewer's URL and waits for Enter
    before playing, so there is time to open it, and again after playing, so the script
    does not end (and take the viewer with it) at once; with no terminal on stdin it does
    not wait. In Jupyter or IPython (``wait`` False) it plays at once: end the cell with
    ``viz.viewer.jupyter_cell()`` to see the viewer (run ``show_result`` again to replay).

    Args:
        result: the simulation result.
        speed: simulated seconds per wall-clock second (1 real time, < 1 slower).
        viewer: an existing ``meshcat.Visualizer``; None starts a Meshcat server (its URL is
            printed; stop it with `close_viewer`).
        open: open the viewer in a web browser before playing.
        frame_rate: frames per simulated second.
        wait: wait for Enter before and after playing; None: True from a script, False in
            IPython or Jupyter (`in_interactive_shell`).
        allow_diverged: accept a diverged result.
        **options: forwarded to `ResultViewer` (force_scale, spring_rest_length, wall_size,
            wall_thickness).

    Returns:
        The ``pinocchio.visualize.MeshcatVisualizer`` (the `ResultViewer` is its attribute
        ``pegasus_viewer``).

    Raises:
        ResultError: the result is empty, or diverged without ``allow_diverged``.
        OptionalDependencyMissing: meshcat is not installed.
    """
    check_result(result, allow_diverged=allow_diverged)
    rv = ResultViewer(result, viewer=viewer, allow_diverged=allow_diverged, **options)
    if viewer is None:
        print(f"pegasus: Meshcat viewer at {rv.viewer.url()}")
    if wait is None:
        wait = not in_interactive_shell()
    for colour, text in rv.legend():
        print(f"pegasus:   #{colour:06x} {text}")
    if open:
        rv.viewer.open()
    waiting = bool(wait) and _wait_for_enter(
        f"pegasus: open {rv.viewer.url()} in a browser, then press Enter to play "
        f"({result.duration:g} s at {speed:g}x)"
    )
    rv.play(speed=speed, frame_rate=frame_rate)
    if waiting:
        _wait_for_enter("pegasus: played; press Enter to continue (the viewer closes when "
                        "the script ends)")
    rv.viz.pegasus_viewer = rv
    return rv.viz


def _wait_for_enter(prompt: str) -> bool:
    """Print ``prompt`` and read a line; False (no wait) without an interactive stdin."""
    try:
        input(prompt + " ")
    except (EOFError, OSError, KeyboardInterrupt):
        print()
        return False
    return True
