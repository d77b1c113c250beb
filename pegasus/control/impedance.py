"""Cartesian impedance at the tip, a compiled law (the Franka example controller's structure).

    tau = G(q) + J(q)^T (K (x_r - x) + D (xdot_r - xdot) - F_r n)
          + N(q) (K_q (q_d - q) - D_q v)

with x the tip position [m] and xdot = J(q) v, both at the measured q (world axes); K [N/m]
and D [N s/m] symmetric 3 x 3 (`pegasus.control.cartesian_gains`: k_n n n^T + k_t (I - n n^T)
along the wall normal n and tangentially, or a bandwidth and damping ratio on the arm's
apparent mass at q_d); -F_r n the force feed-forward; N(q) = I - J^T (J J^T + eps I)^-1 J the
null-space projector of the posture term (K_q [N m/rad], D_q [N m s/rad]; a redundant arm's
posture, nothing for a non-redundant one). x_d is the tip at q_d, the point the controller's
wall model puts F_d / k deep in the wall, so with the right model the equilibrium is F = F_d.

The approach: with ``approach_speed`` v_a = 0 the reference is x_r = x_d, xdot_r = 0 and
F_r = F_d from the first sample (the spring then throws the light tip at the wall). With
v_a > 0 it moves from the tip at the first sample to x_d on a straight line, nearing the
wall at v_a [m/s] (xdot_r along the line, its normal component v_a; the tangential part of
the line is covered in the same time), and F_r = min(F_d, k_model max(0, depth of
x_r in the model wall)), the model wall's force at the reference, rising at most at
F_d / T_F per second (``force_ramp`` T_F [s]): the tip meets the wall at about v_a, and the
feed-forward reaches F_d when x_r reaches x_d. On a stiff wall x_d is only F_d / k deep,
so without T_F the feed-forward would jump to F_d while the tip still lags the reference
and throw it at the wall (0.15-0.18 m/s on 5e4 N/m from 2 mm at a 0.05 m/s reference).

Along the normal, in contact with a wall of stiffness k, the tip is the second-order system
Lambda xddot + d_n xdot + (k_n + k) x = ... (Lambda the arm's apparent mass along n):
k_n and d_n shape the approach, and a wall error delta (plane nearer by delta) changes the
force by k k_n / (k + k_n) delta: the law has no force feedback. J(q) and G(q) are computed in
the law at every sample (`pegasus.control._task_space`); v is the true velocity (full state)
or the filtered difference of q (output).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control import _task_space as ts
from pegasus.control import cartesian_gains as cg
from pegasus.control._task_space import _apply_wrench, _approach, _arm_terms, _force_reference
from pegasus.control.base import Measurement
from pegasus.control.cartesian_gains import CartesianGains
from pegasus.control.compiled import CompiledController
from pegasus.dynamics.model import as_vector

FloatArray = NDArray[np.float64]


class ImpedanceParams(NamedTuple):
    """The compiled impedance law's parameters (units in the module docstring)."""

    plant: Any
    x_d: FloatArray
    normal: FloatArray
    K: FloatArray
    D: FloatArray
    force_ref: float
    speed: float
    path: FloatArray
    wall_point: FloatArray
    model_stiffness: float
    force_ramp: float
    x_r: FloatArray
    v_r: FloatArray
    q_d: FloatArray
    kq: FloatArray
    dq: FloatArray
    null_damping: float
    output_mode: bool
    bandwidth: float
    qu: FloatArray
    zero: FloatArray
    hu: FloatArray
    tip: FloatArray
    Ju: FloatArray
    J: FloatArray
    g: FloatArray
    v: FloatArray
    xdot: FloatArray
    f: FloatArray
    A: FloatArray
    w: FloatArray
    y: FloatArray


def _impedance_law(p: Any, state: Any, sample: Any, tau: Any) -> None:
    """One sample (state: [q_prev, v_hat] of the velocity estimate, s [m] of the approach)."""
    n = sample.q.shape[0]
    _arm_terms(p, sample, state)
    _approach(p.path, p.speed, sample.sample_time, state, 2 * n, p.x_d, p.x_r, p.v_r)
    nv = p.normal
    f_r = _force_reference(p, state, 2 * n + 1, sample.sample_time)
    for m in range(3):
        acc = -f_r * nv[m]
        for c in range(3):
            acc += (p.K[m, c] * (p.x_r[c] - p.tip[c])
                    + p.D[m, c] * (p.v_r[c] - p.xdot[c]))
        p.f[m] = acc
    _apply_wrench(p, sample.q, tau)


class ImpedanceController(ts.TaskSpaceController, CompiledController):
    """Cartesian impedance at the tip with gravity compensation and force feed-forward.

    Args:
        robot: the controller's model (kinematics and gravity, computed at the measured q).
        q_d: set point [rad], shape (n,): x_d is the tip there; also the posture target.
        normal: the wall normal of the controller's model (world axes, pointing out of the
            wall toward the arm).
        stiffness_normal: k_n [N/m] >= 0 (with the three others: the split gains).
        stiffness_tangent: k_t [N/m] >= 0.
        damping_normal: d_n [N s/m] >= 0.
        damping_tangent: d_t [N s/m] >= 0.
        gains: K and D as matrices (`pegasus.control.cartesian_gains`) instead of the four
            scalars above.
        force_ref: F_d [N] >= 0, pushed along -n.
        approach_speed: v_a [m/s] >= 0 of the reference (module docstring); 0: none.
        force_ramp: T_F [s] > 0, the feed-forward's rise time from 0 to F_d at the fastest.
        model_wall: the controller's wall model (its point and stiffness set F_r), needed
            when approach_speed > 0.
        posture_stiffness: K_q [N m/rad] >= 0, one or per joint.
        posture_damping: D_q [N m s/rad] >= 0, one or per joint.
        null_damping: eps [m^2] > 0 of the projector's regularised inverse.
        mode: "full" (true velocity) or "output" (filtered difference of q).
        velocity_bandwidth: [rad/s] of the filtered difference.

    Raises:
        ParameterError: a negative or non-finite gain (named), both or neither of the
            scalar gains and ``gains``, a wrong mode, a robot the kernels do not implement.
    """

    def __init__(self, robot: Any, q_d: ArrayLike, normal: ArrayLike, *,
                 stiffness_normal: float | None = None,
                 stiffness_tangent: float | None = None,
                 damping_normal: float | None = None, damping_tangent: float | None = None,
                 gains: CartesianGains | None = None, force_ref: float = 0.0,
                 approach_speed: float = 0.0, model_wall: Any = None,
                 force_ramp: float = 0.05,
                 posture_stiffness: float | Sequence[float] = 0.0,
                 posture_damping: float | Sequence[float] = 0.0,
                 null_damping: float = 1e-4, mode: str = "full",
                 velocity_bandwidth: float = 300.0) -> None:
        n = robot.n
        qd = np.array(as_vector("q_d", q_d, n), dtype=float)
        out = ts.check_mode(mode, velocity_bandwidth)
        nv = ts.unit_normal(normal)
        gains = cg.resolve("impedance", nv, gains, dict(
            stiffness_normal=stiffness_normal, stiffness_tangent=stiffness_tangent,
            damping_normal=damping_normal, damping_tangent=damping_tangent))
        speed = ts.nonneg("impedance approach_speed [m/s]", approach_speed)
        wall_point, k_model = cg.model_wall_terms("impedance", speed, model_wall)
        x_d = np.array(robot.tip_position(qd), dtype=float)
        params = ImpedanceParams(
            plant=ts.packed_model(robot), x_d=x_d, normal=nv,
            K=np.array(gains.stiffness), D=np.array(gains.damping),
            force_ref=ts.nonneg("force_ref [N]", force_ref), speed=speed,
            path=ts.path_at(x_d, nv), wall_point=wall_point, model_stiffness=k_model,
            force_ramp=ts.positive("force_ramp [s]", force_ramp),
            x_r=np.zeros(3), v_r=np.zeros(3), q_d=qd,
            kq=ts.per_joint("impedance posture_stiffness [N m/rad]", posture_stiffness, n),
            dq=ts.per_joint("impedance posture_damping [N m s/rad]", posture_damping, n),
            null_damping=ts.positive("null_damping [m^2]", null_damping),
            output_mode=out, bandwidth=float(velocity_bandwidth), **ts.scratch(n))
        self.robot, self.q_d, self.gains = robot, qd, gains
        super().__init__(ts.compile_law(_impedance_law), params, n,
                         state=np.zeros(2 * n + 2))

    def reset(self, measurement: Measurement) -> None:
        """Restart the velocity estimate and the approach at the measured tip."""
        super().reset(measurement)
        p = cast(ImpedanceParams, self.params)
        ts.set_path(p.path, np.asarray(self.robot.tip_position(measurement.q), dtype=float),
                    p.x_d, p.normal)
