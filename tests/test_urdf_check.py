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
    """Inverted limits are a ModelError naming the joint and both fixes; with that joint
    locked the bad arm loads (Pinocchio accepts it) with one ModelWarning per other finding."""
    p = tmp_path / "bad.urdf"
    p.write_text(_bad_arm())
    fixes = r"'shoulder' has inverted limits.*locked_joints=\['shoulder'\]"
    with pytest.raises(ModelError, match=fixes):
        pegasus.RobotModel.from_urdf(p, "tool")
    with pytest.warns(ModelWarning) as rec:
        pegasus.RobotModel.from_urdf(p, "tool", locked_joints=["shoulder"])
    text = " ".join(str(w.message) for w in rec)
    for what in ("triangle inequality", "mass 0 kg", "meshes/tool.stl"):
        assert what in text


def test_equal_limits_are_an_error(tmp_path):
    """lower == upper: the joint cannot move, so controlling it is an error, not a warning."""
    p = tmp_path / "equal.urdf"
    text = _bad_arm()
    import re as _re
    text = _re.sub(r'(<joint name="shoulder".*?<limit[^>]*lower=")([^"]*)("[^>]*upper=")([^"]*)"',
                   r'\g<1>0.5\g<3>0.5"', text, count=1, flags=_re.S)
    p.write_text(text)
    with pytest.raises(ModelError, match="equal limits"):
        pegasus.RobotModel.from_urdf(p, "tool")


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


def _old_pegasus_urdf() -> str:
    """The bundled URDF with the inertias it had before the fix: waist (0, 0, I1) and 0 kg,
    axial moments 0 (what MuJoCo refused)."""
    text = pegasus_urdf_path().read_text()
    old = text.replace(
        '<mass value="0.1"/>\n      <inertia ixx="0.000243" ixy="0" ixz="0" iyy="0.000243"',
        '<mass value="0.0"/>\n      <inertia ixx="0.0" ixy="0" ixz="0" iyy="0.0"',
    ).replace('ixx="1e-12"', 'ixx="0.0"')
    assert old.count('ixx="0.0"') == 3 and '<mass value="0.0"/>' in old
    return old


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["output", "full"])
def test_inertia_fix_leaves_the_paper_run_unchanged(tmp_path, monkeypatch, mode):
    """The paper's 10 s run with the old and the fixed inertias: the same events and rows,
    q within 1e-9 rad and the final force within 1e-8 N (the integrator paths' agreement;
    measured: 5.5e-11 rad and 2.8e-10 N). Only izz of the waist and a 1e-12 kg m^2 axial
    moment differ, which cannot move the trajectories beyond rounding and tolerance."""
    from pegasus.dynamics import pegasus_arm
    from pegasus.scenario import paper_scenario, run_scenario

    new = run_scenario(paper_scenario(), mode=mode)
    old_path = tmp_path / "pegasus_old.urdf"
    old_path.write_text(_old_pegasus_urdf())
    monkeypatch.setattr(pegasus_arm, "pegasus_urdf_path", lambda: old_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)  # the old file's findings
        old = run_scenario(paper_scenario(), mode=mode)
    assert old.setup.robot.link_masses["waist"] == 0.0  # the old file was used
    assert new.setup.robot.link_masses["waist"] == 0.1
    assert [e.kind for e in old.result.events] == [e.kind for e in new.result.events]
    for a, b in zip(old.result.events, new.result.events, strict=True):
        assert abs(a.time - b.time) < 1e-9
    assert old.result.q.shape == new.result.q.shape
    np.testing.assert_allclose(old.result.q, new.result.q, rtol=0, atol=1e-9)
    assert abs(old.metrics["final_force_N"] - new.metrics["final_force_N"]) < 1e-8
