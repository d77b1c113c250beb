"""Placement of the wall, spring and force markers: pure geometry, no meshcat.

Convention (as in `pegasus.dynamics.contact`): the wall's unit normal n points to the free
side; gap > 0 means separated. Markers are meshcat unit cylinders and cones along their
local y axis, placed by a `MarkerPose` (position, rotation, length).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import ParameterError

FloatArray = NDArray[np.float64]

#: viewer path of every pegasus marker (the robot is under "pinocchio/visuals")
ROOT = "pegasus"
WALL_COLOR = 0x8E24AA  #: purple, distinct from the Pegasus links' blue, orange and green
WALL_OPACITY = 0.55
SPRING_COLOR = 0x00BCD4  #: cyan
ARROW_COLOR = 0xE53935  #: red
TRACE_COLOR = 0x424242  #: dark grey

DEFAULT_FORCE_SCALE = 0.005  # [m/N]
DEFAULT_SPRING_RADIUS = 0.006  # [m]
ARROW_RADIUS = 0.008  # [m]
ARROW_HEAD_LENGTH = 0.03  # [m]
ARROW_HEAD_RADIUS = 0.018  # [m]
_MIN_LENGTH = 1e-6  # [m], a zero scale would make the normal matrix singular in three.js


@dataclass(frozen=True)
class MarkerPose:
    """Placement of a unit marker (meshcat cylinder or cone along its local y axis).

    Attributes:
        position: centre of the marker [m], world, shape (3,).
        rotation: rotation matrix whose column 1 (local y) is the marker's axis, shape (3, 3).
        length: drawn length along the axis [m] (the local y scale of a unit-height marker).
        visible: whether the marker is drawn.
    """

    position: FloatArray
    rotation: FloatArray
    length: float
    visible: bool = True

    @property
    def axis(self) -> FloatArray:
        """Unit direction of the marker (base to end), world, shape (3,)."""
        return np.asarray(self.rotation[:, 1])

    @property
    def quaternion_xyzw(self) -> list[float]:
        """The rotation as a three.js quaternion [x, y, z, w]."""
        return _quat_xyzw(self.rotation)

    def matrix(self, scale_length: bool = True) -> FloatArray:
        """Homogeneous transform T R S [m], shape (4, 4).

        Args:
            scale_length: include the local y scale ``length`` (for unit-height markers);
                False gives the rigid placement only.
        """
        T = np.eye(4)
        sy = max(self.length, _MIN_LENGTH) if scale_length else 1.0
        T[:3, :3] = self.rotation @ np.diag([1.0, sy, 1.0])
        T[:3, 3] = self.position
        return T


def _frame_with_axis(d: ArrayLike, axis: int) -> FloatArray:
    """A rotation matrix whose column ``axis`` is the unit vector ``d``."""
    a = np.asarray(d, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    b = np.cross(helper, a)
    b /= np.linalg.norm(b)
    c = np.cross(a, b)
    # right-handed columns (e_{axis}, e_{axis+1}, e_{axis+2}) = (a, b, c)
    R = np.empty((3, 3))
    R[:, axis] = a
    R[:, (axis + 1) % 3] = b
    R[:, (axis + 2) % 3] = c
    return R


def _quat_xyzw(R: FloatArray) -> list[float]:
    """Unit quaternion [x, y, z, w] of a rotation matrix (Shepperd's method)."""
    m = np.asarray(R, dtype=float)
    tr = float(np.trace(m))
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x = 0.25 * s, (m[2, 1] - m[1, 2]) / s
        y, z = (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        y, z = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        y, z = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        y, z = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return [float(x), float(y), float(z), float(w)]


def marker_poses(
    tip: ArrayLike,
    gap: float,
    force: float,
    normal: ArrayLike,
    *,
    rest_length: float,
    force_scale: float = DEFAULT_FORCE_SCALE,
    head_length: float = ARROW_HEAD_LENGTH,
) -> dict[str, MarkerPose]:
    """Place the spring and the force arrow for one instant (pure function).

    The spring runs from the tip (or, while the tip is away, its projection on the wall
    face) along -n to its anchor, ``rest_length`` behind the face. The arrow is the force
    the wall puts on the arm: it lies behind the wall, beyond the spring's anchor, and
    points along +n with its apex at the anchor, so it pushes the spring toward the tip and
    neither the arm (on the free side) nor the spring covers it, whatever the arm's pose.

    Args:
        tip: tip position [m], world, shape (3,).
        gap: signed tip-wall distance [m] (> 0 separated, < 0 penetrating).
        force: contact force magnitude [N] (>= 0).
        normal: the wall's unit normal toward the free side, shape (3,).
        rest_length: the spring's rest length [m] (> 0).
        force_scale: arrow length per newton [m/N].
        head_length: length of the arrow's cone [m] (shortened to the arrow's length for
            small forces).

    Returns:
        ``{"spring", "arrow_shaft", "arrow_head"}`` -> `MarkerPose`. The spring's axis is -n,
        its length ``rest_length - max(0, -gap)`` (floored at 1 um). The arrow, shaft and
        head together, is ``force_scale * force`` long from its tail to its apex; both are
        hidden when the force is 0.
    """
    p = np.asarray(tip, dtype=float).reshape(3)
    n = np.asarray(normal, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    if not rest_length > 0:
        raise ParameterError(f"spring rest_length must be > 0 m, got {rest_length}")
    pen = max(0.0, -float(gap))
    base = p - max(float(gap), 0.0) * n
    L = max(rest_length - pen, _MIN_LENGTH)
    R_in = _frame_with_axis(-n, 1)
    spring = MarkerPose(base - 0.5 * L * n, R_in, L, True)
    F = max(float(force), 0.0)
    La = force_scale * F
    on = F > 0.0 and La > 0.0
    R_out = _frame_with_axis(n, 1)
    apex = p - float(gap) * n - rest_length * n  # the spring's anchor behind the face
    h = min(head_length, La) if on else head_length
    Ls = max(La - h, _MIN_LENGTH)
    tail = apex - La * n
    shaft = MarkerPose(tail + 0.5 * Ls * n, R_out, Ls, on)
    head = MarkerPose(apex - 0.5 * h * n, R_out, max(h, _MIN_LENGTH), on)
    return {"spring": spring, "arrow_shaft": shaft, "arrow_head": head}


def wall_slab_pose(point_on_plane: ArrayLike, normal: ArrayLike, thickness: float) -> FloatArray:
    """Transform of a box (local z = thickness) lying behind the plane [m], shape (4, 4).

    Args:
        point_on_plane: where the slab's face is centred [m], world, shape (3,).
        normal: the wall's unit normal toward the free side, shape (3,).
        thickness: the slab's thickness [m].
    """
    n = np.asarray(normal, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    T = np.eye(4)
    T[:3, :3] = _frame_with_axis(n, 2)
    T[:3, 3] = np.asarray(point_on_plane, dtype=float).reshape(3) - 0.5 * thickness * n
    return T
