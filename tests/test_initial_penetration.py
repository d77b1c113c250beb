"""simulate() refuses to start inside the wall; allowed, the metrics count that contact."""

from __future__ import annotations

import numpy as np
import pytest

import pegasus
from pegasus.errors import InitialContact, InitialPenetration


@pytest.fixture(scope="module")
def arm():
    return pegasus.load_pegasus()


def _wall_through_tip(robot, q, depth):
    """The paper's wall placed so that the tip at q is ``depth`` [m] inside it."""
    x = float(robot.tip_position(q)[0])
    return pegasus.Wall.paper(x0=x - depth, stiffness=1000.0)


def test_start_inside_the_wall_is_refused_with_the_depth(arm):
    """A tip 117 mm inside the wall: InitialPenetration with depth 0.117 m (to 1e-12 m)."""
    q0 = np.radians([22.5, 45.0, 45.0])
    wall = _wall_through_tip(arm, q0, 0.117)
    with pytest.raises(InitialPenetration, match="117.000 mm inside the wall") as err:
        pegasus.simulate(arm, q0=q0, duration=0.1, wall=wall)
    assert err.value.depth == pytest.approx(0.117, abs=1e-12)
    assert isinstance(err.value, InitialContact)  # the existing `except` clauses still catch it
    assert "allow_initial_penetration=True" in str(err.value)


def test_touching_is_not_penetrating(arm):
    """Gap exactly 0 (the tip on the surface) is allowed: the force there is 0."""
    q0 = np.radians([22.5, 45.0, 45.0])
    wall = _wall_through_tip(arm, q0, 0.0)
    gap = wall.gap(arm.tip_position(q0))
    if gap < 0:  # rounding put the tip a hair inside: step back by it
        wall = _wall_through_tip(arm, q0, gap)
    res = pegasus.simulate(arm, q0=q0, duration=0.01, wall=wall)
    assert res.status == "ok"


def test_allowed_initial_penetration_counts_as_the_first_contact(arm):
    """Started 5 mm inside a stiff wall with no torque: the wall pushes the arm out.

    The run starts in contact, so that is contact 1 at t0 (first_impact_time_s = t0, no
    impact velocity), the push-out is a release after it: a rebound (the tip separates far
    more than 1 um), and the peak force is the initial k * depth = 50 N (the force only
    falls while the tip leaves: to 1e-9 N).
    """
    q0 = np.radians([22.5, 45.0, 45.0])
    wall = pegasus.Wall.paper(x0=float(arm.tip_position(q0)[0]) - 0.005, stiffness=1e4)
    res = pegasus.simulate(arm, q0=q0, duration=0.3, wall=wall, allow_initial_penetration=True)
    m = res.metrics
    assert m["initial_contact"] is True
    assert res.info["initial_penetration_m"] == pytest.approx(0.005, abs=1e-12)
    assert m["first_impact_time_s"] == 0.0 and m["impact_velocity_m_s"] is None
    assert res.events[0].kind == "release"
    onsets = sum(e.kind == "onset" for e in res.events)
    assert m["contacts"] == onsets + 1
    releases = [e for e in res.events if e.kind == "release"]
    assert m["rebounds"] == len(releases) >= 1
    assert m["peak_force_N"] == pytest.approx(50.0, abs=1e-9)


def test_a_run_that_starts_clear_reports_no_initial_contact(arm):
    """The paper's posture is 0.1 m clear of the wall: initial_contact False."""
    wall = pegasus.Wall.paper(x0=0.45, stiffness=1000.0)
    res = pegasus.simulate(arm, q0=np.radians([22.5, 45.0, 45.0]), duration=0.01, wall=wall)
    assert res.metrics["initial_contact"] is False
    assert res.metrics["contacts"] == 0 and res.metrics["first_impact_time_s"] is None
