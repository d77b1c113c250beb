"""Any robot against a wall: inverse kinematics for q_d, default gains, UR5 and Panda."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import pegasus
from pegasus.control.reference import desired_configuration
from pegasus.control.sliding_mode import default_gains
from pegasus.errors import ForceUnreachable, FrameNotFound
from pegasus.scenario import Scenario, run_scenario, scenario_path


@functools.cache
def _ur5():
    return pegasus.RobotModel.from_example_robot_data("ur5", "tool0")


def test_inverse_kinematics_presses_the_tip_into_the_wall():
    """q_d puts the UR5's tool0 exactly F_d/k past the wall along -n (1e-9 m), within the
    joint limits, near the initial posture."""
    r = _ur5()
    q0 = np.radians([0.0, -68.75, 85.94, -108.86, -89.95, 0.0])
    wall = pegasus.Wall(point=(0.676, 0, 0), normal=(-1, 0, 0), stiffness=5000.0)
    q_d = desired_configuration(r, wall, 20.0, q_init=q0)
    p = r.tip_position(q_d)
    assert wall.gap(p) == pytest.approx(-20.0 / 5000.0, abs=1e-9)
    np.testing.assert_allclose(p[1:], r.tip_position(q0)[1:], atol=1e-9)
    lo = np.array([j.lower for j in r.joints])
    hi = np.array([j.upper for j in r.joints])
    assert np.all((q_d >= lo) & (q_d <= hi))
    assert np.abs(q_d - q0).max() < 0.5


def test_unreachable_wall_says_how_far():
    """A wall 3 m away: ForceUnreachable giving the miss distance in mm."""
    r = _ur5()
    q0 = np.radians([0.0, -68.75, 85.94, -108.86, -89.95, 0.0])
    wall = pegasus.Wall(point=(3.0, 0, 0), normal=(-1, 0, 0), stiffness=5000.0)
    with pytest.raises(ForceUnreachable, match="misses the target by"):
        desired_configuration(r, wall, 20.0, q_init=q0)


def test_missing_tip_frame_lists_frames():
    """A robot without the named tip frame: FrameNotFound listing the frames."""
    with pytest.raises(FrameNotFound, match="tool0"):
        pegasus.RobotModel.from_example_robot_data("ur5", "spring_tip")


def test_default_gains_and_band():
    """default_gains: Table 2's elbow pair for every joint, beta = 2 N, and a band that
    grows with M^-1 (the UR5's wrist chatters more than its shoulder)."""
    r = _ur5()
    q = np.radians([0.0, -60, 80, -110, -90, 0])
    g, band = default_gains(r, q, disturbance_bound=0.1)
    assert g.nu == (16.0,) * 6 and g.mu == (9.0,) * 6 and g.beta == pytest.approx((0.2,) * 6)
    Minv = np.linalg.inv(r.mass_matrix(q))
    assert np.argmax(band) == np.argmax(np.abs(Minv).sum(axis=1))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_robot_scenarios_full_state_reach_the_force_without_rebound(name):
    """Full-state SMC + H-inf reaches F_d within 1 % with one contact and no rebound."""
    sc = Scenario.from_toml(scenario_path(name))
    run = run_scenario(sc)
    m = run.metrics
    assert abs(m["final_force_N"] - sc.reference.force_N) <= 0.01 * sc.reference.force_N
    assert m["rebounds"] == 0 and m["contacts"] == 1


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_robot_scenarios_output_feedback(name):
    """Output feedback on the same robots: reported figures (force within 2 %, no rebound)."""
    sc = Scenario.from_toml(scenario_path(name))
    m = run_scenario(sc, mode="output").metrics
    assert abs(m["final_force_N"] - sc.reference.force_N) <= 0.02 * sc.reference.force_N
    assert m["rebounds"] == 0
