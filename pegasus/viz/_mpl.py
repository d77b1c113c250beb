"""What the matplotlib figures of pegasus.viz share: the lazy import, the figure class, inputs.

The figure class is matplotlib's ``Figure`` (no pyplot state, Agg when headless) with a
``_repr_png_``, so a figure that ends a Jupyter cell is shown as a PNG whatever the backend.
"""

from __future__ import annotations

import functools
import io
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import OptionalDependencyMissing, ParameterError, ResultError
from pegasus.viz.frames import VIZ_EXTRA

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult

FloatArray = NDArray[np.float64]

DPI = 110  #: default resolution of saved figures [dots per inch]


def figure_class() -> Any:
    """The pegasus figure class (a ``matplotlib.figure.Figure``), or raise if no matplotlib.

    Raises:
        OptionalDependencyMissing: matplotlib is not installed.
    """
    try:
        import matplotlib

        if _headless() and "matplotlib.pyplot" not in sys.modules:
            matplotlib.use("Agg")  # headless: no GUI backend to pick
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise OptionalDependencyMissing(
            f"figures need matplotlib ({exc}); install the visualisation extra: {VIZ_EXTRA}"
        ) from None
    return _png_figure(Figure)


@functools.cache
def _png_figure(base: Any) -> Any:
    class PegasusFigure(base):
        """A matplotlib Figure that IPython and Jupyter display as a PNG."""

        def _repr_png_(self) -> bytes:
            buf = io.BytesIO()
            self.savefig(buf, format="png")
            return buf.getvalue()

    return PegasusFigure


def _headless() -> bool:
    if sys.platform.startswith(("win", "darwin")):
        return False
    return not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def save_png(fig: Any, path: str | Path | None, dpi: int) -> None:
    """Save ``fig`` at ``path`` (parent folders created) if a path is given.

    The format follows the suffix when matplotlib knows it (.svg, .pdf, ...), else PNG.
    """
    if path is None:
        return
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fmt = out.suffix[1:].lower()
    if fmt not in fig.canvas.get_supported_filetypes():
        fmt = "png"
    fig.savefig(out, dpi=dpi, format=fmt)


def deg(x: ArrayLike) -> FloatArray:
    """Radians to degrees, as a float array."""
    return np.degrees(np.asarray(x, dtype=float))


def resolve_q_d(result: SimulationResult, q_d: ArrayLike | None) -> FloatArray | None:
    """The desired joint positions [rad], shape (n,): ``q_d``, else ``metadata["q_d"]``.

    Raises:
        ResultError: the vector's length is not the robot's joint count, or it is not finite.
    """
    val = q_d if q_d is not None else result.metadata.get("q_d")
    if val is None:
        return None
    arr = np.asarray(val, dtype=float).reshape(-1)
    n = result.q.shape[1]
    if arr.shape != (n,):
        raise ResultError(f"q_d has {arr.size} entries; the robot has {n} joints (rad)")
    if not np.all(np.isfinite(arr)):
        raise ResultError(f"q_d must be finite [rad], got {arr.tolist()}")
    return arr


def resolve_force_ref(result: SimulationResult, force_ref: float | None) -> float | None:
    """The desired force F_d [N]: ``force_ref``, else ``metadata["force_ref_N"]``.

    Raises:
        ParameterError: the value is not a finite number.
    """
    val = force_ref if force_ref is not None else result.metadata.get("force_ref_N")
    if val is None:
        return None
    try:
        f = float(val)
    except (TypeError, ValueError):
        raise ParameterError(f"force_ref must be a number [N], got {val!r}") from None
    if not math.isfinite(f):
        raise ParameterError(f"force_ref must be finite [N], got {val!r}")
    return f


def note(ax: Any, text: str) -> None:
    """Write a centred grey note on ``ax`` (a panel without data)."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4",
            wrap=True)
