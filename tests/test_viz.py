"""pegasus.viz: HTML export, marker geometry, figures, typed errors.

The short run: the Pegasus arm released from q0 = (0, 1.2, 1.2) rad falls under gravity for
0.6 s. With the wall at x0 = 0.45 m its tip never reaches the wall (closest gap 57 mm), so the
wall is at x0 = 0.35 m: one impact at t = 0.381 s, peak force 27 N, penetration 27 mm.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

import pegasus
from pegasus.errors import OptionalDependencyMissing, ResultError

DURATION = 0.6
X0 = 0.35


@pytest.fixture(scope="module")
def fall_result(pegasus_robot):
    return pegasus.simulate(
        pegasus_robot,
        q0=[0.0, 1.2, 1.2],
        duration=DURATION,
        wall=pegasus.Wall.paper(x0=X0, stiffness=1000.0),
    )


@pytest.fixture(scope="module")
def exported(fall_result, tmp_path_factory):
    from pegasus.viz.meshcat_viewer import export_html

    out = tmp_path_factory.mktemp("html")
    paths = {
        fr: export_html(fall_result, out / f"fall_{fr}.html", frame_rate=fr) for fr in (30, 60)
    }
    return paths


def _animation(path):
    from pegasus.viz.meshcat_viewer import decode_scene_commands

    anims = [c for c in decode_scene_commands(path) if c["type"] == "set_animation"]
    assert len(anims) == 1
    return {a["path"]: a["clip"] for a in anims[0]["animations"]}


def test_fall_hits_the_wall(fall_result):
    assert fall_result.status == "ok"
    assert len(fall_result.onsets) == 1 and fall_result.contact_force.max() > 20.0


def test_export_contains_animation_and_geometry(exported, fall_result):
    from pegasus.viz.meshcat_viewer import decode_scene_commands, read_export_metadata

    path = exported[30]
    text = path.read_text()
    assert text.lstrip().startswith("<!DOCTYPE html>") and "MeshCat.Viewer" in text
    meta = read_export_metadata(path)
    names = meta["geometry_names"]
    assert {"link1_0", "link2_0", "spring_tip_0"} <= set(names)
    paths = {c.get("path") for c in decode_scene_commands(path) if c["type"] == "set_object"}
    for name in names:  # every robot geometry is drawn, with its URDF colour
        assert f"/meshcat/pinocchio/visuals/{name}" in paths
    assert {"/meshcat/pegasus/wall", "/meshcat/pegasus/spring", "/meshcat/pegasus/trace"} <= paths
    objs = {
        c["path"]: c["object"] for c in decode_scene_commands(path) if c["type"] == "set_object"
    }
    colour = objs["/meshcat/pinocchio/visuals/link1_0"]["materials"][0]["color"]
    assert colour == int(0.12 * 255) * 65536 + int(0.35 * 255) * 256 + int(0.85 * 255)
    clips = _animation(path)
    assert "/meshcat/pinocchio/visuals/link1_0" in clips


def test_frame_count_and_time_equal_simulated_time(exported):
    from pegasus.viz.meshcat_viewer import read_export_metadata

    for fr, path in exported.items():
        expected = int(round(DURATION * fr)) + 1
        meta = read_export_metadata(path)
        assert meta["frames"] == expected and meta["frame_rate"] == fr
        for clip in _animation(path).values():
            assert clip["fps"] == fr
            for track in clip["tracks"]:
                times = [k["time"] for k in track["keys"]]
                assert times == list(range(expected))
                # three.js plays key i at i / fps: the last key is the run's end
                assert times[-1] / clip["fps"] == pytest.approx(DURATION)


def test_size_grows_sublinearly_with_frame_rate(exported):
    s30, s60 = exported[30].stat().st_size, exported[60].stat().st_size
    assert s30 < s60 < 2 * s30
    assert s60 < 15e6


def test_max_bytes_decimates(fall_result, tmp_path):
    from pegasus.viz.meshcat_viewer import export_html, read_export_metadata

    full = export_html(fall_result, tmp_path / "full.html", frame_rate=200)
    cap = full.stat().st_size - 30_000
    small = export_html(fall_result, tmp_path / "small.html", frame_rate=200, max_bytes=cap)
    assert small.stat().st_size <= cap
    assert read_export_metadata(small)["frames"] < read_export_metadata(full)["frames"]


def test_spring_shrinks_by_penetration_at_max_force(fall_result):
    from pegasus.viz.meshcat_viewer import marker_poses, resample

    fr = resample(fall_result, 30.0)
    i = int(np.argmax(fr.force))
    assert fr.force[i] > 5.0 and fr.gap[i] < 0
    n = fall_result.wall.n
    rest = 0.05
    free = marker_poses(fr.tip[0], fr.gap[0], fr.force[0], n, rest_length=rest)
    hit = marker_poses(fr.tip[i], fr.gap[i], fr.force[i], n, rest_length=rest, force_scale=0.005)
    pen = -fr.gap[i]
    assert free["spring"].length == pytest.approx(rest)
    assert hit["spring"].length == pytest.approx(rest - pen, abs=1e-12)
    # the spring starts at the tip and runs along -n, its far end fixed at depth `rest`
    s = hit["spring"]
    np.testing.assert_allclose(s.axis, -n, atol=1e-12)
    np.testing.assert_allclose(s.position + 0.5 * s.length * n, fr.tip[i], atol=1e-12)
    far = s.position - 0.5 * s.length * n
    assert fall_result.wall.gap(far) == pytest.approx(-rest, abs=1e-12)
    # arrow: along +n from the tip, 5 mm/N, hidden without force
    a = hit["arrow_shaft"]
    assert a.visible and a.length == pytest.approx(0.005 * fr.force[i])
    np.testing.assert_allclose(a.axis, n, atol=1e-12)
    np.testing.assert_allclose(a.position - 0.5 * a.length * n, fr.tip[i], atol=1e-12)
    assert not free["arrow_shaft"].visible and not free["arrow_head"].visible
    # the matrix is a proper rotation times the length scale along local y
    M = s.matrix()
    np.testing.assert_allclose(np.linalg.norm(M[:3, 1]), s.length, rtol=1e-12)
    np.testing.assert_allclose(s.rotation.T @ s.rotation, np.eye(3), atol=1e-12)
    assert np.linalg.det(s.rotation) == pytest.approx(1.0)


def test_exported_spring_track_matches_pure_function(exported, fall_result):
    from pegasus.viz.meshcat_viewer import default_rest_length, marker_poses, resample

    fr = resample(fall_result, 30.0)
    i = int(np.argmax(fr.force))
    clips = _animation(exported[30])
    tracks = {t["name"]: t for t in clips["/meshcat/pegasus/spring"]["tracks"]}
    sy = tracks[".scale"]["keys"][i]["value"][1]
    rest = default_rest_length(fall_result)
    pose = marker_poses(fr.tip[i], fr.gap[i], fr.force[i], fall_result.wall.n, rest_length=rest)[
        "spring"
    ]
    assert sy == pytest.approx(pose.length) and sy == pytest.approx(rest + fr.gap[i])
    shaft = {t["name"]: t for t in clips["/meshcat/pegasus/force/shaft"]["tracks"]}
    vis = [k["value"] for k in shaft[".visible"]["keys"]]
    assert vis[i] is True and vis[0] is False


def test_wall_slab_face_is_the_plane(fall_result):
    from pegasus.viz.meshcat_viewer import wall_slab_pose

    wall = fall_result.wall
    T = wall_slab_pose([X0, 0.0, 0.3], wall.n, 0.004)
    np.testing.assert_allclose(T[:3, 2], wall.n, atol=1e-12)
    face = T[:3, 3] + 0.002 * T[:3, 2]
    assert wall.gap(face) == pytest.approx(0.0, abs=1e-12)
    assert wall.gap(T[:3, 3]) < 0  # the slab is on the non-free side


def test_export_works_for_ur5(tmp_path):
    from pegasus.viz.meshcat_viewer import export_html, read_export_metadata

    robot = pegasus.RobotModel.from_example_robot_data("ur5", "tool0")
    q0 = np.array([0.0, -1.0, 1.0, 0.0, 0.0, 0.0])
    tip = robot.tip_position(q0)
    wall = pegasus.Wall(point=tip + [0.0, 0.0, -0.05], normal=(0, 0, 1), stiffness=2000.0)
    res = pegasus.simulate(robot, q0=q0, duration=0.3, wall=wall)
    path = export_html(res, tmp_path / "ur5.html", frame_rate=30)
    meta = read_export_metadata(path)
    assert meta["frames"] == 10 and len(meta["geometry_names"]) == robot.visual_model.ngeoms
    assert path.stat().st_size < 15e6


def test_plot_result_png(fall_result, tmp_path):
    from pegasus.viz.figures import plot_result

    res = dataclasses.replace(fall_result, metadata={"q_d": [0.0, 0.5, 0.9], "force_ref_N": 10.0})
    out = tmp_path / "fig.png"
    fig = plot_result(res, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(fig.axes) == 6
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert ylabels[:3] == ["q1 [deg]", "q2 [deg]", "q3 [deg]"]
    assert "contact force [N]" in ylabels
    # q_d comes from the metadata, in degrees
    ref = [ln for ln in fig.axes[1].get_lines() if ln.get_label() == "q2,d"][0]
    assert ref.get_ydata()[0] == pytest.approx(np.degrees(0.5))
    # the zoom marks the onset and the release
    zoom = fig.axes[4]
    labels = {ln.get_label() for ln in zoom.get_lines()}
    assert {"onset", "release"} <= labels
    assert zoom.get_xlim()[0] < fall_result.onsets[0].time < zoom.get_xlim()[1]
    texts = " ".join(t.get_text() for t in fig.axes[5].texts)
    assert "absent" in texts
    fig2 = plot_result(res, comparison={"zero torque": res, "again": fall_result})
    assert len(fig2.axes) == 8
    legend = [t.get_text() for t in fig2.axes[6].get_legend().get_texts()]
    assert any("1 rebound" in t for t in legend)


def test_sliding_variable_from_telemetry(fall_result):
    from matplotlib.figure import Figure

    from pegasus.viz.figures import plot_sliding_variable

    tele = {"t": fall_result.t[:10], "s": np.ones((10, 3))}
    res = dataclasses.replace(fall_result, telemetry=tele)
    ax = Figure().subplots()
    plot_sliding_variable(ax, res)
    assert len(ax.get_lines()) == 3 and not ax.texts


def _empty(result):
    z = np.zeros((0, 3))
    return dataclasses.replace(
        result,
        t=np.zeros(0),
        q=z,
        v=z,
        friction_state=z,
        tau=z,
        contact_force=np.zeros(0),
        gap=np.zeros(0),
        tip_position=z,
        is_sample=np.zeros(0, dtype=bool),
        events=[],
    )


def test_empty_or_diverged_result_raises(fall_result, tmp_path):
    from pegasus.viz import show_result
    from pegasus.viz.figures import plot_result
    from pegasus.viz.meshcat_viewer import export_html

    empty = _empty(fall_result)
    diverged = dataclasses.replace(fall_result, status="diverged")
    for bad in (empty, diverged):
        with pytest.raises(ResultError):
            plot_result(bad)
        with pytest.raises(ResultError):
            export_html(bad, tmp_path / "x.html")
        with pytest.raises(ResultError):
            show_result(bad)
    with pytest.raises(ResultError, match="allow_diverged"):
        plot_result(diverged)
    fig = plot_result(diverged, allow_diverged=True)
    assert "diverged" in fig.get_suptitle()


def test_missing_matplotlib_raises(fall_result, monkeypatch):
    from pegasus.viz.figures import plot_result

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    with pytest.raises(OptionalDependencyMissing, match=r"pegasus\[viz\]"):
        plot_result(fall_result)


def test_missing_meshcat_raises(fall_result, monkeypatch, tmp_path):
    from pegasus.viz.meshcat_viewer import export_html

    monkeypatch.setitem(sys.modules, "meshcat", None)
    with pytest.raises(OptionalDependencyMissing, match=r"pegasus\[viz\]"):
        export_html(fall_result, tmp_path / "x.html")
    assert isinstance(OptionalDependencyMissing("x"), ImportError)


def test_import_pegasus_does_not_import_viz_dependencies():
    import subprocess

    code = (
        "import sys, pegasus; bad = [m for m in ('meshcat', 'matplotlib', "
        "'pinocchio.visualize') if m in sys.modules]; print(bad); sys.exit(bool(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


def test_show_result_headless_fast(fall_result):
    """One short live playback at 50x real time: no browser needed; the server is stopped."""
    from pegasus.viz import show_result
    from pegasus.viz.meshcat_viewer import close_viewer

    viz = show_result(fall_result, speed=50.0)
    try:
        proc = viz.viewer.window.server_proc
        assert proc.poll() is None
        assert viz.pegasus_viewer.geometry_names
    finally:
        close_viewer(viz)
    assert proc.poll() is not None
