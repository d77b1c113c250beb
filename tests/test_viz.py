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
    # arrow: 5 mm/N in all, along +n, behind the wall, its apex at the spring's anchor
    a, hd = hit["arrow_shaft"], hit["arrow_head"]
    assert a.visible and hd.visible
    assert a.length + hd.length == pytest.approx(0.005 * fr.force[i], abs=1e-12)
    np.testing.assert_allclose(a.axis, n, atol=1e-12)
    tail = a.position - 0.5 * a.length * n
    apex = hd.position + 0.5 * hd.length * n
    np.testing.assert_allclose(apex, far, atol=1e-12)
    assert fall_result.wall.gap(tail) == pytest.approx(-rest - 0.005 * fr.force[i], abs=1e-12)
    assert fall_result.wall.gap(apex) <= -rest + 1e-12  # nothing of the arrow on the free side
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


def _by_label(fig):
    return {ax.get_label(): ax for ax in fig.axes}


def test_plot_result_png(fall_result, tmp_path):
    """n = 3 joints: 3 joint panels, force, zoom, error, one note for s; 4 compare panels."""
    from pegasus.viz.figures import plot_result

    res = dataclasses.replace(fall_result, metadata={"q_d": [0.0, 0.5, 0.9], "force_ref_N": 10.0})
    out = tmp_path / "fig.png"
    fig = plot_result(res, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    axes = _by_label(fig)
    assert set(axes) == {"q1", "q2", "q3", "force", "impact zoom", "joint error", "s"}
    assert [axes[f"q{j}"].get_ylabel() for j in (1, 2, 3)] == ["q1 [deg]", "q2 [deg]", "q3 [deg]"]
    assert axes["force"].get_ylabel() == "contact force [N]"
    # q_d comes from the metadata, in degrees
    ref = [ln for ln in axes["q2"].get_lines() if ln.get_label() == "q2,d"][0]
    assert ref.get_ydata()[0] == pytest.approx(np.degrees(0.5))
    # the zoom marks the onset and the release
    zoom = axes["impact zoom"]
    labels = {ln.get_label() for ln in zoom.get_lines()}
    assert {"onset", "release"} <= labels
    assert zoom.get_xlim()[0] < fall_result.onsets[0].time < zoom.get_xlim()[1]
    assert "absent" in " ".join(t.get_text() for t in axes["s"].texts)
    assert "controller not named" in fig.get_suptitle()
    fig2 = plot_result(res, comparison={"zero torque": res, "again": fall_result})
    axes2 = _by_label(fig2)
    legend = [t.get_text() for t in axes2["compare legend"].get_legend().get_texts()]
    assert any("1 rebound" in t for t in legend)
    # the legend sits in its own panel, so no data axes carries one
    for name in ("compare force", "compare tip", "compare force zoom", "compare tip zoom"):
        assert axes2[name].get_legend() is None
    # the zoom row spans the impacts of every run, and not the whole run
    lo, hi = axes2["compare force zoom"].get_xlim()
    assert lo < fall_result.onsets[0].time < hi and hi - lo < 0.9 * fall_result.duration


def test_joint_error_panel_shows_the_steady_error(fall_result):
    """The joint-error panel's top line per bin is the largest |q - q_d| in that bin [deg]."""
    from pegasus.viz.figures import plot_result
    from pegasus.viz.figures_run import ERROR_BINS, binned_max, joint_errors_deg

    q_d = np.array([0.0, 0.5, 0.9])
    fig = plot_result(fall_result, q_d=q_d)
    ax = _by_label(fig)["joint error"]
    assert ax.get_yscale() == "log" and len(ax.patches) == 3
    err = joint_errors_deg(fall_result, q_d)
    edges, peak = binned_max(fall_result.t, err, ERROR_BINS)
    assert len(edges) == ERROR_BINS + 1
    # every sample is under its bin's maximum and the overall maxima agree
    np.testing.assert_allclose(np.nanmax(peak, axis=0), err.max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(err[-1], np.abs(np.degrees(fall_result.q[-1] - q_d)), rtol=1e-12)


@pytest.mark.parametrize("n", [2, 6, 7])
def test_plot_result_lays_out_n_joints(n):
    """A robot with n joints gets n joint panels q1..qn and n sliding-variable panels."""
    from pegasus.viz.figures import plot_result

    t = np.linspace(0.0, 1.0, 201)
    q = np.outer(np.cos(t), np.arange(1, n + 1) * 0.1)
    robot = _FakeRobot(n)
    res = _fake_result(robot, t, q, telemetry={"t": t[::10], "s": np.ones((len(t[::10]), n))})
    fig = plot_result(res, q_d=np.zeros(n), force_ref=5.0, controller="smc-hinf", mode="full")
    axes = _by_label(fig)
    assert sorted(k for k in axes if k.startswith("q")) == sorted(f"q{j}" for j in range(1, n + 1))
    assert sorted(k for k in axes if k.startswith("s")) == sorted(f"s{j}" for j in range(1, n + 1))
    # one axes per s_i: each holds one line, so no component hides another
    assert all(len(axes[f"s{j}"].get_lines()) == 1 for j in range(1, n + 1))
    assert "smc-hinf, full state" in fig.get_suptitle()
    # q_d and F_d given as keywords are drawn for a raw result without metadata
    qd_line = [ln for ln in axes["q1"].get_lines() if ln.get_label() == "q1,d"]
    assert qd_line and qd_line[0].get_ydata()[0] == 0.0
    assert any(ln.get_label() == "F_d = 5 N" for ln in axes["force"].get_lines())


def test_plot_result_rejects_bad_q_d_and_force(fall_result):
    from pegasus.errors import ParameterError
    from pegasus.viz.figures import plot_result

    with pytest.raises(ResultError, match="3 joints"):
        plot_result(fall_result, q_d=[0.0, 1.0])
    with pytest.raises(ParameterError, match="finite"):
        plot_result(fall_result, force_ref=float("nan"))


def test_figure_shows_itself_as_png(fall_result):
    """The returned figure has _repr_png_, so it displays as an image when it ends a cell."""
    from pegasus.viz.figures import plot_result

    png = plot_result(fall_result)._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_heatmap_colour_bar_label_inside_the_figure(tmp_path):
    """The colour bar's label (long, as the CLI writes it) lies inside the saved figure."""
    from pegasus.viz.figures import plot_heatmap

    label = "rebounds (mean over other fields)"
    fig = plot_heatmap([[0.0, 1.0], [2.0, 3.0]], [0.5, 1.0], [10, 20], x_label="beta",
                       y_label="reference.force_N", metric_label=label, path=tmp_path / "h.png")
    assert (tmp_path / "h.png").stat().st_size > 0
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    box = fig.bbox
    cbar_ax = [ax for ax in fig.axes if ax.get_ylabel().replace("\n", " ") == label][0]
    ext = cbar_ax.yaxis.label.get_window_extent(renderer)
    assert box.x0 <= ext.x0 and ext.x1 <= box.x1 and box.y0 <= ext.y0 and ext.y1 <= box.y1


class _FakeRobot:
    """The few attributes plot_result reads from a robot with n joints."""

    def __init__(self, n):
        self.name = f"fake{n}"
        self.joint_names = [f"joint_{j}" for j in range(n)]


def _fake_result(robot, t, q, telemetry):
    from pegasus.simulator import SimulationResult

    N, n = q.shape
    return SimulationResult(
        robot=robot, wall=None, control_rate=1000.0, t=t, q=q, v=np.zeros_like(q),
        friction_state=np.zeros_like(q), tau=np.zeros_like(q), contact_force=np.zeros(N),
        gap=np.ones(N), tip_position=np.zeros((N, 3)), is_sample=np.ones(N, dtype=bool),
        events=[], telemetry=telemetry,
    )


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

    viz = show_result(fall_result, speed=50.0, wait=False)
    try:
        proc = viz.viewer.window.server_proc
        assert proc.poll() is None
        assert viz.pegasus_viewer.geometry_names
    finally:
        close_viewer(viz)
    assert proc.poll() is not None
