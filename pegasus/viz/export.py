"""Self-contained HTML export of a `SimulationResult` (opens offline in any browser).

`export_html` writes the Meshcat scene of `pegasus.viz.scene.ResultViewer` with its animation
(animation time = simulated time), a legend overlay and a JSON metadata block;
`read_export_metadata` and `decode_scene_commands` read them back (for tests and tools).
"""

from __future__ import annotations

import base64
import json
import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pegasus.errors import ParameterError, ResultError
from pegasus.viz.frames import check_result
from pegasus.viz.scene import ResultViewer

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())


def export_html(
    result: SimulationResult,
    path: str | Path,
    *,
    frame_rate: float = 30.0,
    max_bytes: float = 15e6,
    allow_diverged: bool = False,
    **options: Any,
) -> Path:
    """Write a self-contained HTML animation of ``result`` (opens offline in any browser).

    Animation time equals simulated time: frames are the result resampled at ``frame_rate``
    and the clip's fps is that rate. If the file would exceed ``max_bytes``, the frame rate is
    lowered until it fits (logged as a warning).

    Args:
        result: the simulation result.
        path: the HTML file to write (parent folders are created).
        frame_rate: frames per simulated second.
        max_bytes: largest file size [bytes].
        allow_diverged: accept a diverged result.
        **options: forwarded to `ResultViewer` (force_scale, spring_rest_length, wall_size,
            wall_thickness).

    Returns:
        The path written.

    Raises:
        ResultError: the result is empty, or diverged without ``allow_diverged``.
        ParameterError: even a two-frame animation exceeds ``max_bytes``.
        OptionalDependencyMissing: meshcat is not installed.
    """
    check_result(result, allow_diverged=allow_diverged)
    if not (math.isfinite(frame_rate) and frame_rate > 0):
        raise ParameterError(f"frame_rate must be a finite rate > 0 frames/s, got {frame_rate}")
    out = Path(path)
    rv = ResultViewer(result, allow_diverged=allow_diverged, **options)
    try:
        rate = float(frame_rate)
        html, fr = rv.html(rate)
        size = len(html.encode("utf-8"))
        tries = 0
        while size > max_bytes:
            tries += 1
            if len(fr.t) <= 2 or tries > 8:
                raise ParameterError(
                    f"the HTML animation is {size / 1e6:.2f} MB with {len(fr.t)} frames, over "
                    f"max_bytes = {max_bytes / 1e6:.2f} MB; raise max_bytes or use a robot "
                    "with lighter meshes"
                )
            rate = rate * max(0.05, 0.9 * max_bytes / size)
            rate = max(rate, 1.0 / max(result.duration, 1e-9))
            html, fr = rv.html(rate)
            size = len(html.encode("utf-8"))
        if rate != frame_rate:
            logger.warning(
                "HTML animation decimated to %.3g frames/s (%d frames) to stay under %.3g MB",
                rate,
                len(fr.t),
                max_bytes / 1e6,
            )
    finally:
        rv.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(html, encoding="utf-8")
    return out


def read_export_metadata(path: str | Path) -> dict[str, Any]:
    """The JSON metadata `export_html` embeds (frames, frame rate, geometry names, ...)."""
    text = Path(path).read_text(encoding="utf-8")
    start = text.find('id="pegasus-animation">')
    if start < 0:
        raise ResultError(f"{str(path)!r} is not an HTML file written by pegasus.viz.export_html")
    start = text.index(">", start) + 1
    end = text.index("</script>", start)
    return dict(json.loads(text[start:end].replace("<\\/", "</")))


def decode_scene_commands(path: str | Path) -> list[dict[str, Any]]:
    """Decode the Meshcat commands embedded in an exported HTML file (for tests and tools).

    Returns:
        Every embedded command (``set_object``, ``set_transform``, ``set_property``,
        ``set_animation``) as a dict, in file order.
    """
    import re

    import umsgpack

    text = Path(path).read_text(encoding="utf-8")
    out = []
    for m in re.finditer(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", text):
        out.append(umsgpack.unpackb(base64.b64decode(m.group(1))))
    return out
