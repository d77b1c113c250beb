"""Rigid-body properties of RobotModel: M, C, G, RNEA/ABA, tip kinematics, coordinates."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import FD_RTOL, MACHINE, random_configurations

import pegasus
from pegasus.dynamics.pegasus_arm import TABLE1, paper_tip_position

ROBOTS = ["pegasus", "pegasus-urdf", "ur5", "panda"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    name = request.param
    if name == "pegasus":
        return pegasus.load_pegasus()
    if name == "pegasus-urdf":
        return pegasus.load_pegasus(coordinates="urdf")
    tip = {"ur5": "tool0", "panda": "panda_hand_tcp"}[name]
    return pegasus.RobotModel.from_example_robot_data(name, tip)


def test_mass_matrix_symmetric_positive_definite(robot, rng):
    """M(q) = M(q)^T and all eigenvalues > 0 at sampled q (to machine precision)."""
    for q in random_configurations(robot, rng):
        M = robot.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, atol=MACHINE)
        assert np.linalg.eigvalsh(M).min() > 0


def test_mdot_minus_2c_is_skew_symmetric(robot, rng):
    """dM/dt - 2C(q, v) is skew-symmetric; dM/dt by central differences along v.

    Tolerance FD_RTOL relative to max|dM/dt| (central differences, h = 1e-6 s).
    """
    h = 1e-6
    for q in random_configurations(robot, rng, 10):
        v = rng.normal(size=robot.n)
        Mdot = (robot.mass_matrix(q + h * v) - robot.mass_matrix(q - h * v)) / (2 * h)
        N = Mdot - 2 * robot.coriolis_matrix(q, v)
        scale = max(1.0, np.abs(Mdot).max())
        np.testing.assert_allclose(N + N.T, 0, atol=FD_RTOL * scale)


def test_coriolis_matrix_times_v_is_rnea_velocity_term(robot, rng):
    """C(q, v) v + G(q) equals RNEA(q, v, 0) (two Pinocchio algorithms, 1e-10 absolute)."""
    for q in random_configurations(robot, rng, 10):
        v = rng.normal(size=robot.n)
        lhs = robot.coriolis_matrix(q, v) @ v + robot.gravity_torque(q)
        np.testing.assert_allclose(lhs, robot.nonlinear_effects(q, v), atol=1e-10)


def test_gravity_is_gradient_of_potential(robot, rng):
    """G(q) = dU/dq by central differences (FD_RTOL relative to max|G|)."""
    h = 1e-6
    for q in random_configurations(robot, rng, 10):
        grad = np.array(
            [
                (robot.potential_energy(q + h * e) - robot.potential_energy(q - h * e)) / (2 * h)
                for e in np.eye(robot.n)
            ]
        )
        G = robot.gravity_torque(q)
        np.testing.assert_allclose(grad, G, atol=FD_RTOL * max(1.0, np.abs(G).max()))


def test_forward_dynamics_inverts_rnea(robot, rng):
    """ABA(q, v, RNEA(q, v, a)) = a (1e-8 relative: two O(n) recursions in double)."""
    for q in random_configurations(robot, rng, 10):
        v, a = rng.normal(size=robot.n), rng.normal(size=robot.n)
        tau = robot.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau), a, rtol=1e-8, atol=1e-8)


def test_forward_dynamics_matches_mass_matrix_solve(robot, rng):
    """ABA equals M^-1 (tau + J^T f - C v - G) with a tip force (1e-8 relative)."""
    for q in random_configurations(robot, rng, 5):
        v, tau, f = (
            rng.normal(size=robot.n),
            rng.normal(size=robot.n),
            rng.normal(size=3),
        )
        rhs = tau + robot.tip_jacobian(q).T @ f - robot.nonlinear_effects(q, v)
        a = np.linalg.solve(robot.mass_matrix(q), rhs)
        np.testing.assert_allclose(
            robot.forward_dynamics(q, v, tau, tip_force=f), a, rtol=1e-8, atol=1e-8
        )


def test_tip_jacobian_is_derivative_of_tip_position(robot, rng):
    """J(q) = d p_tip / dq by central differences (1e-7 absolute, h = 1e-6 rad)."""
    h = 1e-6
    for q in random_configurations(robot, rng, 5):
        J = robot.tip_jacobian(q)
        assert J.shape == (3, robot.n)
        Jfd = np.column_stack(
            [
                (robot.tip_position(q + h * e) - robot.tip_position(q - h * e)) / (2 * h)
                for e in np.eye(robot.n)
            ]
        )
        np.testing.assert_allclose(J, Jfd, atol=1e-7)


# ------------------------------------------------------------------ Pegasus specifics
def test_pegasus_tip_matches_paper_formulas(pegasus_robot, rng):
    """x_r, y_r, z_r of Section 2 with absolute q3 (notes E5), to 1e-12 m."""
    for q in rng.uniform(-np.pi, np.pi, size=(200, 3)):
        np.testing.assert_allclose(
            pegasus_robot.tip_position(q), paper_tip_position(q), atol=MACHINE, rtol=0
        )


def _analytic_pegasus(q, qd, p=TABLE1):
    """Independent Lagrangian model of notes E9 (absolute angles): M, C qdot, G."""
    _, q2, q3 = q
    A2 = p.I2 + p.m1 * p.lc1**2 + p.m2 * p.l1**2
    A3 = p.I3 + p.m2 * p.lc2**2
    B = p.m2 * p.l1 * p.lc2

    def mass(q):
        _, q2, q3 = q
        c2, c3 = np.cos(q2), np.cos(q3)
        return np.array(
            [
                [p.I1 + A2 * c2**2 + A3 * c3**2 + 2 * B * c2 * c3, 0, 0],
                [0, A2, B * np.cos(q2 - q3)],
                [0, B * np.cos(q2 - q3), A3],
            ]
        )

    # Christoffel symbols by central differences of the analytic M (h = 1e-6).
    h = 1e-6
    dM = [(mass(q + h * e) - mass(q - h * e)) / (2 * h) for e in np.eye(3)]
    Cqd = np.zeros(3)
    for i in range(3):
        for j in range(3):
            for k in range(3):
                Cqd[i] += 0.5 * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * qd[j] * qd[k]
    G = np.array(
        [
            0,
            (p.m1 * p.lc1 + p.m2 * p.l1) * p.g * np.cos(q2),
            p.m2 * p.lc2 * p.g * np.cos(q3),
        ]
    )
    return mass(q), Cqd, G


def test_pegasus_matches_independent_lagrangian_model(pegasus_robot, rng):
    """Pinocchio + T map equals the hand-derived model of notes E9.

    M and G to 1e-12 (closed forms); C v to 1e-8 (the reference's Christoffel symbols come
    from central differences of M, error O(h^2) + O(eps/h) ~ 1e-10 on O(0.1) entries).
    """
    for q in rng.uniform(-np.pi, np.pi, size=(50, 3)):
        v = rng.normal(size=3)
        M, Cv, G = _analytic_pegasus(q, v)
        np.testing.assert_allclose(pegasus_robot.mass_matrix(q), M, atol=MACHINE)
        np.testing.assert_allclose(pegasus_robot.gravity_torque(q), G, atol=MACHINE)
        np.testing.assert_allclose(pegasus_robot.coriolis_matrix(q, v) @ v, Cv, atol=1e-8)


def test_paper_and_urdf_coordinates_describe_the_same_motion(rng):
    """M = T^T M_urdf T, G = T^T G_urdf, tau_urdf = T^-T tau and a = T^-1 a_urdf (1e-12)."""
    paper = pegasus.load_pegasus()
    raw = pegasus.load_pegasus(coordinates="urdf")
    T = paper.coordinates.T
    for q in rng.uniform(-np.pi, np.pi, size=(20, 3)):
        v, tau = rng.normal(size=3), rng.normal(size=3)
        qu, vu = T @ q, T @ v
        np.testing.assert_allclose(
            paper.mass_matrix(q), T.T @ raw.mass_matrix(qu) @ T, atol=MACHINE
        )
        np.testing.assert_allclose(
            paper.gravity_torque(q), T.T @ raw.gravity_torque(qu), atol=MACHINE
        )
        np.testing.assert_allclose(paper.tip_position(q), raw.tip_position(qu), atol=MACHINE)
        a_u = raw.forward_dynamics(qu, vu, np.linalg.solve(T.T, tau))
        np.testing.assert_allclose(
            paper.forward_dynamics(q, v, tau),
            np.linalg.solve(T, a_u),
            rtol=1e-10,
            atol=1e-10,
        )
        np.testing.assert_allclose(paper.to_urdf_coordinates(q), qu, atol=0)


def test_pegasus_mass_matrix_at_paper_set_point(pegasus_robot):
    """M(q_d) at q_d = (0, 53.178 deg, 0) equals notes E9's numbers (4 decimals printed)."""
    M = pegasus_robot.mass_matrix([0, np.deg2rad(53.178), 0])
    np.testing.assert_allclose(
        M, [[0.0395, 0, 0], [0, 0.0384, 0.0090], [0, 0.0090, 0.0075]], atol=6e-5
    )


def test_summary_is_json_ready(pegasus_robot):
    """The model summary lists joints, masses, tip frame and M."""
    import json

    s = json.loads(json.dumps(pegasus_robot.summary()))
    assert s["dof"] == 3 and s["tip_frame"] == "spring_tip"
    assert [j["name"] for j in s["joints"]] == ["waist", "shoulder", "elbow"]
    np.testing.assert_allclose(s["link_masses_kg"]["shoulder"], TABLE1.m1)
    assert np.array(s["mass_matrix"]).shape == (3, 3)


def test_locked_joints_reduce_the_panda():
    """Locking the Panda's fingers leaves the 7 arm joints."""
    r = pegasus.RobotModel.from_example_robot_data(
        "panda",
        "panda_hand_tcp",
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
    )
    assert r.n == 7
