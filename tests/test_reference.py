"""Desired configuration from the desired force, eq (9) with E10 fixed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import MACHINE

from pegasus import Wall
from pegasus.control.reference import (
    check_initial_clearance,
    pegasus_desired_configuration,
    pegasus_max_force,
)
from pegasus.errors import ForceUnreachable, InitialContact, ParameterError


def test_paper_set_point(pegasus_robot):
    """k = 1000 N/m, x0 = 0.45 m, F_d = 25 N: q_d2 = 53.178 deg (notes N3), and the tip sits
    F_d/k inside the wall so the spring force is F_d (to machine precision)."""
    wall = Wall.paper(0.45, 1000.0)
    q_d = pegasus_desired_configuration(25.0, wall)
    assert math.degrees(q_d[1]) == pytest.approx(53.178, abs=5e-4)
    assert q_d[0] == 0 and q_d[2] == 0
    tip = pegasus_robot.tip_position(q_d)
    assert tip[0] == pytest.approx(0.45 + 0.025, abs=MACHINE)
    assert wall.force_magnitude(wall.gap(tip)) == pytest.approx(25.0, rel=1e-9)


@pytest.mark.parametrize(
    "k, x0, deg",
    [(2000, 0.50, 43.48), (5000, 0.45, 57.86), (1000, 0.55, 20.61), (250, 0.30, 69.71)],
)
def test_table_n3_values(k, x0, deg):
    """Spot values of the notes' N3 table (printed to 0.01 deg)."""
    with _nowarn():  # q_d2 = 20.6 deg warns about force authority
        q = pegasus_desired_configuration(25.0, Wall.paper(x0, k))
    assert math.degrees(q[1]) == pytest.approx(deg, abs=0.006)


def test_nonzero_q_d1_q_d3(pegasus_robot):
    """With q_d1, q_d3 != 0 the tip still lands at x0 + F/k (E10: cos q_d1, not cos q_d3)."""
    wall = Wall.paper(0.40, 1000.0)
    q = pegasus_desired_configuration(20.0, wall, q_d1=0.2, q_d3=0.3)
    assert pegasus_robot.tip_position(q)[0] == pytest.approx(0.42, abs=MACHINE)


def test_unreachable_force_names_the_largest_force():
    """k = 1000, x0 = 0.57: 25 N needs arg 1.0034 > 1; the error gives F_max = 24 N."""
    wall = Wall.paper(0.57, 1000.0)
    with pytest.raises(ForceUnreachable, match="24 N") as info:
        pegasus_desired_configuration(25.0, wall)
    assert info.value.max_force == pytest.approx(1000 * (0.594 - 0.57))
    assert pegasus_max_force(wall) == pytest.approx(24.0)


def test_wall_out_of_reach():
    """A wall beyond l1 + l2 says to move it closer."""
    with pytest.raises(ForceUnreachable, match="beyond the arm's reach"):
        pegasus_desired_configuration(1.0, Wall.paper(0.7, 1000.0))


def test_bad_inputs():
    """Negative force and a non-paper wall are ParameterErrors."""
    with pytest.raises(ParameterError, match=">= 0"):
        pegasus_desired_configuration(-1.0, Wall.paper(0.45, 1000.0))
    with pytest.raises(ParameterError, match="normal"):
        pegasus_desired_configuration(
            5.0, Wall(point=(0.4, 0, 0), normal=(0, 0, 1), stiffness=1000.0)
        )


def test_initial_contact_is_reported(pegasus_robot):
    """q2(0) = 0 puts the tip at 0.468 m, past x0 = 0.45 m: InitialContact."""
    wall = Wall.paper(0.45, 1000.0)
    q0 = np.radians([22.5, 0.0, 45.0])
    with pytest.raises(InitialContact, match="already touches"):
        check_initial_clearance(pegasus_robot, q0, wall)
    gap = check_initial_clearance(pegasus_robot, np.radians([22.5, 45.0, 45.0]), wall)
    assert gap == pytest.approx(0.45 - 0.388, abs=1e-3)


class _nowarn:
    def __enter__(self):
        import warnings

        self._c = warnings.catch_warnings()
        self._c.__enter__()
        warnings.simplefilter("ignore")

    def __exit__(self, *a):
        self._c.__exit__(*a)
