"""Meshcat playback and self-contained HTML export of a `SimulationResult`.

The scene is the robot (Pinocchio's ``MeshcatVisualizer`` over the robot's visual geometry,
URDF material colours kept), plus, when the run has a wall:

* the wall: a translucent purple slab ``wall_size`` square and ``wall_thickness`` thick, lying
  on the non-free side of the plane so its face is the plane, centred at the tip's closest
  approach projected on the plane;
* the wall's spring: a cyan cylinder along -n whose free end follows the tip. While the tip
  penetrates by d = -gap > 0 the spring starts at the tip and has length ``rest - d``; while the
  tip is away it sits on the wall face under the tip with its rest length. Its far end is thus
  fixed at depth ``rest`` behind the face and the drawn compression is the model's;
* the contact force: a red arrow (cylinder + cone) from the tip along +n, of length
  ``force_scale * F`` [m], hidden when F = 0;
* the tip's trace: a line through every recorded tip position.

`show_result` plays a result live (real time or slowed down); `export_html` writes an HTML file
that replays it offline with animation time equal to simulated time. `marker_poses` is the
pure function that places the spring and the arrow (tested on its own).

This is the only module of pegasus that imports meshcat or ``pinocchio.visualize``; both are
imported when a function here runs, never at ``import pegasus`` time.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import OptionalDependencyMissing, ParameterError, ResultError

if TYPE_CHECKING:
    from pegasus.simulator import SimulationResult

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())

VIZ_EXTRA = "pip install 'pegasus[viz]'"

#: viewer path of every pegasus marker (the robot is under "pinocchio/visuals")
ROOT = "pegasus"
WALL_COLOR = 0x8E24AA  #: purple, distinct from the Pegasus links' blue, orange and green
WALL_OPACITY = 0.55
SPRING_COLOR = 0x00BCD4  #: cyan
ARROW_COLOR = 0xE53935  #: red
TRACE_COLOR = 0x424242  #: dark grey

DEFAULT_FORCE_SCALE = 0.005  # [m/N]
DEFAULT_SPRING_RADIUS = 0.006  # [m]
ARROW_RADIUS = 0.004  # [m]
ARROW_HEAD_LENGTH = 0.02  # [m]
ARROW_HEAD_RADIUS = 0.010  # [m]
_MIN_LENGTH = 1e-6  # [m], a zero scale would make the normal matrix singular in three.js


def _require_meshcat() -> tuple[Any, Any]:
    """Import meshcat and pinocchio.visualize, or raise `OptionalDependencyMissing`."""
    try:
        import meshcat
        import meshcat.animation  # noqa: F401 - used through the package
        import meshcat.geometry  # noqa: F401
        import pinocchio.visualize as pinviz
    except ImportError as exc:
        raise OptionalDependencyMissing(
            f"the Meshcat viewer needs meshcat and pinocchio.visualize ({exc}); install the "
            f"visualisation extra: {VIZ_EXTRA}"
        ) from None
    return meshcat, pinviz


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


# --------------------------------------------------------------------------- pure geometry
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

    Args:
        tip: tip position [m], world, shape (3,).
        gap: signed tip-wall distance [m] (> 0 separated, < 0 penetrating).
        force: contact force magnitude [N] (>= 0).
        normal: the wall's unit normal toward the free side, shape (3,).
        rest_length: the spring's rest length [m] (> 0).
        force_scale: arrow length per newton [m/N].
        head_length: length of the arrow's cone [m].

    Returns:
        ``{"spring", "arrow_shaft", "arrow_head"}`` -> `MarkerPose`. The spring's axis is -n,
        its length ``rest_length - max(0, -gap)`` (floored at 1 um) and its base the tip when
        penetrating, else the tip's projection on the wall. The shaft starts at the tip, points
        along +n and is ``force_scale * force`` long; shaft and head are hidden when the force
        is 0.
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
    shaft = MarkerPose(p + 0.5 * La * n, R_out, max(La, _MIN_LENGTH), on)
    head = MarkerPose(p + (La + 0.5 * head_length) * n, R_out, head_length, on)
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


# --------------------------------------------------------------------------- frames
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


# --------------------------------------------------------------------------- the viewer
class ResultViewer:
    """A Meshcat scene for one result: the robot, the wall, the spring, the force, the trace.

    Args:
        result: the simulation result.
        viewer: an existing ``meshcat.Visualizer`` to draw into; None starts a new Meshcat
            server (a subprocess, see `close`).
        force_scale: force arrow length per newton [m/N].
        spring_rest_length: the drawn spring's rest length [m]; None: `default_rest_length`.
        wall_size: side of the square wall slab [m].
        wall_thickness: thickness of the slab [m].
        allow_diverged: accept a diverged result.

    Attributes:
        viz: the ``pinocchio.visualize.MeshcatVisualizer``; ``viz.viewer`` is the meshcat
            Visualizer (``viz.viewer.jupyter_cell()`` shows it in a notebook).
    """

    def __init__(
        self,
        result: SimulationResult,
        *,
        viewer: Any = None,
        force_scale: float = DEFAULT_FORCE_SCALE,
        spring_rest_length: float | None = None,
        wall_size: float = 0.4,
        wall_thickness: float = 0.004,
        allow_diverged: bool = False,
    ) -> None:
        check_result(result, allow_diverged=allow_diverged)
        meshcat, pinviz = _require_meshcat()
        import pinocchio as pin

        for name, val in (
            ("force_scale", force_scale),
            ("wall_size", wall_size),
            ("wall_thickness", wall_thickness),
        ):
            if not (math.isfinite(val) and val > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {val}")
        self.result = result
        self.force_scale = float(force_scale)
        self.rest_length = (
            default_rest_length(result) if spring_rest_length is None else float(spring_rest_length)
        )
        if not self.rest_length > 0:
            raise ParameterError(f"spring_rest_length must be > 0 m, got {spring_rest_length}")
        self.wall_size = float(wall_size)
        self.wall_thickness = float(wall_thickness)
        robot = result.robot
        visual = robot.visual_model
        if visual is None:
            if robot.urdf_path is None:
                raise ResultError(
                    "the robot has neither a visual model nor a URDF path; build it with "
                    "RobotModel.from_urdf or from_example_robot_data"
                )
            visual = pin.buildGeomFromUrdf(
                robot.model,
                robot.urdf_path,
                pin.GeometryType.VISUAL,
                package_dirs=list(robot.package_dirs),
            )
        self.visual_model = visual
        self.geometry_names = [g.name for g in visual.geometryObjects]
        self._owns_server = viewer is None
        # the collision model stays out: only the visuals are drawn
        self.viz = pinviz.MeshcatVisualizer(robot.model, None, visual)
        with contextlib.redirect_stdout(io.StringIO()):
            self.viz.initViewer(viewer=viewer, open=False)
        self.viz.loadViewerModel(rootNodeName="pinocchio")
        self.viz.setBackgroundColor("gray")
        self._meshcat = meshcat
        self._build_scene()
        self.set_camera()
        self.display_row(0)

    # ------------------------------------------------------------------ scene
    @property
    def viewer(self) -> Any:
        """The meshcat Visualizer the scene is drawn into."""
        return self.viz.viewer

    def _build_scene(self) -> None:
        g = self._meshcat.geometry
        vis = self.viewer
        res = self.result
        tip = np.asarray(res.tip_position, dtype=float)
        finite = np.all(np.isfinite(tip), axis=1)
        pts = tip[finite]
        if len(pts) > 4000:  # a line of 4000 points is plenty for a trace
            pts = pts[np.linspace(0, len(pts) - 1, 4000).astype(int)]
        if len(pts) >= 2:
            vis[f"{ROOT}/trace"].set_object(
                g.Line(
                    g.PointsGeometry(np.ascontiguousarray(pts.T, dtype=np.float32)),
                    g.LineBasicMaterial(color=TRACE_COLOR, linewidth=2),
                )
            )
        wall = res.wall
        if wall is None:
            return
        gaps = np.where(np.isfinite(res.gap), res.gap, np.inf)
        k = int(np.argmin(gaps))
        closest = tip[k] - float(res.gap[k]) * wall.n if np.isfinite(res.gap[k]) else wall.p
        self.wall_center = np.asarray(closest, dtype=float)
        vis[f"{ROOT}/wall"].set_object(
            g.Box([self.wall_size, self.wall_size, self.wall_thickness]),
            g.MeshPhongMaterial(color=WALL_COLOR, opacity=WALL_OPACITY, transparent=True),
        )
        vis[f"{ROOT}/wall"].set_transform(
            wall_slab_pose(self.wall_center, wall.n, self.wall_thickness)
        )
        vis[f"{ROOT}/spring"].set_object(
            g.Cylinder(1.0, DEFAULT_SPRING_RADIUS),
            g.MeshPhongMaterial(color=SPRING_COLOR),
        )
        vis[f"{ROOT}/force/shaft"].set_object(
            g.Cylinder(1.0, ARROW_RADIUS), g.MeshPhongMaterial(color=ARROW_COLOR)
        )
        vis[f"{ROOT}/force/head"].set_object(
            g.Cylinder(1.0, radiusTop=0.0, radiusBottom=ARROW_HEAD_RADIUS),
            g.MeshPhongMaterial(color=ARROW_COLOR),
        )

    def scene_points(self) -> FloatArray:
        """Points the camera must see [m]: robot base, tip trace and the wall's corners."""
        tip = np.asarray(self.result.tip_position, dtype=float)
        pts = [np.zeros((1, 3)), tip[np.all(np.isfinite(tip), axis=1)]]
        wall = self.result.wall
        if wall is not None:
            T = wall_slab_pose(self.wall_center, wall.n, self.wall_thickness)
            h = 0.5 * self.wall_size
            corners = np.array([[sx * h, sy * h, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
            pts.append(corners @ T[:3, :3].T + T[:3, 3])
        return np.vstack(pts)

    def set_camera(self, position: ArrayLike | None = None) -> FloatArray:
        """Point the default camera at the world origin from ``position`` [m], world.

        Meshcat 0.3's orbit controls always target the world origin, so only the camera
        position is set. By default it is chosen obliquely, on the free side of the wall,
        far enough to see `scene_points`.

        Returns:
            The camera position [m], world, shape (3,).
        """
        if position is None:
            pts = self.scene_points()
            radius = float(np.max(np.linalg.norm(pts, axis=1)))
            wall = self.result.wall
            n = wall.n if wall is not None else np.array([-1.0, 0.0, 0.0])
            z = np.array([0.0, 0.0, 1.0])
            side = np.cross(z, n)
            if np.linalg.norm(side) < 1e-6:
                side = np.array([0.0, -1.0, 0.0])
            side /= np.linalg.norm(side)
            d = 1.0 * side + 0.55 * n + 0.45 * z
            d /= np.linalg.norm(d)
            cam = max(1.7 * radius, 0.6) * d
        else:
            cam = np.asarray(position, dtype=float).reshape(3)
        # the camera lives under /Cameras/default/rotated (a +90 deg turn about x):
        # three.js local = (x, z, -y) of the world
        self.viewer["/Cameras/default"].set_transform(np.eye(4))
        self.viewer["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(cam[0]), float(cam[2]), float(-cam[1])]
        )
        return np.asarray(cam)

    # ------------------------------------------------------------------ drawing
    def _apply(self, node: Any, pose: MarkerPose, animated: bool) -> None:
        if animated:
            node.set_transform(pose.matrix(scale_length=False))
            node.set_property("scale", "vector3", [1.0, max(pose.length, _MIN_LENGTH), 1.0])
            node.set_property("visible", "boolean", bool(pose.visible))
        else:
            node.set_transform(pose.matrix(scale_length=True))
            node.set_property("visible", bool(pose.visible))

    def draw(
        self, q_urdf: FloatArray, tip: FloatArray, gap: float, force: float, *, target: Any = None
    ) -> None:
        """Draw one instant: robot at ``q_urdf`` [rad] and the spring/force markers.

        Args:
            q_urdf: joint positions in Pinocchio's (URDF) coordinates [rad], shape (n,).
            tip: tip position [m], shape (3,).
            gap: signed gap [m].
            force: contact force [N].
            target: a meshcat animation frame (``anim.at_frame(viewer, i)``) to record into;
                None draws into the live viewer.
        """
        live = self.viz.viewer
        if target is not None:
            self.viz.viewer = target
        try:
            # continuous joints: Pinocchio's (cos, sin) configuration
            self.viz.display(self.result.robot.configuration.to_pin(np.asarray(q_urdf, float)))
            wall = self.result.wall
            if wall is not None:
                poses = marker_poses(
                    tip,
                    gap,
                    force,
                    wall.n,
                    rest_length=self.rest_length,
                    force_scale=self.force_scale,
                )
                node = self.viz.viewer
                animated = target is not None
                self._apply(node[f"{ROOT}/spring"], poses["spring"], animated)
                self._apply(node[f"{ROOT}/force/shaft"], poses["arrow_shaft"], animated)
                self._apply(node[f"{ROOT}/force/head"], poses["arrow_head"], animated)
        finally:
            self.viz.viewer = live

    def display_row(self, i: int) -> None:
        """Draw the result's row ``i`` (a recorded sample) in the live viewer."""
        res = self.result
        q_urdf = np.asarray(res.robot.coordinates.to_urdf(res.q[i]), dtype=float)
        self.draw(q_urdf, res.tip_position[i], float(res.gap[i]), float(res.contact_force[i]))

    def play(self, *, speed: float = 1.0, frame_rate: float = 30.0) -> float:
        """Replay the result in the live viewer, ``speed`` times real time.

        Args:
            speed: simulated seconds per wall-clock second (< 1 slows down).
            frame_rate: frames per simulated second.

        Returns:
            The wall-clock time the playback took [s].
        """
        if not (math.isfinite(speed) and speed > 0):
            raise ParameterError(f"speed must be a finite number > 0, got {speed}")
        fr = resample(self.result, frame_rate)
        start = time.perf_counter()
        for i in range(len(fr.t)):
            self.draw(fr.q_urdf[i], fr.tip[i], float(fr.gap[i]), float(fr.force[i]))
            due = start + (fr.t[i] - fr.t[0]) / speed
            delay = due - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        return time.perf_counter() - start

    # ------------------------------------------------------------------ export
    def animation(self, frame_rate: float) -> tuple[Any, Frames]:
        """Record the result as a meshcat Animation at ``frame_rate`` frames per second.

        Frame i holds the state at t0 + i / frame_rate and the animation's fps is
        ``frame_rate``, so animation time equals simulated time minus t0.
        """
        fr = resample(self.result, frame_rate)
        anim = self._meshcat.animation.Animation(default_framerate=fr.rate)
        for i in range(len(fr.t)):
            with anim.at_frame(self.viewer, i) as frame:
                self.draw(
                    fr.q_urdf[i], fr.tip[i], float(fr.gap[i]), float(fr.force[i]), target=frame
                )
        return anim, fr

    def html(self, frame_rate: float, *, play: bool = True) -> tuple[str, Frames]:
        """The self-contained HTML of the animated scene, and the frames it holds."""
        anim, fr = self.animation(frame_rate)
        self.viewer.set_animation(anim, play=play, repetitions=1)
        html = self.viewer.static_html()
        meta = {
            "generator": "pegasus.viz.export_html",
            "frames": len(fr.t),
            "frame_rate": fr.rate,
            "t0_s": float(fr.t[0]),
            "duration_s": float(fr.t[-1] - fr.t[0]),
            "robot": self.result.robot.name,
            "geometry_names": self.geometry_names,
            "spring_rest_length_m": self.rest_length,
            "force_scale_m_per_N": self.force_scale,
            "status": self.result.status,
        }
        tag = (
            '<script type="application/json" id="pegasus-animation">'
            + json.dumps(meta).replace("</", "<\\/")
            + "</script>\n"
        )
        idx = html.rfind("</body>")
        html = html[:idx] + tag + html[idx:] if idx >= 0 else html + tag
        return html, fr

    def close(self) -> None:
        """Stop the Meshcat server subprocess if this viewer started it."""
        if self._owns_server:
            close_viewer(self.viz)


def close_viewer(viz: Any) -> None:
    """Terminate the Meshcat server subprocess behind ``viz`` (a MeshcatVisualizer or Visualizer).

    Safe to call twice; a viewer connected to an external server (``zmq_url``) is left alone.
    """
    vis = getattr(viz, "viewer", viz)
    window = getattr(vis, "window", None)
    if window is None:
        return
    sock = getattr(window, "zmq_socket", None)
    if sock is not None:
        with contextlib.suppress(Exception):
            sock.close(linger=0)
    proc = getattr(window, "server_proc", None)
    if proc is not None and proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except Exception:  # noqa: BLE001 - last resort
            proc.kill()
            proc.wait(timeout=5)
    if proc is not None:
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                with contextlib.suppress(Exception):
                    stream.close()


# --------------------------------------------------------------------------- public API
def show_result(
    result: SimulationResult,
    *,
    speed: float = 1.0,
    viewer: Any = None,
    open: bool = False,
    frame_rate: float = 30.0,
    allow_diverged: bool = False,
    **options: Any,
) -> Any:
    """Play ``result`` in a live Meshcat viewer, in real time or slowed down.

    From a script the call blocks while it plays; in Jupyter, end the cell with
    ``viz.viewer.jupyter_cell()`` to see the viewer (run ``show_result`` again to replay).

    Args:
        result: the simulation result.
        speed: simulated seconds per wall-clock second (1 real time, < 1 slower).
        viewer: an existing ``meshcat.Visualizer``; None starts a Meshcat server (its URL is
            printed; stop it with `close_viewer`).
        open: open the viewer in a web browser before playing.
        frame_rate: frames per simulated second.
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
    if open:
        rv.viewer.open()
    rv.play(speed=speed, frame_rate=frame_rate)
    rv.viz.pegasus_viewer = rv
    return rv.viz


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
