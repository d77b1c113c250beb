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
import pinocchio as pin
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
    if arg < -1.0:
        f_min = wall.stiffness * ((params.l2 * math.cos(q_d3) - params.l1) * c1 - x0)
        raise ForceUnreachable(
            f"desired force {F:g} N is unreachable (eq 9 argument {arg:.6g} < -1): the wall at "
            f"x0 = {x0:.4g} m is so close (or behind the base) that the arm folded back still "
            f"presses at least {f_min:.4g} N; move the wall away (x0 > 0 in front of the arm) "
            "or raise the force",
            max_force=max(f_max, 0.0),
        )
    if arg > 1.0:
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


def desired_configuration(
    robot: RobotModel,
    wall: Wall,
    force: float,
    *,
    q_init: ArrayLike,
    contact_point: ArrayLike | None = None,
    preferred: ArrayLike | None = None,
    posture_weight: float = 1e-4,
    tolerance: float = 1e-6,
    keep_orientation: bool = False,
    orientation_tolerance: float = 1e-4,
) -> FloatArray:
    """q_d [rad] that presses any robot's tip ``force`` [N] into ``wall`` (F_d / k deep).

    Solves  min ||p_tip(q) - p*||^2 + w ||q - q_pref||^2  within the URDF joint limits by
    bounded nonlinear least squares (scipy's trust-region reflective method with the
    Pinocchio Jacobian), where p* = c - (F_d / k) n is the contact point c (by default the
    projection of the initial tip position onto the wall) pushed F_d / k along -n. The
    posture term (weight w [m^2/rad^2], small) picks, among the arm's redundant solutions,
    the one nearest the preferred posture (default ``q_init``).

    With ``keep_orientation=True`` the tip frame also keeps its orientation at ``q_init``:
    the residual adds log3(R_init^T R(q)) [rad] (1 rad weighs as 1 m), and the solution must
    match it within ``orientation_tolerance`` [rad] (a tool held square to the wall; needs
    six joints, or a wall the arm meets with its orientation unchanged).

    Raises:
        ForceUnreachable: if the best posture misses p* by more than ``tolerance`` [m] (or the
            orientation by more than ``orientation_tolerance``); the message says by how
            much and names the largest force that is reachable there (``max_force`` [N],
            None if not even the contact point is).
    """
    F = float(force)
    if not math.isfinite(F) or F < 0:
        raise ParameterError(f"desired force must be finite and >= 0 N, got {force!r}")
    q0 = as_vector("q_init", q_init, robot.n)
    q_pref = q0 if preferred is None else as_vector("preferred", preferred, robot.n)
    p0 = robot.tip_position(q0)
    if contact_point is None:
        c = p0 - wall.gap(p0) * wall.n
    else:
        c = as_vector("contact_point", contact_point, 3)
        c = c - float(wall.n @ (c - wall.p)) * wall.n  # onto the plane
    w = posture_weight
    if isinstance(w, bool) or not isinstance(w, int | float) or not (math.isfinite(w) and w >= 0):
        raise ParameterError(
            f"posture_weight must be a finite number >= 0 m^2/rad^2, got {posture_weight!r}"
        )
    R0 = robot.tip_rotation(q0) if keep_orientation else None
    ik = _PressIK(robot, wall, c, q0, q_pref, posture_weight, R0)
    q, miss, rot_miss = ik.solve(F)
    if miss > tolerance or rot_miss > orientation_tolerance:
        f_max = ik.largest_force(F, tolerance, orientation_tolerance)
        what = (f"misses the target by {miss * 1e3:.3f} mm" if miss > tolerance else
                f"turns the tool by {math.degrees(rot_miss):.3f} deg")
        kept = " with the tool orientation kept" if keep_orientation else ""
        reach = (f"not even the contact point itself (0 N) is reachable{kept}" if f_max is None else
                 f"the largest force reachable there{kept} is {f_max:.4g} N")
        raise ForceUnreachable(
            f"cannot press {F:g} N on the wall at {np.round(c, 4).tolist()} m: the closest "
            f"posture within the joint limits{kept} {what}; {reach}. Lower the force, or "
            "move the wall or the contact point closer",
            max_force=f_max,
        )
    return q


class _PressIK:
    """The inverse kinematics of `desired_configuration` for one wall and contact point."""

    def __init__(self, robot: RobotModel, wall: Wall, c: FloatArray, q0: FloatArray,
                 q_pref: FloatArray, posture_weight: float, R0: FloatArray | None) -> None:
        self.robot, self.wall, self.c, self.q_pref, self.R0 = robot, wall, c, q_pref, R0
        self.sw = math.sqrt(posture_weight)
        self.lower, self.upper = _model_bounds(robot)
        self.x0 = np.clip(q0, self.lower + 1e-9, self.upper - 1e-9)

    def _rot_residual(self, q: FloatArray) -> FloatArray:
        assert self.R0 is not None
        return np.asarray(pin.log3(self.R0.T @ self.robot.tip_rotation(q)))

    def _rot_jacobian(self, q: FloatArray) -> FloatArray:
        assert self.R0 is not None
        Rerr = self.R0.T @ self.robot.tip_rotation(q)
        return np.asarray(pin.Jlog3(Rerr)) @ self.robot.tip_angular_jacobian(q)

    def solve(self, F: float) -> tuple[FloatArray, float, float]:
        """(q, position miss [m], orientation miss [rad]) for force F [N]."""
        from scipy.optimize import least_squares

        robot, sw, n = self.robot, self.sw, self.robot.n
        target = self.c - self.wall.desired_penetration(F) * self.wall.n
        keep = self.R0 is not None

        def residual(q: FloatArray, posture: bool) -> FloatArray:
            parts = [robot.tip_position(q) - target]
            if keep:
                parts.append(self._rot_residual(q))
            if posture:
                parts.append(sw * (q - self.q_pref))
            return np.concatenate(parts)

        def jac(q: FloatArray, posture: bool) -> FloatArray:
            parts = [robot.tip_jacobian(q)]
            if keep:
                parts.append(self._rot_jacobian(q))
            if posture:
                parts.append(sw * np.eye(n))
            return np.vstack(parts)

        bounds = (self.lower, self.upper)
        sol = least_squares(residual, self.x0, jac=jac, bounds=bounds, method="trf",
                            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000, args=(True,))
        # polish the task residual alone (the posture term biases it by O(w))
        sol2 = least_squares(residual, np.asarray(sol.x), jac=jac, bounds=bounds, method="trf",
                             xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=500, args=(False,))
        q = np.asarray(sol2.x)
        miss = float(np.linalg.norm(robot.tip_position(q) - target))
        rot_miss = float(np.linalg.norm(self._rot_residual(q))) if keep else 0.0
        return q, miss, rot_miss

    def largest_force(self, F: float, tol: float, rot_tol: float) -> float | None:
        """The largest force in [0, F] whose posture is reachable (bisection to 0.1 %)."""
        def ok(f: float) -> bool:
            _, miss, rot = self.solve(f)
            return miss <= tol and rot <= rot_tol

        if not ok(0.0):
            return None
        lo, hi = 0.0, F
        for _ in range(40):
            if hi - lo <= 1e-3 * max(lo, 1e-3):
                break
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        return lo


def _model_bounds(robot: RobotModel) -> tuple[FloatArray, FloatArray]:
    """Joint-limit box in model coordinates (only for the identity map; else unbounded)."""
    n = robot.n
    if not robot.coordinates.is_identity:
        return np.full(n, -np.inf), np.full(n, np.inf)
    lo = np.array([j.lower for j in robot.joints], dtype=float)
    hi = np.array([j.upper for j in robot.joints], dtype=float)
    bad = ~(np.isfinite(lo) & np.isfinite(hi) & (hi > lo))
    lo[bad], hi[bad] = -np.inf, np.inf
    return lo, hi
