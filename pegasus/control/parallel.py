"""Parallel force/position control (Chiaverini and Sciavicco, 1993), a compiled law.

    tau = G(q) + J^T (K_p (x_d - x) - D xdot - (F_d + k_f e_F + k_i integral(e_F)) n)

with e_F = F_d - F the force error [N] (F = `Sample.measured_force` . n, the measured force along
the model normal), x_d the tip at q_d, n the wall normal of
the controller's model, K_p [N/m], D [N s/m] isotropic. The force integral dominates the
position loop along n: at any equilibrium in contact e_F = 0 exactly, whatever the wall's
position or stiffness error (the position loop only moves where that equilibrium is).
Anti-windup: the integral is frozen while F = 0 (out of contact), where the feed-forward F_d
and the position loop bring the tip to the wall. Along n, with the arm's apparent mass
Lambda, stiffness K_p and a wall of stiffness k, the loop is
Lambda s^3 + D s^2 + (K_p + (1 + k_f) k) s + k_i k = 0, stable (Routh) for
k_i < D (K_p + (1 + k_f) k) / (Lambda k).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control import _task_space as ts
from pegasus.control._task_space import _add_jt, _add_null_space, _task_terms, _velocity
from pegasus.control.compiled import CompiledController
from pegasus.dynamics.model import as_vector

FloatArray = NDArray[np.float64]


class ParallelParams(NamedTuple):
    """The compiled parallel force/position law's parameters (module docstring)."""

    plant: Any
    x_d: FloatArray
    normal: FloatArray
    kp: float
    kd: float
    force_ref: float
    kf: float
    ki: float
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


def _parallel_law(p: Any, state: Any, sample: Any, tau: Any) -> None:
    """One sample (state: [q_prev, v_hat, integral of e_F [N s]])."""
    q = sample.q
    n = q.shape[0]
    _task_terms(p.plant, q, p.qu, p.zero, p.hu, p.tip, p.Ju, p.J, p.g)
    _velocity(p.output_mode, p.bandwidth, sample.sample_time, q, sample.v, state,
              p.v)
    F = 0.0
    for m in range(3):
        F += sample.measured_force[m] * p.normal[m]
    ef = p.force_ref - F
    if F > 0.0:
        state[2 * n] += ef * sample.sample_time
    push = p.force_ref + p.kf * ef + p.ki * state[2 * n]
    for m in range(3):
        acc = 0.0
        for j in range(n):
            acc += p.J[m, j] * p.v[j]
        p.f[m] = p.kp * (p.x_d[m] - p.tip[m]) - p.kd * acc - push * p.normal[m]
    for i in range(n):
        tau[i] = p.g[i]
    _add_jt(p.J, p.f, tau)
    _add_null_space(p.J, q, p.q_d, p.v, p.kq, p.dq, p.null_damping, p.A, p.w,
                    p.y, tau)


class ParallelForcePositionController(ts.TaskSpaceController, CompiledController):
    """Parallel force/position control at the tip (module docstring for the law).

    Args:
        robot: the controller's model.
        q_d: set point [rad], shape (n,) (x_d = tip there; posture target).
        normal: the model wall's normal (world axes, out of the wall).
        position_stiffness: K_p [N/m] >= 0.
        damping: D [N s/m] >= 0.
        force_ref: F_d [N] >= 0.
        force_gain: k_f [-] >= 0, proportional force gain.
        force_integral_gain: k_i [1/s] >= 0.
        posture_stiffness, posture_damping: null-space posture term [N m/rad], [N m s/rad].
        null_damping: eps [m^2] > 0.
        mode, velocity_bandwidth: as `pegasus.control.impedance.ImpedanceController`.

    Raises:
        ParameterError: a negative or non-finite gain (named), a wrong mode.
    """

    reads_force = True  # F = Sample.measured_force . n: a run needs a force sensor

    def __init__(self, robot: Any, q_d: ArrayLike, normal: ArrayLike, *,
                 position_stiffness: float, damping: float, force_ref: float,
                 force_gain: float, force_integral_gain: float,
                 posture_stiffness: Any = 0.0, posture_damping: Any = 0.0,
                 null_damping: float = 1e-4, mode: str = "full",
                 velocity_bandwidth: float = 300.0) -> None:
        n = robot.n
        qd = np.array(as_vector("q_d", q_d, n), dtype=float)
        out = ts.check_mode(mode, velocity_bandwidth)
        params = ParallelParams(
            plant=ts.packed_model(robot),
            x_d=np.array(robot.tip_position(qd), dtype=float), normal=ts.unit_normal(normal),
            kp=ts.nonneg("parallel position_stiffness [N/m]", position_stiffness),
            kd=ts.nonneg("parallel damping [N s/m]", damping),
            force_ref=ts.nonneg("force_ref [N]", force_ref),
            kf=ts.nonneg("parallel force_gain [-]", force_gain),
            ki=ts.nonneg("parallel force_integral_gain [1/s]", force_integral_gain),
            q_d=qd,
            kq=ts.per_joint("parallel posture_stiffness [N m/rad]", posture_stiffness, n),
            dq=ts.per_joint("parallel posture_damping [N m s/rad]", posture_damping, n),
            null_damping=ts.positive("null_damping [m^2]", null_damping),
            output_mode=out, bandwidth=float(velocity_bandwidth), **ts.scratch(n))
        self.robot, self.q_d = robot, qd
        super().__init__(ts.compile_law(_parallel_law), params, n, state=np.zeros(2 * n + 1))
