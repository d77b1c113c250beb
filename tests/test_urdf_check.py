"""URDF checks (pegasus check, warnings on load) and the bundled URDF in another engine."""

from __future__ import annotations

import contextlib
import io
import warnings

import mujoco
import numpy as np
import pytest
from test_readme import MY_ARM

import pegasus
from pegasus.cli import main
from pegasus.dynamics.pegasus_arm import TABLE1, pegasus_urdf_path
from pegasus.dynamics.urdf_check import check_urdf_text
from pegasus.errors import ModelError, ModelWarning


def test_bundled_urdf_loads_in_mujoco_with_table1_masses():
    """MuJoCo refuses invalid inertias (triangle inequality, zero moments, massless bodies):
    the bundled URDF loads, with Table 1's link masses and the waist's izz = I1."""
    m = mujoco.MjModel.from_xml_path(str(pegasus_urdf_path()))
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(m.nbody)]
    assert m.njnt == 3
    assert m.body_mass[names.index("link1")] == TABLE1.m1
    assert m.body_mass[names.index("link2")] == TABLE1.m2
    # the waist is a uniform-moment body: MuJoCo's principal inertia is (I1, I1, I1)
    np.testing.assert_allclose(m.body_inertia[names.index("waist_link")], [TABLE1.I1] * 3)


def test_bundled_urdf_has_no_findings():
    """pegasus check on the bundled URDF finds nothing (and loading it warns nothing)."""
    assert check_urdf_text(pegasus_urdf_path().read_text()) == []
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelWarning)
        pegasus.load_pegasus()


def _bad_arm() -> str:
    """MY_ARM with one of each problem: triangle inequality, inverted limits, missing mesh,
    a massless link with inertia."""
    text = MY_ARM.replace(
        '<inertia ixx="0.002" iyy="0.042" izz="0.042"',
        '<inertia ixx="0.002" iyy="0.01" izz="0.042"',  # 0.002 + 0.01 < 0.042
    ).replace(
        '<limit lower="-2.5" upper="2.5" effort="50" velocity="5"/>\n  </joint>\n  <joint '
        'name="elbow"',
        '<limit lower="2.5" upper="-2.5" effort="50" velocity="5"/>\n  </joint>\n  <joint '
        'name="elbow"',
    ).replace(
        '<mass value="1.0"/>', '<mass value="0.0"/>'
    ).replace(
        '<link name="tool"/>',
        '<link name="tool"><visual><geometry><mesh filename="meshes/tool.stl"/></geometry>'
        "</visual></link>",
    )
    return text


def test_each_problem_is_found_and_named():
    """Four planted problems, four findings, each naming the element."""
    kinds = {(f.kind, f.element) for f in check_urdf_text(_bad_arm())}
    assert kinds == {("inertia", "upper"), ("limits", "shoulder"), ("massless", "fore"),
                     ("mesh", "tool")}


def test_findings_are_warnings_on_load(tmp_path):
    """Loading the bad arm works (Pinocchio accepts it) with one ModelWarning per finding."""
    p = tmp_path / "bad.urdf"
    p.write_text(_bad_arm())
    with pytest.warns(ModelWarning) as rec:
        pegasus.RobotModel.from_urdf(p, "tool")
    text = " ".join(str(w.message) for w in rec)
    for what in ("triangle inequality", "inverted limits", "mass 0 kg", "meshes/tool.stl"):
        assert what in text


def test_mimic_joint_is_an_error_unless_locked(tmp_path):
    """A mimic elbow: ModelError naming it and the fix; locked, the arm loads with 1 joint."""
    p = tmp_path / "mimic.urdf"
    p.write_text(MY_ARM.replace(
        '<parent link="upper"/><child link="fore"/>',
        '<parent link="upper"/><child link="fore"/><mimic joint="shoulder" multiplier="1"/>',
    ))
    with pytest.raises(ModelError, match=r"'elbow' mimics 'shoulder'.*locked_joints"):
        pegasus.RobotModel.from_urdf(p, "tool")
    assert pegasus.RobotModel.from_urdf(p, "tool", locked_joints=["elbow"]).n == 1


def test_check_command(tmp_path):
    """pegasus check: exit 0 and 0 findings on the bundled URDF, exit 1 and 4 on the bad one."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["check", str(pegasus_urdf_path()), "--tip-frame", "spring_tip"]) == 0
    assert "0 finding(s); loads in pegasus: 3 joints" in out.getvalue()
    p = tmp_path / "bad.urdf"
    p.write_text(_bad_arm())
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["check", str(p)]) == 1
    assert "4 finding(s)" in out.getvalue()
    assert main(["check", str(tmp_path / "missing.urdf")]) == 2
