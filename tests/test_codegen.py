"""The generated chain dynamics (`pegasus.integration.codegen`) against Pinocchio and against
the generic compiled kernels, on the shipped robots and on a chain with skewed axes, rotated
placements and full inertia tensors (the general branches of the generator).

Tolerances: the generated code evaluates the same equations as Pinocchio's `aba` and frame
kinematics with the model constants folded, i.e. in a different summation order; over random
states with |q|, |v| <= 2 and torques ~ 1 the accelerations (up to ~1e3 rad/s^2 for the light
Pegasus links) agree to 1e-9 relative and positions to 1e-14 m. Closed loops agree with the
generic kernels to the same 1e-9 as the other fast paths (tests/test_fast_path.py).
"""

from __future__ import annotations

import ctypes

import numpy as np
import pinocchio as pin
import pytest

import pegasus
from pegasus import IntegratorOptions, Wall
from pegasus.integration import codegen
from pegasus.integration import kernels as K
from pegasus.integration.kernel_params import _kernel_params
from pegasus.integration.plant import _Plant
from pegasus.scenario import paper_scenario, run_scenario

pytestmark = pytest.mark.skipif(not K.numba_available(), reason="numba not installed")

ACC_RTOL = 1e-9
POS_ATOL = 1e-12


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


# A 4-joint chain that exercises what the shipped robots do not: revolute and prismatic axes
# along no coordinate axis, rotated joint placements (rpy) and full inertia tensors.
SKEWED_URDF = """<?xml version="1.0"?>
<robot name="skewed">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0.05 -0.02 0.1" rpy="0.3 -0.2 0.5"/>
    <axis xyz="0 0.6 0.8"/><limit lower="-3" upper="3" effort="50" velocity="10"/>
  </joint>
  <link name="l1"><inertial><origin xyz="0.1 0.02 -0.01" rpy="0.1 0.2 0.3"/><mass value="1.3"/>
    <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.025"/>
  </inertial></link>
  <joint name="j2" type="prismatic">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0.01 0" rpy="-0.4 0.1 0"/>
    <axis xyz="0.48 0.6 0.64"/><limit lower="-1" upper="1" effort="50" velocity="10"/>
  </joint>
  <link name="l2"><inertial><origin xyz="0.05 0 0.03"/><mass value="0.8"/>
    <inertia ixx="0.004" ixy="0.0002" ixz="0" iyy="0.005" iyz="-0.0003" izz="0.006"/>
  </inertial></link>
  <joint name="j3" type="revolute">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.15 0 0.02" rpy="0 0.7 -0.3"/>
    <axis xyz="-1 0 0"/><limit lower="-3" upper="3" effort="50" velocity="10"/>
  </joint>
  <link name="l3"><inertial><origin xyz="0.12 0.01 0"/><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0.0001" iyy="0.003" iyz="0" izz="0.003"/>
  </inertial></link>
  <joint name="j4" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0.2 0 0" rpy="0.2 0 0"/>
    <axis xyz="0.8 0 -0.6"/><limit lower="-3" upper="3" effort="50" velocity="10"/>
  </joint>
  <link name="l4"><inertial><origin xyz="0.05 0 0"/><mass value="0.3"/>
    <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0008" iyz="0" izz="0.0008"/>
  </inertial></link>
  <joint name="tip_joint" type="fixed">
    <parent link="l4"/><child link="tip"/><origin xyz="0.1 0.02 -0.01"/>
  </joint>
  <link name="tip"/>
</robot>
"""


def _robots(pegasus_robot, slider_urdf, tmp_path=None):
    skewed = None
    if tmp_path is not None:
        path = tmp_path / "skewed.urdf"
        path.write_text(SKEWED_URDF)
        skewed = pegasus.RobotModel.from_urdf(path, "tip")
    return {
        "skewed": skewed,
        "pegasus": pegasus_robot,
        "ur5": pegasus.RobotModel.from_example_robot_data("ur5", "tool0"),
        "panda": pegasus.RobotModel.from_example_robot_data(
            "panda", "panda_hand_tcp",
            locked_joints=("panda_finger_joint1", "panda_finger_joint2")),
        "slider": pegasus.RobotModel.from_urdf(slider_urdf, "tip"),
    }


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pegasus", "ur5", "panda", "slider", "skewed"])
def test_generated_chain_matches_pinocchio(pegasus_robot, slider_urdf, rng, tmp_path, name):
    """Accelerations (pin.aba with the wall's J^T n F), gap, force and tip position."""
    robot = _robots(pegasus_robot, slider_urdf, tmp_path)[name]
    m, d, n = robot.model, robot.model.createData(), robot.n
    qs = rng.uniform(-1.0, 1.0, (60, n)) + pin.neutral(m)
    xs = []
    for q in qs:
        pin.framesForwardKinematics(m, d, q)
        xs.append(d.oMf[robot.tip_frame_id].translation[0])
    # a wall x = median of the tips, normal -x: about half of the states push into it
    point = (float(np.median(xs)), 0.0, 0.0)
    wall = Wall(point=point, normal=(-1.0, 0.0, 0.0), stiffness=3000.0, damping=4.0)
    plant = _Plant(robot, wall, None, None, None)
    P = _kernel_params(plant, generated=True)
    assert P is not None and P.generated
    fn = codegen.chain_dynamics(P)
    assert P.chain_address == fn.address != 0
    Pk = _kernel_params(plant, generated=False)
    kern = K._compiled()
    mf, mode = P.chain_constants, np.zeros(1)
    fid = plant.fid
    n_contact = 0
    for q in qs:
        v = rng.uniform(-2.0, 2.0, n)
        tau = rng.normal(size=n)
        a, info = np.zeros(n), np.zeros(5)
        mode[0] = 1.0
        fn.ctypes(_ptr(q), _ptr(v), _ptr(tau), _ptr(mf), _ptr(mode), _ptr(a), _ptr(info))
        pin.framesForwardKinematics(m, d, q)
        tip = d.oMf[fid].translation.copy()
        g = float(np.dot(wall.normal, tip - np.asarray(wall.point)))
        J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, n)[:3]
        F, tc = 0.0, np.zeros(n)
        if g < 0:
            F = max(0.0, -wall.stiffness * g - wall.damping * float(np.dot(wall.normal, J @ v)))
            tc = F * J.T @ np.asarray(wall.normal)
            n_contact += F > 0
        a_ref = pin.aba(m, d, q, v, tau + tc)
        np.testing.assert_allclose(a, a_ref, rtol=ACC_RTOL, atol=ACC_RTOL * np.abs(a_ref).max())
        # the generic recursive kernels on the same state (the path without generated code)
        a_k, tau_k = np.zeros(n), tau.copy()
        kern["_k_fk"](Pk, q)
        g_k, F_k = kern["_k_contact_u"](Pk, q, v, tau_k)
        kern["_k_aba"](Pk, q, v, tau_k, a_k)
        np.testing.assert_allclose(a_k, a_ref, rtol=ACC_RTOL,
                                   atol=ACC_RTOL * np.abs(a_ref).max())
        assert g_k == pytest.approx(g, abs=POS_ATOL) and F_k == pytest.approx(F, abs=1e-9)
        np.testing.assert_allclose(info[2:5], tip, atol=POS_ATOL, rtol=0)
        assert info[0] == pytest.approx(g, abs=POS_ATOL)
        assert info[1] == pytest.approx(F, rel=1e-9, abs=1e-9)
        # kinematics only: the same sample information, accelerations untouched
        a2, info2 = np.full(n, 7.0), np.zeros(5)
        mode[0] = 0.0
        fn.ctypes(_ptr(q), _ptr(v), _ptr(tau), _ptr(mf), _ptr(mode), _ptr(a2), _ptr(info2))
        assert np.all(a2 == 7.0) and np.array_equal(info, info2)
    assert n_contact >= 5  # the contact branch was exercised


def test_generated_source_folds_constants(pegasus_robot):
    """The Pegasus arm's code is small: its zero inertia entries and unit axes are folded."""
    plant = _Plant(pegasus_robot, Wall.paper(0.45, 1000.0), None, None, None)
    P = _kernel_params(plant)
    src = codegen.chain_source(P)
    assert "math.cos(q[0])" in src and "math.sin(q[2])" in src
    assert src.count("\n") < 400  # the generic algorithm unrolled without folding: > 1500
    assert codegen.chain_source(P) == src  # deterministic (the cache key is its hash)


def test_generated_chain_cached_on_disk(pegasus_robot, tmp_path, monkeypatch):
    """The source lands in PEGASUS_CACHE_DIR under its hash; a new P reuses the function."""
    monkeypatch.setenv("PEGASUS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(codegen, "_FUNCTIONS", {})
    plant = _Plant(pegasus_robot, None, None, None, None)
    P1 = _kernel_params(plant, generated=True)
    files = list((tmp_path / "chains").glob("chain_*.py"))
    assert len(files) == 1 and files[0].read_text() == codegen.chain_source(P1)
    P2 = _kernel_params(plant, generated=True)
    assert P2.chain_address == P1.chain_address != 0
    assert _kernel_params(plant).chain_address == 0  # the generic kernels: no chain function


def _paper(generated, mode="output", duration=0.5):
    """The bundled paper scenario through the compiled path, generated dynamics on or off."""
    opts = IntegratorOptions(method="compiled", generated_dynamics=generated)
    return run_scenario(paper_scenario(), mode=mode, duration=duration, options=opts).result


@pytest.mark.parametrize("mode", ["output", "full"])
def test_closed_loop_generated_matches_generic(mode):
    """The paper's loop through the contact: generated vs generic kernels (1e-9, same steps)."""
    a = _paper(True, mode)
    b = _paper(False, mode)
    assert len(a.onsets) == len(b.onsets) >= 1
    np.testing.assert_allclose(a.t, b.t, atol=1e-9, rtol=0)
    for name in ("q", "v", "friction_state", "tau"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-9, rtol=0)
    np.testing.assert_allclose(a.contact_force, b.contact_force, atol=1e-6, rtol=0)
    for ea, eb in zip(a.events, b.events, strict=True):
        assert ea.kind == eb.kind and abs(ea.time - eb.time) < 1e-9
    assert a.info["steps"] == b.info["steps"]


def test_generation_failure_falls_back_to_the_generic_kernels(monkeypatch, caplog):
    """If the chain cannot be generated or compiled, the run uses the generic kernels (with a
    warning that says how to fix or silence it) and gives the same result to rounding."""
    def broken(P):
        raise OSError("read-only file system")

    monkeypatch.setattr(codegen, "chain_dynamics", broken)
    with caplog.at_level("WARNING"):
        a = _paper(True, duration=0.2)
    assert "generic kernels" in caplog.text and "PEGASUS_CACHE_DIR" in caplog.text
    b = _paper(False, duration=0.2)
    np.testing.assert_array_equal(a.q, b.q)
