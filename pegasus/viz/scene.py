"""The Meshcat scene of a `SimulationResult`: robot, wall, spring, force arrow, tip trace.

`ResultViewer` builds the scene (Pinocchio's ``MeshcatVisualizer`` over the robot's visual
geometry, URDF material colours kept) and, when the run has a wall:

* the wall: a translucent purple slab ``wall_size`` square and ``wall_thickness`` thick, lying
  on the non-free side of the plane so its face is the plane, centred at the tip's closest
  approach projected on the plane;
* the wall's spring: a cyan cylinder along -n whose free end follows the tip, its anchor fixed
  ``rest`` behind the face, so the drawn compression is the model's;
* the contact force: a red arrow behind the wall, pushing the spring's anchor along +n, of
  length ``force_scale * F`` [m], hidden when F = 0 (`pegasus.viz.markers.marker_poses`);
* the tip's trace: a line through every recorded tip position;

frames the camera on the robot and the wall, puts the grid at the floor
(`pegasus.viz.framing`), draws instants, plays them live and records them as an animation.
meshcat and ``pinocchio.visualize`` are imported when a viewer is made, never at
``import pegasus`` time.
"""

from __future__ import annotations

import contextlib
import html as html_lib
import io
import json
import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import OptionalDependencyMissing, ParameterError, ResultError
from pegasus.viz.frames import (
    VIZ_EXTRA,
    Frames,
    check_result,
    default_rest_length,
    resample,
)
from pegasus.viz.framing import CameraFraming, floor_height, frame_camera, robot_points
from pegasus.viz.markers import (
    _MIN_LENGTH,
    ARROW_COLOR,
    ARROW_HEAD_RADIUS,
    ARROW_RADIUS,
    DEFAULT_FORCE_SCALE,
    DEFAULT_SPRING_RADIUS,
    ROOT,
    SPRING_COLOR,
    TRACE_COLOR,
    WALL_COLOR,
    WALL_OPACITY,
    MarkerPose,
    marker_poses,
    wall_slab_pose,
)

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult

FloatArray = NDArray[np.float64]

GRID_STEP_M = 0.1  #: spacing of the floor grid's lines [m]
GRID_COLOR = 0x9E9E9E  #: grey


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


def legend_html(rows: list[tuple[int, str]]) -> str:
    """An HTML overlay (top left of the page) listing each marker's colour and meaning."""
    items = "".join(
        f'<div><span style="display:inline-block;width:1.6em;height:0.7em;margin-right:0.5em;'
        f'background:#{colour:06x}"></span>{html_lib.escape(text)}</div>'
        for colour, text in rows
    )
    return (
        '<div id="pegasus-legend" style="position:absolute;top:8px;left:8px;z-index:10;'
        "padding:6px 9px;background:rgba(255,255,255,0.85);border-radius:4px;"
        'font:12px sans-serif;color:#222;pointer-events:none">' + items + "</div>\n"
    )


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

    def scene_points(self, samples: int = 24) -> FloatArray:
        """Points the camera must see [m], world, shape (K, 3).

        The corners of the robot's visual bounding boxes at ``samples`` instants of the run,
        the tip trace, and the wall slab's corners.
        """
        res = self.result
        tip = np.asarray(res.tip_position, dtype=float)
        rows = np.unique(np.linspace(0, len(res.t) - 1, samples).astype(int))
        cm = res.robot.coordinates
        qs = [np.asarray(cm.to_urdf(res.q[i]), dtype=float) for i in rows]
        # continuous joints: Pinocchio's (cos, sin) configuration
        qs = [res.robot.configuration.to_pin(q) for q in qs if np.all(np.isfinite(q))]
        pts = [robot_points(res.robot.model, self.visual_model, qs),
               tip[np.all(np.isfinite(tip), axis=1)]]
        wall = res.wall
        if wall is not None:
            T = wall_slab_pose(self.wall_center, wall.n, self.wall_thickness)
            h = 0.5 * self.wall_size
            corners = np.array([[sx * h, sy * h, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
            pts.append(corners @ T[:3, :3].T + T[:3, 3])
        return np.vstack(pts)

    def set_camera(self, position: ArrayLike | None = None) -> CameraFraming:
        """Frame the robot and the wall: orbit their centre, the grid at the floor.

        Meshcat's orbit controls turn about the viewer's origin, so the scene (``/meshcat``)
        is translated by -target; the grid and the axes are translated with it, the grid to
        the floor (`pegasus.viz.framing.floor_height`). By default the camera is oblique on
        the free side of the wall, at the distance that shows every `scene_points` point.

        Args:
            position: the camera's position [m], world, shape (3,); None: `frame_camera`.

        Returns:
            The `CameraFraming` used (also ``self.framing``).
        """
        wall = self.result.wall
        framing = frame_camera(self.scene_points(), None if wall is None else wall.n)
        if position is not None:
            pos = np.asarray(position, dtype=float).reshape(3)
            radius = float(np.linalg.norm(pos - framing.target))
            framing = CameraFraming(framing.target, pos, radius)
        self.framing = framing
        c = framing.target
        shift = np.eye(4)
        shift[:3, 3] = -c
        self.viewer.set_transform(shift)
        self.floor_z = floor_height(self.result.robot.model, self.visual_model)
        # meshcat's own 20 m grid stays at the viewer's origin: hide it, draw one at the floor
        self.viewer["/Grid"].set_property("visible", False)
        self.viewer["/Axes"].set_transform(shift)
        self._draw_floor(framing)
        # the camera lives under /Cameras/default/rotated (a +90 deg turn about x):
        # three.js local = (x, z, -y) of the world
        off = framing.offset
        self.viewer["/Cameras/default"].set_transform(np.eye(4))
        self.viewer["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(off[0]), float(off[2]), float(-off[1])]
        )
        return framing

    def _draw_floor(self, framing: CameraFraming) -> None:
        """A square grid on the floor z = ``floor_z``, 10 cm lines, around the target."""
        g = self._meshcat.geometry
        c = framing.target
        half = max(0.5, math.ceil(1.5 * framing.radius / GRID_STEP_M) * GRID_STEP_M)
        x0, y0 = round(c[0] / GRID_STEP_M) * GRID_STEP_M, round(c[1] / GRID_STEP_M) * GRID_STEP_M
        ticks = np.arange(-half, half + 1e-9, GRID_STEP_M)
        segs = []
        for t in ticks:
            segs += [[x0 + t, y0 - half], [x0 + t, y0 + half]]
            segs += [[x0 - half, y0 + t], [x0 + half, y0 + t]]
        pts = np.column_stack([np.asarray(segs), np.full(len(segs), self.floor_z)])
        self.viewer[f"{ROOT}/floor"].set_object(
            g.LineSegments(
                g.PointsGeometry(np.ascontiguousarray(pts.T, dtype=np.float32)),
                g.LineBasicMaterial(color=GRID_COLOR),
            )
        )

    def legend(self) -> list[tuple[int, str]]:
        """What each marker means, as (colour 0xRRGGBB, text) rows; the arrow with its scale."""
        res = self.result
        rows = [(TRACE_COLOR, "tip trace")]
        if res.wall is not None:
            peak = float(np.nanmax(res.contact_force)) if len(res.contact_force) else 0.0
            mm_per_n = 1e3 * self.force_scale
            rows = [
                (WALL_COLOR, f"wall (k = {res.wall.stiffness:g} N/m)"),
                (SPRING_COLOR, f"wall spring, rest length {1e3 * self.rest_length:.0f} mm"),
                (
                    ARROW_COLOR,
                    f"contact force on the arm: {mm_per_n:g} mm per N "
                    f"(peak {peak:.1f} N = {mm_per_n * peak:.0f} mm)",
                ),
                *rows,
            ]
        return rows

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
            "camera_target_m": self.framing.target.tolist(),
            "camera_position_m": self.framing.position.tolist(),
            "floor_z_m": self.floor_z,
            "legend": [text for _, text in self.legend()],
            "status": self.result.status,
        }
        tag = (
            '<script type="application/json" id="pegasus-animation">'
            + json.dumps(meta).replace("</", "<\\/")
            + "</script>\n"
        )
        tag = legend_html(self.legend()) + tag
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
