"""Desired configuration from the desired contact force: eq (9) with erratum E10 fixed.

The force is regulated through position: with the spring law (6), pressing the tip
d = F_d / k into the wall yields F_d at rest. For the Pegasus and the paper's wall x = x0
(normal -x), with q_d1 and q_d3 chosen, the tip must reach x_d = x0 + F_d / k, i.e.

    x_d = (l1 cos q_d2 + l2 cos q_d3) cos q_d1      (E10: the paper prints cos q_d3 last)

    q_d2 = arccos( (F_d/k + x0) / (l1 cos q_d1) - l2 cos q_d3 / l1 )        (9)

taking the positive-elevation branch q_d2 in [0, pi]. The argument must lie in [-1, 1]; its
upper bound gives the largest reachable force F_max = k ((l1 + l2 cos q_d3) cos q_d1 - x0).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.dynamics.contact import Wall
from pegasus.dynamics.model import RobotModel, as_vector
from pegasus.dynamics.pegasus_arm import TABLE1, PegasusParameters
from pegasus.errors import ForceUnreachable, InitialContact, ParameterError

FloatArray = NDArray[np.float64]


def pegasus_max_force(
    wall: Wall, q_d1: float = 0.0, q_d3: float = 0.0, params: PegasusParameters = TABLE1
) -> float:
    """Largest force [N] eq (9) can reach on the paper's wall for the given q_d1, q_d3 [rad]."""
    x0 = _paper_wall_x0(wall)
    reach = (params.l1 + params.l2 * math.cos(q_d3)) * math.cos(q_d1)
    return wall.stiffness * (reach - x0)


def pegasus_desired_configuration(
    force: float,
    wall: Wall,
    *,
    q_d1: float = 0.0,
    q_d3: float = 0.0,
    params: PegasusParameters = TABLE1,
) -> FloatArray:
    """q_d [rad], shape (3,), that presses the Pegasus's tip with ``force`` [N] (eq 9).

    Args:
        force: desired contact force F_d >= 0 [N].
        wall: the paper's wall (plane x = x0, normal (-1, 0, 0)), e.g. ``Wall.paper(x0, k)``.
        q_d1: desired waist angle [rad] (Table 2: 0).
        q_d3: desired absolute elevation of link 2 [rad] (Table 2: 0).
        params: Table 1 geometry.

    Raises:
        ForceUnreachable: if no q_d2 produces ``force``; the message and ``max_force`` give
            the largest reachable force for this wall.
        ParameterError: for a negative force or a wall that is not of the paper's form.
    """
    F = float(force)
    if not math.isfinite(F) or F < 0:
        raise ParameterError(
            f"desired force must be finite and >= 0 N (the wall can only push), got {force!r}"
        )
    x0 = _paper_wall_x0(wall)
    c1 = math.cos(q_d1)
    if abs(c1) < 1e-9:
        raise ForceUnreachable(
            f"q_d1 = {q_d1:.6g} rad points the arm along the wall (cos q_d1 = 0): no force "
            "along x can be produced; use |q_d1| < pi/2",
            max_force=0.0,
        )
    arg = (F / wall.stiffness + x0) / (params.l1 * c1) - params.l2 * math.cos(q_d3) / params.l1
    f_max = pegasus_max_force(wall, q_d1, q_d3, params)
    if not -1.0 <= arg <= 1.0:
        if f_max <= 0:
            hint = (
                f"the wall at x0 = {x0:.4g} m is beyond the arm's reach "
                f"({x0 - f_max / wall.stiffness:.4g} m); move it closer"
            )
        else:
            hint = (
                f"the largest force reachable on this wall (k = {wall.stiffness:g} N/m, "
                f"x0 = {x0:.4g} m) is {f_max:.4g} N; lower the force, move the wall closer "
                "or use a stiffer spring"
            )
        raise ForceUnreachable(
            f"desired force {F:g} N is unreachable (eq 9 argument {arg:.6g} is outside "
            f"[-1, 1]): {hint}",
            max_force=max(f_max, 0.0),
        )
    q_d2 = math.acos(arg)
    if not math.radians(10) <= q_d2 <= math.radians(80):
        warnings.warn(
            f"q_d2 = {math.degrees(q_d2):.2f} deg is outside 10-80 deg: the force authority "
            "l1 sin q_d2 is poor near the stretched arm (notes E11); consider moving the wall",
            stacklevel=2,
        )
    return np.array([q_d1, q_d2, q_d3])


def check_initial_clearance(robot: RobotModel, q0: ArrayLike, wall: Wall) -> float:
    """Gap [m] of the initial posture; raises `InitialContact` if the tip touches the wall."""
    q = as_vector("q0", q0, robot.n)
    g = wall.gap(robot.tip_position(q))
    if g <= 0:
        raise InitialContact(
            f"the initial posture already touches the wall (gap {g * 1e3:.3f} mm, tip at "
            f"{np.round(robot.tip_position(q), 4).tolist()} m); start farther from the wall "
            "(e.g. raise q2(0)) or move the wall"
        )
    return g


def _paper_wall_x0(wall: Wall) -> float:
    if not np.allclose(wall.n, [-1.0, 0.0, 0.0], atol=1e-12):
        raise ParameterError(
            f"eq (9) is for the paper's wall x = x0 with normal (-1, 0, 0); this wall's normal "
            f"is {np.round(wall.n, 6).tolist()}: use Wall.paper(x0, k)"
        )
    return float(wall.p[0])
