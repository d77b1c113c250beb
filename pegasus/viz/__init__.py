"""Visualisation: Meshcat playback and HTML export, and matplotlib figures.

Heavy modules (meshcat, matplotlib) are imported only when a function here is called.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult


def show_result(result: SimulationResult, **kwargs: Any) -> Any:
    """Play a simulation result in a live Meshcat viewer (see `pegasus.viz.meshcat_viewer`)."""
    from pegasus.viz.meshcat_viewer import show_result as _show

    return _show(result, **kwargs)


def export_html(result: SimulationResult, path: Any, **kwargs: Any) -> Any:
    """Write a self-contained HTML animation (see `pegasus.viz.meshcat_viewer.export_html`)."""
    from pegasus.viz.meshcat_viewer import export_html as _export

    return _export(result, path, **kwargs)


def plot_result(result: SimulationResult, path: Any = None, **kwargs: Any) -> Any:
    """Compose the result's matplotlib figure (see `pegasus.viz.figures.plot_result`)."""
    from pegasus.viz.figures import plot_result as _plot

    return _plot(result, path, **kwargs)
