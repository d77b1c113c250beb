"""The unilateral compliant wall, eq (6), and its joint torque J^T f (notes E6)."""

from __future__ import annotations

import numpy as np
import pytest

import pegasus
from pegasus import Wall
from pegasus.errors import ParameterError


def test_paper_wall_force_is_eq6():
    """F = k/2 (x_r - x0 + |x_r - x0|) for the plane x = x0 with the arm at x < x0."""
    k, x0 = 1000.0, 0.45
    w = Wall(point=(x0, 0, 0), normal=(-1, 0, 0), stiffness=k)
    for xr in (0.40, 0.449, 0.45, 0.451, 0.475):
        F = np.linalg.norm(w.force(np.array([xr, 0.1, 0.2])))
        np.testing.assert_allclose(F, k / 2 * (xr - x0 + abs(xr - x0)), atol=1e-12)
        assert w.gap(np.array([xr, 0, 0])) == pytest.approx(x0 - xr)
    # the force pushes the tip back toward the free side (-x)
    assert w.force(np.array([0.46, 0, 0]))[0] < 0


def test_normal_is_normalised_and_damping_only_pushes():
    """The normal is made unit; a receding damper cannot pull the tip (force >= 0)."""
    w = Wall(point=(0, 0, 0), normal=(0, 0, 2.0), stiffness=100.0, damping=50.0)
    np.testing.assert_allclose(w.n, [0, 0, 1])
    assert w.force_magnitude(-0.01, gap_rate=+10.0) == 0.0
    assert w.force_magnitude(-0.01, gap_rate=-1.0) == pytest.approx(100 * 0.01 + 50 * 1.0)


def test_contact_torque_does_virtual_work():
    """tau_c = J^T f satisfies f . dp = tau_c . dq for a small dq (virtual work, 1e-9)."""
    robot = pegasus.load_pegasus()
    rng = np.random.default_rng(3)
    f = np.array([-25.0, 0, 0])
    for q in rng.uniform(-1, 1, size=(10, 3)):
        dq = 1e-6 * rng.normal(size=3)
        tau = robot.tip_jacobian(q).T @ f
        dp = robot.tip_position(q + dq / 2) - robot.tip_position(q - dq / 2)
        np.testing.assert_allclose(f @ dp, tau @ dq, atol=1e-9 * np.abs(f @ dp) + 1e-15)


def test_contact_torque_at_set_point_matches_notes():
    """At q_d = (0, 53.18 deg, 0) with F = 25 N, tau_c = (0, +5.94, 0) N m (notes E6)."""
    robot = pegasus.load_pegasus()
    q = np.array([0, np.deg2rad(53.178), 0])
    tau = robot.tip_jacobian(q).T @ np.array([-25.0, 0, 0])
    np.testing.assert_allclose(tau, [0, 5.944, 0], atol=1e-3)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"stiffness": 0.0},
        {"stiffness": -5.0},
        {"stiffness": float("inf")},
        {"stiffness": 10.0, "damping": -1.0},
        {"stiffness": 10.0, "normal": (0, 0, 0)},
        {"stiffness": 10.0, "point": (1, 2)},
    ],
)
def test_invalid_wall_raises(kwargs):
    """Non-positive stiffness, negative damping, zero normal, bad point: ParameterError."""
    args = {"point": (0.4, 0, 0), "normal": (-1, 0, 0)} | kwargs
    with pytest.raises(ParameterError):
        Wall(**args)
