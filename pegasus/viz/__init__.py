"""Visualisation: Meshcat playback and HTML export, and matplotlib figures.

Heavy modules (meshcat, matplotlib) are imported only when a function here is called.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pegasus.simulator import SimulationResult


def show_result(result: SimulationResult, **kwargs: Any) -> Any:
    """Play a simulation result in a live Meshcat viewer (see `pegasus.viz.meshcat_viewer`)."""
    from pegasus.viz.meshcat_viewer import show_result as _show

    return _show(result, **kwargs)
