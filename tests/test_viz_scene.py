"""The Meshcat scene's framing, floor, force arrow legend and the live viewer's wait.

The planar arm (tests/data/planar2.urdf) has its shoulder on a post at z = 1 m, far from the
world origin the viewer used to aim at; the Pegasus arm's pedestal reaches z = -0.30 m.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import pegasus

PLANAR = Path(__file__).parent / "data" / "planar2.urdf"


@pytest.fixture(scope="module")
def planar_result():
    robot = pegasus.RobotModel.from_urdf(PLANAR, tip_frame="tool")
    q0 = np.array([0.3, 0.4])
    tip = robot.tip_position(q0)
    wall = pegasus.Wall(point=tip + [0.03, 0.0, 0.0], normal=(-1, 0, 0), stiffness=2000.0)
    return pegasus.simulate(robot, q0=q0, duration=0.5, wall=wall)


def _in_view(points, framing, fov_deg=75.0, aspect=4 / 3):
    """Normalised image coordinates (|x|, |y| <= 1 inside) of points seen by the camera."""
    f = framing.target - framing.position
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = math.tan(math.radians(fov_deg) / 2)
    d = np.asarray(points) - framing.position
    depth = d @ f
    return np.column_stack([(d @ r) / depth / (t * aspect), (d @ u) / depth / t])


@pytest.mark.parametrize("which", ["planar", "pegasus"])
def test_camera_frames_robot_and_wall(which, planar_result, pegasus_robot):
    """The target is the centre of the robot-and-wall box and every point of it is in view."""
    from pegasus.viz.meshcat_viewer import ResultViewer

    if which == "planar":
        res = planar_result
    else:
        res = pegasus.simulate(pegasus_robot, q0=[0.0, 1.2, 1.2], duration=0.3,
                               wall=pegasus.Wall.paper(x0=0.35, stiffness=1e3))
    rv = ResultViewer(res)
    try:
        pts = rv.scene_points()
        framing = rv.framing
        floor = rv.floor_z
    finally:
        rv.close()
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    np.testing.assert_allclose(framing.target, centre, atol=1e-12)
    xy = _in_view(pts, framing)
    assert np.all(np.abs(xy) <= 1.0), np.abs(xy).max(axis=0)
    # the view is filled: the scene spans more than half the image height or width
    assert np.ptp(xy[:, 0]) > 1.0 or np.ptp(xy[:, 1]) > 1.0
    if which == "planar":
        assert framing.target[2] > 0.5  # aimed near the shoulder at 1 m, not at the origin
        assert floor == 0.0  # the post stands on z = 0
    else:
        assert floor == pytest.approx(-0.30, abs=1e-9)  # the pedestal's plate bottom


def test_export_moves_scene_hides_default_grid_and_draws_floor(planar_result, tmp_path):
    """The HTML translates the scene by -target, hides meshcat's grid, draws ours at the floor."""
    from pegasus.viz.meshcat_viewer import decode_scene_commands, export_html, read_export_metadata

    path = export_html(planar_result, tmp_path / "planar.html")
    meta = read_export_metadata(path)
    cmds = decode_scene_commands(path)
    shift = [c for c in cmds if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    assert shift and np.allclose(shift[-1]["matrix"][12:15], -np.asarray(meta["camera_target_m"]))
    hidden = [c for c in cmds if c["type"] == "set_property" and c["path"] == "/Grid"]
    assert hidden and hidden[-1]["property"] == "visible" and hidden[-1]["value"] is False
    floor = [c for c in cmds if c["type"] == "set_object" and c["path"] == "/meshcat/pegasus/floor"]
    assert floor
    text = path.read_text()
    assert 'id="pegasus-legend"' in text and "5 mm per N" in text
    assert any("mm per N" in row for row in meta["legend"])


def test_floor_height_of_a_robot_above_the_ground(tmp_path):
    """A base whose geometry lies above z = 0 keeps the floor at 0; one below lowers it."""
    import pinocchio as pin

    from pegasus.viz.framing import floor_height

    robot = pegasus.RobotModel.from_urdf(PLANAR, tip_frame="tool")
    visual = pin.buildGeomFromUrdf(robot.model, str(PLANAR), pin.GeometryType.VISUAL)
    assert floor_height(robot.model, visual) == 0.0
    low = PLANAR.read_text().replace('<origin xyz="0 0 0.5"', '<origin xyz="0 0 -0.2"', 1)
    (tmp_path / "low.urdf").write_text(low)
    r2 = pegasus.RobotModel.from_urdf(tmp_path / "low.urdf", tip_frame="tool")
    v2 = pin.buildGeomFromUrdf(r2.model, str(tmp_path / "low.urdf"), pin.GeometryType.VISUAL)
    assert floor_height(r2.model, v2) == pytest.approx(-0.7, abs=1e-9)


def test_arrow_outside_the_arm_when_the_arm_points_along_the_normal():
    """With the forearm along n the arrow still lies wholly behind the wall face."""
    from pegasus.viz.markers import marker_poses

    n = np.array([-1.0, 0.0, 0.0])
    wall_x = 0.45
    tip = np.array([wall_x + 0.01, 0.0, 0.2])  # 10 mm into the wall
    poses = marker_poses(tip, -0.01, 25.0, n, rest_length=0.05, force_scale=0.005)
    for key in ("arrow_shaft", "arrow_head"):
        p = poses[key]
        ends = [p.position - 0.5 * p.length * p.axis, p.position + 0.5 * p.length * p.axis]
        for e in ends:  # gap = n . (e - p_W) <= -rest: behind the face by the spring's length
            assert float(n @ (e - [wall_x, 0, 0])) <= -0.05 + 1e-12
    # the forearm occupies the free side (gap >= -penetration): no overlap
    total = poses["arrow_shaft"].length + poses["arrow_head"].length
    assert total == pytest.approx(0.125)


def test_show_waits_in_scripts_not_in_ipython(planar_result, monkeypatch):
    """wait=None waits for Enter from a script and not in an interactive shell."""
    import pegasus.viz.meshcat_viewer as mv

    prompts = []
    monkeypatch.setattr("builtins.input", lambda prompt="": prompts.append(prompt) or "")
    monkeypatch.setattr(mv, "in_interactive_shell", lambda: False)
    viz = mv.show_result(planar_result, speed=50.0)
    mv.close_viewer(viz)
    assert len(prompts) == 2 and "press Enter to play" in prompts[0]
    assert viz.viewer.url() in prompts[0]
    prompts.clear()
    monkeypatch.setattr(mv, "in_interactive_shell", lambda: True)
    viz = mv.show_result(planar_result, speed=50.0)
    mv.close_viewer(viz)
    assert prompts == []
    viz = mv.show_result(planar_result, speed=50.0, wait=True)  # explicit wins
    mv.close_viewer(viz)
    assert len(prompts) == 2


def test_show_does_not_wait_without_a_terminal(planar_result, monkeypatch):
    """stdin at end of file (no terminal): the call returns instead of blocking."""
    import pegasus.viz.meshcat_viewer as mv

    def eof(prompt=""):
        raise EOFError

    monkeypatch.setattr("builtins.input", eof)
    viz = mv.show_result(planar_result, speed=50.0, wait=True)
    mv.close_viewer(viz)
