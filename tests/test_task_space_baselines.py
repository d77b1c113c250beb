"""The impedance, admittance and parallel force/position baselines (compiled laws).

Closed loops on a 1-DOF slider (a prismatic joint along x pushing a spring wall, no gravity
along the joint) against their analytic responses, the paper scenario with each, bad input.
"""

from __future__ import annotations

import math
import warnings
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
    # state [q_prev, v_hat, e, e']; backward Euler at w Ts = 1e-3: a relative error of
    # about w Ts at the time scale 1 / w (a first-order method), within 2e-3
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


def test_parallel_closed_loop_is_its_third_order_linear_system(slider: RobotModel) -> None:
    """In contact: m x'' = K_p (x_d - x) - D x' + F_d + k_f e_F + k_i I - F, I' = e_F.

    e_F = F_d - F, F = k (x - x_w). From 1 mm into the wall at rest the loop stays in contact,
    so the slider follows this linear system exactly; its solution is exp(A t) x(0).
    """
    from scipy.linalg import expm

    Kp, D, kf, ki = 1000.0, 60.0, 0.2, 5.0
    x_d = X_WALL + F_D / K_WALL - 0.004  # a model wall 4 mm off: the integral must act
    ctrl = ParallelForcePositionController(slider, [x_d], NORMAL, position_stiffness=Kp,
                                           damping=D, force_ref=F_D, force_gain=kf,
                                           force_integral_gain=ki)
    x0 = X_WALL + 0.001
    r = pegasus.simulate(slider, q0=[x0], duration=1.0, wall=WALL, controller=ctrl,
                         control_rate=1e4, allow_initial_penetration=True,
                         force_sensor=ForceSensorSpec())  # ideal
    assert r.metrics["rebounds"] == 0 and np.all(r.contact_force > 0)
    # state y = (x - x_w, x', I): y' = A y + b
    k = K_WALL
    A = np.array([[0.0, 1.0, 0.0],
                  [-(Kp + (1 + kf) * k) / MASS, -D / MASS, ki / MASS],
                  [-k, 0.0, 0.0]])
    b = np.array([0.0, (Kp * (x_d - X_WALL) + (1 + kf) * F_D) / MASS, F_D])
    y_eq = np.linalg.solve(A, -b)
    exact = [y_eq + expm(A * t) @ (np.array([x0 - X_WALL, 0.0, 0.0]) - y_eq) for t in r.t]
    x_exact = X_WALL + np.array(exact)[:, 0]
    # zero-order hold at 10 kHz: a delay Ts / 2 = 5e-5 s on a loop of w ~ 35 rad/s moves the
    # response by w Ts / 2 = 0.2 % of the 13 mm swing; 1 % of it is allowed
    swing = float(np.max(np.abs(x_exact - x0)))
    assert np.max(np.abs(r.q[:, 0] - x_exact)) < 0.01 * swing
    assert abs(r.contact_force[-1] - F_D) < 0.01 * F_D  # the integral removed the offset


def test_admittance_force_follows_the_damper_time_constant(slider: RobotModel) -> None:
    """After contact, D_a e' = F_d - F with F = k_eff e: F -> F_d as 1 - exp(-t / tau).

    tau = D_a / k_eff, k_eff = k K_i / (k + K_i) (the wall and the inner loop in series).
    The inner loop (w_i = sqrt(K_i / m) = 39 rad/s) lags the reference by about
    2 zeta / w_i = 0.04 s; against tau = 0.33 s that is a force error of at most
    F_d (1 - exp(-0.04 / 0.33)) = 2.9 N at the start: 3.5 N is allowed, 0.1 N after 2 s.
    """
    Da, Ki, Di = 250.0, 3000.0, 2 * math.sqrt(3000.0 * MASS)
    ctrl = AdmittanceController(slider, [X_WALL + 0.01], NORMAL, mass=1.0, damping=Da,
                                stiffness=0.0, force_ref=F_D, inner_stiffness=Ki,
                                inner_damping=Di)
    r = _run(slider, ctrl, 3.0, rate=1e3, q0=X_WALL - 0.02)
    assert r.metrics["contacts"] == 1 and r.metrics["rebounds"] == 0
    t_c = r.metrics["first_impact_time_s"]
    # the reference walks at F_d / D_a; the inner loop tracks that ramp with a constant lag,
    # its start transient (1 + w_i t) exp(-w_i t) is 7e-4 after the 0.2 s approach
    assert r.metrics["impact_velocity_m_s"] == pytest.approx(F_D / Da, rel=0.01)
    tau = Da / (K_WALL * Ki / (K_WALL + Ki))
    after = r.t > t_c + 0.1
    model = F_D * (1 - np.exp(-(r.t[after] - t_c) / tau))
    assert np.max(np.abs(r.contact_force[after] - model)) < 3.5
    assert abs(r.contact_force[-1] - F_D) < 0.1


def test_impedance_approach_meets_the_wall_at_the_approach_speed(slider: RobotModel) -> None:
    """The reference moves at v_a with xdot_r = v_a: the tip tracks it and hits at v_a.

    The loop (zeta = 1, w = 50 rad/s) tracks a ramp with its velocity fed forward with no
    lag once the start transient (exp(-w t), gone after 0.2 s) has decayed; the tip starts
    20 mm before the wall (0.4 s at 0.05 m/s). Then F_r ramps with the reference's depth in
    the model wall and the force settles at F_d.
    """
    from pegasus.control.cartesian_gains import CartesianGains

    w, va = 50.0, 0.05
    gains = CartesianGains.isotropic(MASS * w**2, 2 * MASS * w)
    ctrl = ImpedanceController(slider, [X_WALL + F_D / K_WALL], NORMAL, gains=gains,
                               force_ref=F_D, approach_speed=va, model_wall=WALL)
    r = _run(slider, ctrl, 2.0, rate=1e3, q0=X_WALL - 0.02)
    assert r.metrics["contacts"] == 1 and r.metrics["rebounds"] == 0
    assert r.metrics["first_impact_time_s"] == pytest.approx(0.4, abs=0.01)
    v_impact = float(r.metrics["impact_velocity_m_s"])
    assert v_impact == pytest.approx(va, rel=0.02)
    assert abs(r.contact_force[-1] - F_D) < 0.01 * F_D


def _sampled_damping_modulus(b: float, mode: str, pole: float) -> float:
    """Largest |z| of the held damping loop with b = Ts D / m (cartesian_gains' derivation).

    Full state: z = 1 - b. Output feedback (v_k = p v_{k-1} + (1 - p)(x_k - x_{k-1}) / Ts):
    (z - 1)(z - p) + b (1 - p)(z + 1) / 2 = 0.
    """
    if mode == "full":
        return abs(1.0 - b)
    beta = b * (1 - pole) / 2
    return float(np.max(np.abs(np.roots([1.0, -(1 + pole - beta), pole + beta]))))


@pytest.mark.parametrize("mode", ["full", "output"])
def test_sampled_damping_limit_is_two_mass_over_ts(slider: RobotModel, mode: str) -> None:
    """Held damping -D xdot_k on a mass m is stable iff b = Ts D / m < 2, in both modes.

    2 m / Ts = 4000 N s/m at 1 kHz on 2 kg. At b = 0.95 x 2 the speed decays at the
    predicted modulus (full state |1 - b| = 0.9 per sample; output feedback, filter pole
    p = exp(-300 Ts), 0.9935), at b = 1.05 x 2 it grows (1.1; 1.0065) until
    SimulationDiverged (speed above 1e3 m/s). The decay is checked against rho^N within a
    factor 3 (the filter's start transient, and the envelope's phase at the last sample).
    """
    from pegasus.control.cartesian_gains import sampled_damping_number
    from pegasus.errors import SimulationDiverged

    rate, limit, v0 = 1e3, 2 * MASS * 1e3, 0.2
    pole = math.exp(-300.0 / rate)
    assert sampled_damping_number(slider, [0.0], limit * np.eye(3), 1 / rate) == \
        pytest.approx(2.0, rel=1e-12)

    def run(d: float, duration: float):
        ctrl = ImpedanceController(slider, [-0.3], NORMAL, stiffness_normal=0.0,
                                   stiffness_tangent=0.0, damping_normal=d,
                                   damping_tangent=d, mode=mode)
        return pegasus.simulate(slider, q0=[-0.3], v0=[v0], duration=duration, wall=WALL,
                                controller=ctrl, control_rate=rate)

    rho_in = _sampled_damping_modulus(0.95 * 2, mode, pole)
    rho_out = _sampled_damping_modulus(1.05 * 2, mode, pole)
    assert rho_in < 1 < rho_out
    inside = run(0.95 * limit, 0.6)
    late = inside.t > 0.5
    bound = v0 * rho_in ** (0.5 * rate)
    assert bound / 3 < np.max(np.abs(inside.v[late])) < 3 * bound
    n_div = math.log(1e3 / v0) / math.log(rho_out)  # samples to reach max_speed
    with pytest.raises(SimulationDiverged):
        run(1.05 * limit, 1.5 * n_div / rate)


def test_scenario_damping_beyond_the_sampled_limit_names_the_key() -> None:
    """60 N s/m on the Pegasus: max eig(Ts J M^-1 J^T D) = 60 Ts lambda_max.

    lambda_max = 13.1 1/kg at q_d, 22.0 at Table 2's start: at 250 Hz 3.1 at q_d (an
    error), at 500 Hz 1.6 at q_d but 2.6 at the start (a warning), at 1 kHz 1.3 (fine).
    """
    from pegasus.errors import SampledDampingWarning
    from pegasus.scenario import build

    sc = pegasus.paper_scenario().replace(**{
        "simulation.control_rate_hz": 250.0, "controller.impedance_damping_normal_N_s_m": 60.0,
        "controller.impedance_damping_tangent_N_s_m": 60.0})
    with pytest.raises(ScenarioError, match="controller.impedance_damping_normal_N_s_m = 60"):
        build(sc, controller="impedance")
    with pytest.warns(SampledDampingWarning, match="at the initial posture"):
        build(sc.replace(**{"simulation.control_rate_hz": 500.0}), controller="impedance")
    ok = sc.replace(**{"simulation.control_rate_hz": 1000.0})
    with warnings.catch_warnings():
        warnings.simplefilter("error", SampledDampingWarning)
        assert build(ok, controller="impedance").controller.gains.damping[0, 0] == 60.0


@pytest.mark.parametrize("key,value", [
    ("impedance_damping_ratio", -1.0), ("impedance_bandwidth_rad_s", 0.0),
    ("admittance_inner_bandwidth_rad_s", -5.0), ("parallel_damping_ratio", float("nan")),
    ("parallel_approach_speed_m_s", -0.1), ("impedance_approach_speed_m_s", -0.1),
])
def test_bad_ratio_bandwidth_and_speed_keys_name_the_key(key: str, value: float) -> None:
    """A negative, zero (bandwidth) or NaN value is a ScenarioError naming the key."""
    data = {"controller": {"kind": "impedance", key: value}}
    with pytest.raises(ScenarioError, match=key):
        Scenario.from_dict(data).validate()


def test_half_a_raw_pair_is_a_scenario_error() -> None:
    from pegasus.scenario import build

    sc = pegasus.paper_scenario().replace(
        **{"controller.impedance_stiffness_normal_N_m": 800.0})
    with pytest.raises(ScenarioError, match="impedance_stiffness_tangent_N_m"):
        build(sc, controller="impedance")


def test_bandwidth_gains_are_the_apparent_mass_design() -> None:
    """By default K = w^2 Lambda(q_d), D = 2 zeta w Lambda(q_d) (decoupled along n).

    N/m keys take precedence; a ratio on a raw K gives Lambda^-1 D the eigenvalues
    2 zeta sqrt(K / Lambda_i) before the decoupling.
    """
    from pegasus.control.cartesian_gains import apparent_mass, damping_for_ratio, decouple
    from pegasus.scenario import build

    s = build(pegasus.paper_scenario(), controller="parallel")
    lam = apparent_mass(s.robot, s.q_d)
    c = s.scenario.controller
    w, z = c.parallel_bandwidth_rad_s, c.parallel_damping_ratio
    n = s.wall.n
    np.testing.assert_allclose(s.controller.gains.stiffness, decouple(w**2 * lam, n),
                               rtol=1e-12)
    # D comes through the matrix square roots of damping_for_ratio: rounding of 1e-15 N s/m
    np.testing.assert_allclose(s.controller.gains.damping, decouple(2 * z * w * lam, n),
                               rtol=1e-9, atol=1e-9)
    assert n @ s.controller.gains.stiffness @ n == pytest.approx(w**2 * (n @ lam @ n))
    t = np.cross(n, [0.0, 1.0, 0.0])
    assert abs(t @ s.controller.gains.stiffness @ n) < 1e-9  # no normal-tangent coupling
    raw = build(pegasus.paper_scenario().replace(
        **{"controller.parallel_stiffness_N_m": 700.0}), controller="parallel")
    np.testing.assert_allclose(raw.controller.gains.stiffness, 700.0 * np.eye(3), atol=1e-12)
    # the damping ratio on that K: Lambda^-1 D has eigenvalues 2 zeta sqrt(K / Lambda_i)
    d_ratio = damping_for_ratio(lam, 700.0 * np.eye(3), z)
    np.testing.assert_allclose(raw.controller.gains.damping, decouple(d_ratio, n), rtol=1e-9,
                               atol=1e-9)
    ev = np.sort(np.real(np.linalg.eigvals(np.linalg.inv(lam) @ d_ratio)))
    ev_k = np.sort(np.linalg.eigvalsh(np.linalg.inv(lam)))
    np.testing.assert_allclose(ev, 2 * z * np.sqrt(700.0 * ev_k), rtol=1e-9)


def test_cartesian_gains_reject_an_indefinite_matrix() -> None:
    from pegasus.control.cartesian_gains import CartesianGains

    with pytest.raises(ParameterError, match="positive semi-definite"):
        CartesianGains(np.diag([1.0, -1.0, 1.0]), np.eye(3))
