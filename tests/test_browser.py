"""The exported HTML rendered by a real browser (headless Chromium with SwiftShader WebGL).

The screenshot is taken after 5 s of virtual time: the 0.6 s clip has played and stays on its
last frame. The test classifies pixels by hue and checks that the Pegasus links' URDF colours
(link1 blue, link2 orange) and the wall's purple are on screen, each near where the camera
projects that body at the last frame. Without Chromium the test skips with the install
command, except in CI (the ``CI`` environment variable set to a true value, as ``.ci/run``
does), where a missing browser is a failure.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import tempfile

import numpy as np
import pytest

import pegasus

WIDTH, HEIGHT = 800, 600
FOV_DEG = 75.0  # meshcat's default PerspectiveCamera
# hue windows [deg] and minimum saturation/value: shading changes value, not hue
HUES = {
    "link1 blue (0.12 0.35 0.85)": (212.0, 232.0),
    "link2 orange (0.95 0.5 0.08)": (20.0, 38.0),
    "wall purple (#8e24aa)": (280.0, 300.0),
}


INSTALL_HINT = "apt-get install -y chromium"
_TRUE = {"1", "true", "yes", "on"}


def in_ci() -> bool:
    """Whether the ``CI`` environment variable holds a true value (1, true, yes, on)."""
    return os.environ.get("CI", "").strip().lower() in _TRUE


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        exe = shutil.which(name)
        if exe:
            return exe
    msg = (
        "Chromium is not installed: the browser test needs it. Install it with "
        f"`apt-get update && {INSTALL_HINT}` (CI's .ci/run does this)."
    )
    if in_ci():
        pytest.fail(msg + " CI is set, so a missing browser is a failure.", pytrace=False)
    pytest.skip(msg)


def _screenshot(html, png) -> None:
    exe = _chromium()
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            f"--window-size={WIDTH},{HEIGHT}",
            "--virtual-time-budget=5000",
            f"--screenshot={png}",
            html.resolve().as_uri(),
        ]
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=90)
    assert png.exists(), f"chromium wrote no screenshot (rc {out.returncode}): {out.stderr[-2000:]}"


def _project(points, cam, target):
    """Pixel coordinates of world points seen by meshcat's camera at ``cam`` aiming at target."""
    cam = np.asarray(cam, dtype=float)
    f = (target - cam) / np.linalg.norm(target - cam)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = math.tan(math.radians(FOV_DEG) / 2)
    out = []
    for p in np.atleast_2d(points):
        d = p - cam
        depth = d @ f
        x = WIDTH / 2 * (1 + (d @ r) / depth / (t * WIDTH / HEIGHT))
        y = HEIGHT / 2 * (1 - (d @ u) / depth / t)
        out.append((x, y))
    return np.array(out)


@pytest.mark.slow
def test_exported_html_renders_arm_and_wall(tmp_path):
    import matplotlib.colors as mcolors
    import matplotlib.image as mimage
    import pinocchio as pin

    from pegasus.viz.meshcat_viewer import ResultViewer, export_html, resample

    robot = pegasus.load_pegasus()
    result = pegasus.simulate(
        robot, q0=[0.0, 1.2, 1.2], duration=0.6, wall=pegasus.Wall.paper(x0=0.35, stiffness=1e3)
    )
    html = export_html(result, tmp_path / "fall.html")
    png = tmp_path / "fall.png"
    _screenshot(html, png)

    img = mimage.imread(str(png))[..., :3].astype(float)
    assert img.shape[:2] == (HEIGHT, WIDTH)
    hsv = mcolors.rgb_to_hsv(img)
    hue, sat, val = 360.0 * hsv[..., 0], hsv[..., 1], hsv[..., 2]
    assert img.std() > 0.05, "blank page"

    # where each body should be: the camera the export used and the last frame's placements
    rv = ResultViewer(result)
    try:
        framing = rv.set_camera()
        wall_centre = rv.wall_center
        visual = rv.visual_model
    finally:
        rv.close()
    q_last = resample(result, 30.0).q_urdf[-1]
    data, gdata = robot.model.createData(), visual.createData()
    pin.forwardKinematics(robot.model, data, q_last)
    pin.updateGeometryPlacements(robot.model, data, visual, gdata)
    centres = {
        "link1 blue (0.12 0.35 0.85)": gdata.oMg[visual.getGeometryId("link1_0")].translation,
        "link2 orange (0.95 0.5 0.08)": gdata.oMg[visual.getGeometryId("link2_0")].translation,
        "wall purple (#8e24aa)": wall_centre,
    }
    report = []
    for name, (lo, hi) in HUES.items():
        mask = (hue >= lo) & (hue <= hi) & (sat > 0.35) & (val > 0.2)
        count = int(mask.sum())
        ys, xs = np.nonzero(mask)
        expected = _project(centres[name], framing.position, framing.target)[0]
        report.append((name, count, expected.tolist()))
        assert count > 300, f"too few pixels of {name}: {report}"
        centroid = np.array([xs.mean(), ys.mean()])
        dist = float(np.linalg.norm(centroid - expected))
        assert dist < 80.0, f"{name} drawn at {centroid}, expected near {expected}: {report}"
        print(f"{name}: {count} px, centroid {centroid.round(1)}, expected {expected.round(1)}")


@pytest.mark.parametrize("ci, outcome", [("", "skipped"), ("0", "skipped"), ("true", "failed")])
def test_missing_chromium_skips_outside_ci(monkeypatch, ci, outcome):
    """Without a browser on PATH: a skip naming the install command, or a failure in CI."""
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setenv("CI", ci)
    with pytest.raises(BaseException) as info:
        _chromium()
    kind = {pytest.skip.Exception: "skipped", pytest.fail.Exception: "failed"}
    assert kind[type(info.value)] == outcome
    assert INSTALL_HINT in str(info.value)
