"""Robots from the zoo: grippers, floating bases, frames, continuous joints, reach, orientation."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import pegasus
from pegasus.control.reference import desired_configuration
from pegasus.errors import (
    AmbiguousFrame,
    FloatingBase,
    ForceUnreachable,
    ModelError,
    ModelWarning,
)
from pegasus.simulator import IntegratorOptions

UR5_Q0 = np.radians([0.0, -68.75, 85.94, -108.86, -89.95, 0.0])  # the ur5 scenario's posture
UR5_WALL = pegasus.Wall(point=(0.676, 0.0, 0.0), normal=(-1.0, 0.0, 0.0), stiffness=5000.0)


@pytest.fixture(scope="module")
def ur5():
    return pegasus.RobotModel.from_example_robot_data("ur5", "tool0")


def test_panda_fingers_are_locked_with_a_warning():
    """The Panda's fingers do not move its hand's TCP: locked, listed; kept when asked."""
    with pytest.warns(ModelWarning, match="panda_finger_joint1, panda_finger_joint2"):
        r = pegasus.RobotModel.from_example_robot_data("panda", "panda_hand_tcp")
    assert r.n == 7 and not any("finger" in j for j in r.joint_names)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelWarning)  # asked: no warning
        full = pegasus.RobotModel.from_example_robot_data(
            "panda", "panda_hand_tcp", lock_grippers=False
        )
        explicit = pegasus.RobotModel.from_example_robot_data(
            "panda", "panda_hand_tcp",
            locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
        )
    assert full.n == 9 and explicit.n == 7


def test_z1_gripper_joint_is_locked():
    """z1's jointGripper (named so, and off the stator's chain) is locked; 6 arm joints stay.

    Its tip 'gripperStator' is a link and a fixed joint of one name at one place: not
    ambiguous, the link's frame is used.
    """
    with pytest.warns(ModelWarning, match="jointGripper"):
        r = pegasus.RobotModel.from_example_robot_data("z1", "gripperStator")
    assert r.joint_names == [f"joint{i}" for i in range(1, 7)]


def test_floating_base_is_named_and_fixed_base_bolts_it():
    """solo12 has a free flyer: FloatingBase says so; fixed_base=True leaves its 12 joints."""
    with pytest.raises(FloatingBase, match="floating base.*fixed_base=True"):
        pegasus.RobotModel.from_example_robot_data("solo12", "FL_FOOT")
    r = pegasus.RobotModel.from_example_robot_data("solo12", "FL_FOOT", fixed_base=True,
                                                   lock_grippers=False)
    assert r.n == 12


AMBIGUOUS = """<robot name="amb">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"><inertial><mass value="0.1"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="side"><inertial><mass value="0.1"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="tool"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="tool" type="fixed"><parent link="l1"/><child link="side"/>
    <origin xyz="0 0.3 0"/></joint>
</robot>
"""


def test_ambiguous_frame_is_a_typed_error(tmp_path):
    """A link 'tool' and a joint 'tool' 0.58 m apart: AmbiguousFrame; 'tool@body' picks one."""
    p = tmp_path / "amb.urdf"
    p.write_text(AMBIGUOUS)
    with pytest.raises(AmbiguousFrame, match="tool@body") as err:
        pegasus.RobotModel.from_urdf(p, "tool", lock_grippers=False)
    assert isinstance(err.value, LookupError)
    r = pegasus.RobotModel.from_urdf(p, "tool@body")
    np.testing.assert_allclose(r.tip_position(np.zeros(r.n)), [0.5, 0.0, 0.0], atol=1e-15)
    r = pegasus.RobotModel.from_urdf(p, "tool@fixed", lock_grippers=False)
    np.testing.assert_allclose(r.tip_position(np.zeros(r.n)), [0.0, 0.3, 0.0], atol=1e-15)
    # locking j2 (off the chain of 'tool@fixed') needs Pinocchio's model reduction, which
    # refuses duplicate frame names: a typed error naming the way out, not a ValueError trace
    with pytest.warns(ModelWarning), pytest.raises(ModelError, match="lock_grippers=False"):
        pegasus.RobotModel.from_urdf(p, "tool@fixed")


@pytest.mark.slow
def test_force_unreachable_names_the_largest_reachable_force(ur5):
    """1e6 N on the UR5 scenario's wall: max_force F* is reachable at 0.999 F*, not at 1.01 F*.

    The bisection stops at 0.1 % of F*, so 0.999 F* is inside and 1.01 F* outside the
    reachable range (monotone along the wall normal here).
    """
    with pytest.raises(ForceUnreachable, match="largest force reachable there is") as err:
        desired_configuration(ur5, UR5_WALL, 1e6, q_init=UR5_Q0)
    f_max = err.value.max_force
    assert f_max is not None and 100.0 < f_max < 1e6
    desired_configuration(ur5, UR5_WALL, 0.999 * f_max, q_init=UR5_Q0)
    with pytest.raises(ForceUnreachable):
        desired_configuration(ur5, UR5_WALL, 1.01 * f_max, q_init=UR5_Q0)


def test_inverse_kinematics_can_keep_the_tool_orientation(ur5):
    """keep_orientation=True: R(q_d) = R(q0) to 1e-9 rad; without it the UR5 turns > 1 deg."""
    q_keep = desired_configuration(ur5, UR5_WALL, 20.0, q_init=UR5_Q0, keep_orientation=True)
    q_free = desired_configuration(ur5, UR5_WALL, 20.0, q_init=UR5_Q0)
    R0 = ur5.tip_rotation(UR5_Q0)
    assert np.linalg.norm(pin.log3(R0.T @ ur5.tip_rotation(q_keep))) < 1e-9
    assert np.linalg.norm(pin.log3(R0.T @ ur5.tip_rotation(q_free))) > np.radians(1.0)
    for q in (q_keep, q_free):  # both press 20 N / k into the wall
        assert UR5_WALL.gap(ur5.tip_position(q)) == pytest.approx(-20.0 / 5000.0, abs=1e-6)


def test_orientation_that_a_3dof_arm_cannot_keep_is_unreachable():
    """The Pegasus cannot hold its tool's orientation while reaching the wall: a typed error."""
    arm = pegasus.load_pegasus()
    with pytest.raises(ForceUnreachable, match="with the tool orientation kept"):
        desired_configuration(arm, pegasus.Wall.paper(0.45, 1000.0), 25.0,
                              q_init=np.radians([22.5, 45.0, 45.0]), keep_orientation=True)


@pytest.fixture(scope="module")
def kinova():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)  # its fingers are locked
        return pegasus.RobotModel.from_example_robot_data("kinova", "j2s6s200_end_effector")


def test_continuous_joints_are_angles(kinova):
    """Kinova (nq = 9, nv = 6 in Pinocchio): 6 angles; M, G, tip equal Pinocchio's at (cos, sin).

    Exact mapping, so to 1e-12 relative; a turn of 2 pi of a continuous joint changes nothing
    (to 1e-12 m); its limits are unbounded.
    """
    assert kinova.model.nq == 9 and kinova.n == 6
    cont = kinova.configuration.continuous
    assert cont == [0, 3, 5]
    assert all(np.isinf(kinova.joints[i].lower) and np.isinf(kinova.joints[i].upper)
               for i in cont)
    rng = np.random.default_rng(3)
    data = kinova.model.createData()
    for _ in range(5):
        q = rng.uniform(-3.0, 3.0, 6)
        q[[1, 2]] = rng.uniform(1.0, 5.0, 2)
        qp = pin.neutral(kinova.model)
        for j in range(1, kinova.model.njoints):
            jm = kinova.model.joints[j]
            if jm.nq == 2:
                qp[jm.idx_q:jm.idx_q + 2] = np.cos(q[jm.idx_v]), np.sin(q[jm.idx_v])
            else:
                qp[jm.idx_q] = q[jm.idx_v]
        M = pin.crba(kinova.model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(kinova.mass_matrix(q), M, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(kinova.gravity_torque(q),
                                   pin.computeGeneralizedGravity(kinova.model, data, qp),
                                   rtol=1e-12, atol=1e-12)
        turned = q.copy()
        turned[cont] += 2 * np.pi
        np.testing.assert_allclose(kinova.tip_position(turned), kinova.tip_position(q),
                                   atol=1e-12)
    np.testing.assert_array_equal(kinova.neutral(), np.zeros(6))


@pytest.mark.slow
def test_continuous_joints_in_the_compiled_path(kinova):
    """The Kinova pressing a floor: compiled and Python paths agree to 1e-9 rad (their tested
    agreement on every robot); one contact, no rebound."""
    q0 = np.radians([0.0, 180.0, 90.0, 0.0, 90.0, 0.0])
    wall = pegasus.Wall(point=kinova.tip_position(q0) - (0, 0, 0.05), normal=(0, 0, 1),
                        stiffness=5000.0)
    from pegasus.control.sliding_mode import SlidingModeController, default_gains

    q_d = desired_configuration(kinova, wall, 20.0, q_init=q0)
    gains, _ = default_gains(kinova, q_d, disturbance_bound=0.1)
    runs = {}
    for method in ("compiled", "reference"):
        ctrl = SlidingModeController(kinova, q_d, gains, wall=wall, mode="full")
        runs[method] = pegasus.simulate(kinova, q0=q0, duration=1.5, wall=wall, controller=ctrl,
                                        options=IntegratorOptions(method=method))
    assert runs["compiled"].info["method"] == "compiled"
    assert runs["compiled"].q.shape == runs["reference"].q.shape
    np.testing.assert_allclose(runs["compiled"].q, runs["reference"].q, atol=1e-9)
    m = runs["compiled"].metrics
    assert m["contacts"] == 1 and m["rebounds"] == 0


@pytest.mark.slow
def test_saved_result_rebuilds_a_fixed_base_robot_and_its_locked_grippers(tmp_path):
    """A result of solo12 loaded with fixed_base=True, and of the Panda with its fingers
    auto-locked, reloads with the same joints (the file records what the loader locked)."""
    solo = pegasus.RobotModel.from_example_robot_data("solo12", "FL_FOOT", fixed_base=True,
                                                      lock_grippers=False)
    with pytest.warns(pegasus.errors.ModelWarning):
        panda = pegasus.RobotModel.from_example_robot_data("panda", "panda_hand")
    assert solo.fixed_base and panda.locked_joints
    for robot in (solo, panda):
        lo = robot.model.lowerPositionLimit[: robot.n]
        hi = robot.model.upperPositionLimit[: robot.n]
        q0 = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
        res = pegasus.simulate(robot, q0=q0, duration=0.01, controller=None)
        path = res.save(tmp_path / f"{robot.name}.npz")
        back = pegasus.load_result(path)
        assert back.robot.joint_names == robot.joint_names
        assert back.robot.locked_joints == robot.locked_joints
        np.testing.assert_array_equal(back.q, res.q)
