"""Bad input reaches only typed pegasus.errors exceptions whose message names the fix."""

from __future__ import annotations

import numpy as np
import pytest

import pegasus
from pegasus import errors


def test_every_error_derives_from_the_root_and_a_builtin():
    """Each typed error is a PegasusError and a matching built-in exception."""
    assert issubclass(errors.ModelFileNotFound, FileNotFoundError)
    assert issubclass(errors.FrameNotFound, LookupError)
    for cls in (
        errors.ModelError,
        errors.ShapeError,
        errors.ParameterError,
        errors.ScenarioError,
        errors.ForceUnreachable,
        errors.HinfInfeasible,
    ):
        assert issubclass(cls, errors.PegasusError) and issubclass(cls, ValueError)
    assert issubclass(errors.SimulationDiverged, RuntimeError)


def test_missing_urdf(tmp_path):
    """A missing URDF path says so and what to pass."""
    with pytest.raises(errors.ModelFileNotFound, match="does not exist"):
        pegasus.RobotModel.from_urdf(tmp_path / "nope.urdf", "tip")


@pytest.mark.parametrize(
    "text, word",
    [
        ("<robot name='x'><link name='a'>", "well-formed"),
        ("<notarobot/>", "root"),
        ("<robot name='x'></robot>", "no <link>"),
        (
            "<robot name='r'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
            "<child link='b'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' "
            "velocity='1'/></joint><link name='b'><inertial><mass value='-1'/><inertia ixx='1' "
            "ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link></robot>",
            "mass",
        ),
        (
            "<robot name='r'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
            "<child link='b'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' "
            "velocity='1'/></joint><link name='b'><inertial><mass value='1'/><inertia ixx='-1' "
            "ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link></robot>",
            "semidefinite",
        ),
    ],
)
def test_malformed_urdf(tmp_path, text, word):
    """Broken XML, wrong root, no links, negative mass, indefinite inertia: ModelError."""
    p = tmp_path / "bad.urdf"
    p.write_text(text)
    with pytest.raises(errors.ModelError, match=word):
        pegasus.RobotModel.from_urdf(p, "b")


def test_unknown_tip_frame_lists_available_frames(slider_urdf):
    """FrameNotFound names the frame and lists the valid ones."""
    with pytest.raises(errors.FrameNotFound) as info:
        pegasus.RobotModel.from_urdf(slider_urdf, "hand")
    assert "'hand'" in str(info.value) and "tip" in info.value.available
    assert "tip_frame=" in str(info.value)


def test_unknown_example_robot():
    """An unknown example-robot-data name lists the known robots."""
    with pytest.raises(errors.ModelError, match="ur5"):
        pegasus.RobotModel.from_example_robot_data("not_a_robot", "tool0")


@pytest.mark.parametrize(
    "method, args",
    [
        ("mass_matrix", ([0.0, 0.0],)),
        ("coriolis_matrix", (np.zeros(3), np.zeros(4))),
        ("gravity_torque", (np.zeros((3, 3)),)),
        ("tip_position", ([0.0] * 5,)),
        ("tip_jacobian", (np.zeros(2),)),
        ("forward_dynamics", (np.zeros(3), np.zeros(3), np.zeros(2))),
    ],
)
def test_wrong_shape_names_expected_shape(pegasus_robot, method, args):
    """A wrong array shape raises ShapeError naming the expected (n,)."""
    with pytest.raises(errors.ShapeError, match=r"\(3,\)"):
        getattr(pegasus_robot, method)(*args)


def test_continuous_joints_load_and_floating_ones_are_named(tmp_path):
    """A continuous joint is one unlimited angle (nq = 2 in Pinocchio, n = 1 here); a URDF
    'floating' joint is a FloatingBase error that names the fix."""
    body = (
        "<link name='b'><inertial><mass value='1'/>"
        "<inertia ixx='1' ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link></robot>"
    )
    p = tmp_path / "c.urdf"
    p.write_text(
        "<robot name='r'><link name='a'/><joint name='j' type='continuous'><parent link='a'/>"
        "<child link='b'/><axis xyz='0 0 1'/></joint>" + body
    )
    r = pegasus.RobotModel.from_urdf(p, "b")
    assert r.model.nq == 2 and r.n == 1 and r.joints[0].lower == -np.inf
    p.write_text(
        "<robot name='r'><link name='a'/><joint name='j' type='floating'><parent link='a'/>"
        "<child link='b'/></joint>" + body
    )
    with pytest.raises(errors.FloatingBase, match="fixed_base=True"):
        pegasus.RobotModel.from_urdf(p, "b")
