"""Cartesian impedance at the tip, a compiled law (the Franka example controller's structure).

    tau = G(q) + J(q)^T (K (x_d - x) - D xdot - F_d n) + N(q) (K_q (q_d - q) - D_q v)

with x the tip position [m] and xdot = J(q) v, both at the measured q (world axes); K =
k_n n n^T + k_t (I - n n^T) [N/m] and D = d_n n n^T + d_t (I - n n^T) [N s/m] split along the
wall normal n and tangentially; -F_d n the force feed-forward (the arm pushes the wall with
F_d [N] where the model is right); N(q) = I - J^T (J J^T + eps I)^-1 J the null-space
projector of the posture term (K_q [N m/rad], D_q [N m s/rad]; a redundant arm's posture,
nothing for a non-redundant one). x_d is the tip at q_d, the point the controller's wall
model puts F_d / k deep in the wall, so with the right model the equilibrium is F = F_d.

Along the normal, in contact with a wall of stiffness k, the tip is the second-order system
Lambda xddot + d_n xdot + (k_n + k) x = ... (Lambda the arm's apparent mass along n):
k_n and d_n shape the approach, and a wall error delta (plane nearer by delta) changes the
force by k k_n / (k + k_n) delta: the law has no force feedback. J(q) and G(q) are computed in
the law at every sample (`pegasus.control._task_space`); v is the true velocity (full state)
or the filtered difference of q (output).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control import _task_space as ts
from pegasus.control._task_space import _add_jt, _add_null_space, _task_terms, _velocity
from pegasus.control.compiled import CompiledController
from pegasus.dynamics.model import as_vector

FloatArray = NDArray[np.float64]


class ImpedanceParams(NamedTuple):
    """The compiled impedance law's parameters (units in the module docstring)."""

    plant: Any
    x_d: FloatArray
    normal: FloatArray
    k_n: float
    k_t: float
    d_n: float
    d_t: float
    force_ref: float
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
    """One sample of the impedance law (state: [q_prev, v_hat] of the velocity estimate)."""
    q = sample.q
    n = q.shape[0]
    _task_terms(p.plant, q, p.qu, p.zero, p.hu, p.tip, p.Ju, p.J, p.g)
    _velocity(p.output_mode, p.bandwidth, sample.sample_time, q, sample.v, state,
              p.v)
    nv = p.normal
    en = 0.0
    vn = 0.0
    for m in range(3):
        acc = 0.0
        for j in range(n):
            acc += p.J[m, j] * p.v[j]
        p.xdot[m] = acc
        en += nv[m] * (p.x_d[m] - p.tip[m])
        vn += nv[m] * acc
    for m in range(3):
        e_t = p.x_d[m] - p.tip[m] - en * nv[m]
        v_t = p.xdot[m] - vn * nv[m]
        p.f[m] = (p.k_t * e_t - p.d_t * v_t
                  + (p.k_n * en - p.d_n * vn - p.force_ref) * nv[m])
    for i in range(n):
        tau[i] = p.g[i]
    _add_jt(p.J, p.f, tau)
    _add_null_space(p.J, q, p.q_d, p.v, p.kq, p.dq, p.null_damping, p.A, p.w,
                    p.y, tau)


class ImpedanceController(ts.TaskSpaceController, CompiledController):
    """Cartesian impedance at the tip with gravity compensation and force feed-forward.

    Args:
        robot: the controller's model (kinematics and gravity, computed at the measured q).
        q_d: set point [rad], shape (n,): x_d is the tip there; also the posture target.
        normal: the wall normal of the controller's model (world axes, pointing out of the
            wall toward the arm).
        stiffness_normal: k_n [N/m] >= 0.
        stiffness_tangent: k_t [N/m] >= 0.
        damping_normal: d_n [N s/m] >= 0.
        damping_tangent: d_t [N s/m] >= 0.
        force_ref: F_d [N] >= 0, pushed along -n.
        posture_stiffness: K_q [N m/rad] >= 0, one or per joint.
        posture_damping: D_q [N m s/rad] >= 0, one or per joint.
        null_damping: eps [m^2] > 0 of the projector's regularised inverse.
        mode: "full" (true velocity) or "output" (filtered difference of q).
        velocity_bandwidth: [rad/s] of the filtered difference.

    Raises:
        ParameterError: a negative or non-finite gain (named), a wrong mode, a robot the
            kernels do not implement.
    """

    def __init__(self, robot: Any, q_d: ArrayLike, normal: ArrayLike, *,
                 stiffness_normal: float, stiffness_tangent: float, damping_normal: float,
                 damping_tangent: float, force_ref: float = 0.0,
                 posture_stiffness: float | Sequence[float] = 0.0,
                 posture_damping: float | Sequence[float] = 0.0,
                 null_damping: float = 1e-4, mode: str = "full",
                 velocity_bandwidth: float = 300.0) -> None:
        n = robot.n
        qd = np.array(as_vector("q_d", q_d, n), dtype=float)
        out = ts.check_mode(mode, velocity_bandwidth)
        params = ImpedanceParams(
            plant=ts.packed_model(robot),
            x_d=np.array(robot.tip_position(qd), dtype=float), normal=ts.unit_normal(normal),
            k_n=ts.nonneg("impedance stiffness_normal [N/m]", stiffness_normal),
            k_t=ts.nonneg("impedance stiffness_tangent [N/m]", stiffness_tangent),
            d_n=ts.nonneg("impedance damping_normal [N s/m]", damping_normal),
            d_t=ts.nonneg("impedance damping_tangent [N s/m]", damping_tangent),
            force_ref=ts.nonneg("force_ref [N]", force_ref), q_d=qd,
            kq=ts.per_joint("impedance posture_stiffness [N m/rad]", posture_stiffness, n),
            dq=ts.per_joint("impedance posture_damping [N m s/rad]", posture_damping, n),
            null_damping=ts.positive("null_damping [m^2]", null_damping),
            output_mode=out, bandwidth=float(velocity_bandwidth), **ts.scratch(n))
        self.robot, self.q_d = robot, qd
        super().__init__(ts.compile_law(_impedance_law), params, n, state=np.zeros(2 * n))
