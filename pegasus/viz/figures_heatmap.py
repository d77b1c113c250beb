"""A metric of a sweep over two fields as a heatmap (``pegasus heatmap``)."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from pegasus.errors import ParameterError
from pegasus.viz._mpl import figure_class, save_png


def _tick(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def plot_heatmap(
    grid: ArrayLike,
    xs: Sequence[Any],
    ys: Sequence[Any],
    *,
    x_label: str,
    y_label: str,
    metric_label: str,
    path: str | Path | None = None,
    dpi: int = 120,
) -> Any:
    """Draw ``grid[i][j]`` (the metric at ys[i], xs[j]) as a heatmap with its values written.

    The figure uses matplotlib's constrained layout, which sizes the margins to the tick,
    axis and colour-bar labels, and the colour bar's label is wrapped to the figure's
    height, so no label is clipped.

    Args:
        grid: metric values, shape (len(ys), len(xs)); NaN cells stay blank.
        xs: the x field's values (columns).
        ys: the y field's values (rows).
        x_label: x axis label.
        y_label: y axis label.
        metric_label: the colour bar's label.
        path: save the figure there as PNG if given.
        dpi: resolution [dots per inch].

    Returns:
        The matplotlib ``Figure``.

    Raises:
        ParameterError: the grid's shape does not match ``ys`` by ``xs``.
        OptionalDependencyMissing: matplotlib is not installed.
    """
    arr = np.asarray(grid, dtype=float)
    if arr.shape != (len(ys), len(xs)):
        raise ParameterError(
            f"heatmap grid has shape {arr.shape}, expected (len(ys), len(xs)) = "
            f"({len(ys)}, {len(xs)})"
        )
    Figure = figure_class()
    height = 1.6 + 0.6 * len(ys)
    fig = Figure(figsize=(2.6 + 0.9 * len(xs), height), dpi=dpi, layout="constrained")
    ax = fig.add_subplot()
    im = ax.imshow(arr, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [_tick(x) for x in xs])
    ax.set_yticks(range(len(ys)), [_tick(y) for y in ys])
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    for (i, j), v in np.ndenumerate(arr):
        if math.isfinite(v):
            light = im.norm(v) > 0.6  # viridis is light at the top: dark text there
            ax.text(j, i, f"{v:.3g}", ha="center", va="center", color="k" if light else "w",
                    fontsize=8)
    cbar = fig.colorbar(im, ax=ax)
    # a vertical label longer than the figure is clipped whatever the layout: wrap it at
    # the characters that fit (about 12 per inch at 10 pt) beside the colour bar
    cbar.set_label(textwrap.fill(metric_label, max(12, int(12 * (height - 0.6)))))
    save_png(fig, path, dpi)
    return fig
