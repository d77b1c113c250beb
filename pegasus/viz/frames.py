"""A result checked and resampled for display (no meshcat, no matplotlib).

`check_result` is the gate of every viewer and figure; `resample` puts a result on the uniform
frame grid of an animation; `default_rest_length` sizes the drawn wall spring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import ParameterError, ResultError

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult

FloatArray = NDArray[np.float64]

#: the install command named by `OptionalDependencyMissing` in pegasus.viz
VIZ_EXTRA = "pip install 'pegasus[viz]'"


def check_result(result: SimulationResult, *, allow_diverged: bool = False) -> None:
    """Raise `ResultError` if ``result`` cannot be shown or plotted.

    Args:
        result: the simulation result.
        allow_diverged: accept a result whose status is "diverged" (it keeps the trajectory
            up to the divergence).

    Raises:
        ResultError: the result has no samples, or it diverged and ``allow_diverged`` is False.
    """
    if result is None or len(getattr(result, "t", ())) == 0:
        raise ResultError(
            "the simulation result is empty (no samples); run pegasus.simulate with a "
            "duration > 0 first"
        )
    if result.status != "ok" and not allow_diverged:
        where = result.info.get("diverged_at_s")
        at = f" at t = {where:.6g} s" if isinstance(where, int | float) else ""
        raise ResultError(
            f"the simulation result diverged{at} (status {result.status!r}); pass "
            "allow_diverged=True to show the trajectory up to the divergence"
        )


@dataclass(frozen=True)
class Frames:
    """A result resampled on a uniform frame grid t_i = t0 + i / rate.

    Attributes:
        t: frame times [s], shape (F,).
        q_urdf: joint positions in Pinocchio's (URDF) coordinates [rad], shape (F, n).
        tip: tip positions [m], shape (F, 3).
        gap: signed gaps [m], shape (F,).
        force: contact force magnitudes [N], shape (F,).
        rate: frame rate [frames/s].
    """

    t: FloatArray
    q_urdf: FloatArray
    tip: FloatArray
    gap: FloatArray
    force: FloatArray
    rate: float


def frame_count(duration: float, frame_rate: float) -> int:
    """Number of frames of a ``duration`` [s] run at ``frame_rate`` [1/s]: floor(d f) + 1."""
    return int(math.floor(duration * frame_rate + 1e-9)) + 1


def resample(result: SimulationResult, frame_rate: float) -> Frames:
    """Linearly interpolate a result on the frame grid t0 + i / frame_rate [s].

    Args:
        result: a non-empty simulation result.
        frame_rate: frames per simulated second (> 0).
    """
    if not (math.isfinite(frame_rate) and frame_rate > 0):
        raise ParameterError(f"frame_rate must be a finite rate > 0 frames/s, got {frame_rate}")
    t = np.asarray(result.t, dtype=float)
    nf = frame_count(float(t[-1] - t[0]), frame_rate)
    tf = t[0] + np.arange(nf) / frame_rate
    tf[-1] = min(tf[-1], t[-1])

    def interp(a: FloatArray) -> FloatArray:
        a2 = np.asarray(a, dtype=float).reshape(len(t), -1)
        return np.column_stack([np.interp(tf, t, a2[:, j]) for j in range(a2.shape[1])])

    q = interp(result.q)
    cm = result.robot.coordinates
    q_urdf = np.array([np.asarray(cm.to_urdf(qi), dtype=float) for qi in q])
    return Frames(
        t=tf,
        q_urdf=q_urdf,
        tip=interp(result.tip_position),
        gap=interp(result.gap)[:, 0],
        force=interp(result.contact_force)[:, 0],
        rate=float(frame_rate),
    )


def default_rest_length(result: SimulationResult) -> float:
    """Spring rest length [m]: max(5 cm, 1.25 x the largest penetration of the run)."""
    g = np.asarray(result.gap, dtype=float)
    g = g[np.isfinite(g)]
    pen = float(max(0.0, -g.min())) if g.size else 0.0
    return max(0.05, 1.25 * pen)
