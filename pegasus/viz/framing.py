"""Where the camera looks and where the floor is: pure geometry over the robot's visuals.

Meshcat's orbit controls always turn about the viewer's origin, so pegasus frames a scene by
translating the whole scene (the ``/meshcat`` node) by -target: the camera then orbits the
target, the centre of the box holding the robot over the run, its tip trace and the wall.
The ground grid goes to the floor: the lowest point of the robot's fixed base (or z = 0 if
the base lies above it), so it never cuts through a pedestal.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: meshcat's default perspective camera: vertical field of view [deg]
CAMERA_FOV_DEG = 75.0
#: distance margin over the bounding sphere (1 = the sphere touches the view's edge)
FRAMING_MARGIN = 1.1
#: nearest camera distance [m]
MIN_CAMERA_DISTANCE = 0.3


@dataclass(frozen=True)
class CameraFraming:
    """The camera's target and position [m], world, shape (3,) each.

    Attributes:
        target: the point the camera orbits and looks at.
        position: the camera's position.
        radius: radius of the sphere about ``target`` holding every framed point [m].
    """

    target: FloatArray
    position: FloatArray
    radius: float

    @property
    def offset(self) -> FloatArray:
        """Camera position relative to the target [m], shape (3,)."""
        return np.asarray(self.position - self.target)


def _corners(lo: FloatArray, hi: FloatArray) -> FloatArray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


def _local_boxes(visual_model: Any) -> list[FloatArray | None]:
    """Each geometry's local bounding-box corners [m], shape (8, 3), or None if unknown."""
    out: list[FloatArray | None] = []
    for g in visual_model.geometryObjects:
        try:
            geo = g.geometry
            geo.computeLocalAABB()
            box = geo.aabb_local
            scale = np.asarray(g.meshScale, dtype=float).reshape(3)
            out.append(_corners(np.asarray(box.min_) * scale, np.asarray(box.max_) * scale))
        except Exception:  # noqa: BLE001 - a geometry without a box counts as its origin
            out.append(None)
    return out


def robot_points(model: Any, visual_model: Any, q_urdf: Iterable[ArrayLike]) -> FloatArray:
    """Corners of every visual geometry's bounding box at each configuration [m], world.

    Args:
        model: the Pinocchio model.
        visual_model: its visual ``GeometryModel``.
        q_urdf: configurations in Pinocchio's coordinates [rad], each shape (nq,).

    Returns:
        Points, shape (K, 3).
    """
    import pinocchio as pin

    boxes = _local_boxes(visual_model)
    data, gdata = model.createData(), visual_model.createData()
    pts = []
    for q in q_urdf:
        pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
        pin.updateGeometryPlacements(model, data, visual_model, gdata)
        for k, box in enumerate(boxes):
            M = gdata.oMg[k]
            local = np.zeros((1, 3)) if box is None else box
            pts.append(local @ np.asarray(M.rotation).T + np.asarray(M.translation))
    return np.vstack(pts) if pts else np.zeros((0, 3))


def floor_height(model: Any, visual_model: Any) -> float:
    """The floor's height [m]: min(0, lowest point of the geometry fixed to the world).

    The fixed base's geometry (parent joint 0) does not move, so this is one number for the
    whole run. A robot mounted above z = 0 keeps the floor at 0.
    """
    import pinocchio as pin

    boxes = _local_boxes(visual_model)
    data, gdata = model.createData(), visual_model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    pin.updateGeometryPlacements(model, data, visual_model, gdata)
    low = 0.0
    for k, g in enumerate(visual_model.geometryObjects):
        if g.parentJoint != 0:
            continue
        M = gdata.oMg[k]
        local = np.zeros((1, 3)) if boxes[k] is None else boxes[k]
        z = (local @ np.asarray(M.rotation).T + np.asarray(M.translation))[:, 2]
        low = min(low, float(z.min()))
    return low


def view_direction(normal: ArrayLike | None) -> FloatArray:
    """Unit direction from the target to the camera: oblique, on the wall's free side.

    Mostly sideways to the wall normal n (so the tip-wall gap is seen edge-on), a little
    along n and up.
    """
    n = np.array([-1.0, 0.0, 0.0]) if normal is None else np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    z = np.array([0.0, 0.0, 1.0])
    side = np.cross(z, n)
    if np.linalg.norm(side) < 1e-6:  # a floor or ceiling: look from -y
        side = np.array([0.0, -1.0, 0.0])
    side /= np.linalg.norm(side)
    d = 1.0 * side + 0.55 * n + 0.45 * z
    return np.asarray(d / np.linalg.norm(d))


def frame_camera(
    points: ArrayLike,
    normal: ArrayLike | None,
    *,
    fov_deg: float = CAMERA_FOV_DEG,
    margin: float = FRAMING_MARGIN,
) -> CameraFraming:
    """Aim the camera at the centre of the points' bounding box, far enough to see them all.

    Args:
        points: the points to frame [m], world, shape (K, 3) (non-finite rows ignored).
        normal: the wall's unit normal toward the free side, or None without a wall.
        fov_deg: the camera's vertical field of view [deg] (the narrower one for a
            landscape view).
        margin: distance factor over the bounding sphere.

    Returns:
        The `CameraFraming`: target = box centre, position = target + distance *
        `view_direction`, distance = margin * radius / sin(fov / 2).
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) == 0:
        p = np.zeros((1, 3))
    target = 0.5 * (p.min(axis=0) + p.max(axis=0))
    radius = float(np.max(np.linalg.norm(p - target, axis=1)))
    dist = max(margin * radius / math.sin(math.radians(fov_deg) / 2), MIN_CAMERA_DISTANCE)
    return CameraFraming(target, target + dist * view_direction(normal), radius)
