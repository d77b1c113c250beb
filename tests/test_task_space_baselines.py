"""The impedance, admittance and parallel force/position baselines (compiled laws).

Closed loops on a 1-DOF slider (a prismatic joint along x pushing a spring wall, no gravity
along the joint) against their analytic responses, the paper scenario with each, bad input.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import pegasus
from pegasus.control.admittance import AdmittanceController
from pegasus.control.base import Measurement
from pegasus.control.impedance import ImpedanceController
from pegasus.control.parallel import ParallelForcePositionController
from pegasus.dynamics import RobotModel, Wall
from pegasus.dynamics.force_sensor import ForceSensorSpec
from pegasus.errors import ParameterError, ScenarioError
from pegasus.scenario import Scenario, run_scenario

MASS = 2.0  # slider mass [kg]
K_WALL = 1000.0  # [N/m]
X_WALL = 0.05  # wall plane x [m], normal -x (the slider pushes along +x)
F_D = 25.0
SLIDER = f"""<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <joint name="slide" type="prismatic">
    <parent link="base"/><child link="cart"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="500" velocity="10"/>
  </joint>
  <link name="cart"><inertial><mass value="{MASS}"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="tip_joint" type="fixed"><parent link="cart"/><child link="tip"/></joint>
  <link name="tip"/>
</robot>
"""
NORMAL = np.array([-1.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def slider(tmp_path_factory: pytest.TempPathFactory) -> RobotModel:
    path = Path(tmp_path_factory.mktemp("slider")) / "slider.urdf"
    path.write_text(SLIDER)
    return RobotModel.from_urdf(str(path), "tip")


WALL = Wall(point=(X_WALL, 0.0, 0.0), normal=tuple(NORMAL), stiffness=K_WALL)


def _run(robot: RobotModel, ctrl, duration: float, rate: float = 1e4, q0: float = X_WALL):
    return pegasus.simulate(robot, q0=[q0], duration=duration, wall=WALL, controller=ctrl,
                            control_rate=rate, force_sensor=ForceSensorSpec())  # ideal


def test_impedance_is_the_second_order_system_of_k_d_and_the_wall(slider: RobotModel) -> None:
    """m x'' + D x' + (K + k)(x - x_d) = 0 from rest at the wall: x_d = x_w + F_d / k."""
    K, zeta = 1000.0, 0.5
    w = math.sqrt((K + K_WALL) / MASS)
    D = 2 * zeta * w * MASS
    x_d = X_WALL + F_D / K_WALL
    ctrl = ImpedanceController(slider, [x_d], NORMAL, stiffness_normal=K, stiffness_tangent=K,
                               damping_normal=D, damping_tangent=D, force_ref=F_D)
    r = _run(slider, ctrl, 0.4)
    t, x = r.t, r.q[:, 0]
    wd = w * math.sqrt(1 - zeta**2)
    e0 = X_WALL - x_d
    exact = x_d + e0 * np.exp(-zeta * w * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    # zero-order hold at 10 kHz: a delay Ts/2 = 5e-5 s, w Ts / 2 = 1.6e-3 of |e0| = 25 mm
    assert np.max(np.abs(x - exact)) < 0.01 * abs(e0)
    assert abs(r.contact_force[-1] - F_D) < 0.05  # envelope 25 N exp(-15.8 * 0.4) = 0.045 N


def test_parallel_force_integral_removes_a_wall_error(slider: RobotModel) -> None:
    """Parallel control: F = F_d with x_d 10 mm short; without the integral the static balance."""
    x_d = X_WALL + F_D / K_WALL - 0.010  # the model's wall 10 mm nearer than the true one
    common = dict(position_stiffness=1000.0, damping=60.0, force_ref=F_D, force_gain=0.2)
    ctrl = ParallelForcePositionController(slider, [x_d], NORMAL, force_integral_gain=5.0,
                                           **common)
    r = _run(slider, ctrl, 4.0, rate=1e3)
    assert abs(r.contact_force[-1] - F_D) < 0.01 * F_D / 100  # 0.01 % of F_d
    ctrl0 = ParallelForcePositionController(slider, [x_d], NORMAL, force_integral_gain=0.0,
                                            **common)
    r0 = _run(slider, ctrl0, 2.0, rate=1e3)
    # Kp (x_d - x) + F_d + kf (F_d - F) = F = k (x - x_w): solve for F
    Kp, kf = 1000.0, 0.2
    x = (Kp * x_d + (1 + kf) * F_D + (1 + kf) * K_WALL * X_WALL) / (Kp + (1 + kf) * K_WALL)
    assert r0.contact_force[-1] == pytest.approx(K_WALL * (x - X_WALL), rel=1e-4)
    assert r0.contact_force[-1] < F_D - 3.0  # the bias the integral removes


def test_admittance_virtual_dynamics_and_zero_force_error(slider: RobotModel) -> None:
    """e obeys M e'' + D e' + K e = F_d - F; closed loop (K = 0): F -> F_d with x_d off."""
    Ma, Da, Ka = 1.0, 20.0, 100.0  # critically damped, w = 10 rad/s
    ctrl = AdmittanceController(slider, [X_WALL], NORMAL, mass=Ma, damping=Da, stiffness=Ka,
                                force_ref=F_D, inner_stiffness=1e3, inner_damping=10.0)
    ts, F = 1e-4, 5.0
    m = Measurement(0.0, np.array([0.0]), np.zeros(1), np.zeros(1), F * NORMAL, ts)
    ctrl.reset(m)
    for _ in range(5000):
        ctrl.torque(m)
    t = 0.5
    exact = (F_D - F) / Ka * (1 - (1 + 10 * t) * math.exp(-10 * t))
    # state [q_prev, v_hat, e, e']; semi-implicit Euler at w Ts = 1e-3
    assert ctrl.state[2] == pytest.approx(exact, rel=2e-3)
    closed = AdmittanceController(slider, [X_WALL + 0.01], NORMAL, mass=1.0, damping=500.0,
                                  stiffness=0.0, force_ref=F_D, inner_stiffness=3000.0,
                                  inner_damping=80.0)
    r = _run(slider, closed, 5.0, rate=1e3, q0=X_WALL - 0.01)
    assert np.all(np.isfinite(r.q))
    # contact after 10 mm at F_d / D_a = 0.05 m/s (0.2 s), then D_a e' = F_d - k_eff e with
    # k_eff = k K_i / (k + K_i) = 750 N/m: tau = 0.67 s, 25 N exp(-4.8 / 0.67) = 0.02 N left
    assert abs(r.contact_force[-1] - F_D) < 0.03


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["impedance", "admittance", "parallel"])
def test_paper_scenario_with_each_baseline(kind: str) -> None:
    """The paper's arm (output feedback, friction, w1) ends near F_d without diverging."""
    run = run_scenario(pegasus.paper_scenario(), controller=kind)
    assert run.error is None
    assert run.result.info["controller"] == "compiled"  # the law ran in the compiled loop
    assert abs(run.metrics["final_force_N"] - F_D) < 0.5  # 2 %: impedance has no force loop


def test_negative_gain_is_a_parameter_error(slider: RobotModel) -> None:
    with pytest.raises(ParameterError, match="stiffness_normal"):
        ImpedanceController(slider, [X_WALL], NORMAL, stiffness_normal=-1.0,
                            stiffness_tangent=1.0, damping_normal=1.0, damping_tangent=1.0)
    with pytest.raises(ParameterError, match="damping"):
        AdmittanceController(slider, [X_WALL], NORMAL, mass=1.0, damping=0.0, stiffness=0.0,
                             force_ref=F_D, inner_stiffness=1e3, inner_damping=1.0)


def test_negative_scenario_gain_names_the_key() -> None:
    data = {"controller": {"kind": "parallel", "parallel_force_integral_gain_1_s": -2.0}}
    with pytest.raises(ScenarioError, match="controller.parallel_force_integral_gain_1_s"):
        Scenario.from_dict(data).validate()
