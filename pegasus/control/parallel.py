"""Parallel force/position control (Chiaverini and Sciavicco, 1993), a compiled law.

    tau = G(q) + J^T (K (x_r - x) + D (xdot_r - xdot) - (F_r + k_f e_F + k_i integral(e_F)) n)

with e_F = F_r - F the force error [N] (F = `Sample.measured_force` . n, the measured force
along the model normal), n the wall normal of the controller's model, K [N/m] and D [N s/m]
symmetric 3 x 3 (`pegasus.control.cartesian_gains`: isotropic, or a bandwidth and damping
ratio on the arm's apparent mass at q_d). The reference x_r, xdot_r and the force reference
F_r are those of `pegasus.control.impedance`: x_r = x_d (the tip at q_d) and F_r = F_d at
once with ``approach_speed`` 0, else x_r moves from the first tip toward x_d, nearing the
wall at v_a [m/s], and F_r = min(F_d, the model wall's force at x_r), rising at most at
F_d / T_F (``force_ramp``). The force integral dominates the
position loop along n: at any equilibrium in contact e_F = 0 exactly, whatever the wall's
position or stiffness error (the position loop only moves where that equilibrium is).
Anti-windup: the integral is frozen while F = 0 (out of contact), where the feed-forward
and the position loop bring the tip to the wall. Along n, with the arm's apparent mass
Lambda, stiffness K_p = n^T K n, damping D_n and a wall of stiffness k, the loop is
Lambda s^3 + D_n s^2 + (K_p + (1 + k_f) k) s + k_i k = 0, stable (Routh) for
k_i < D_n (K_p + (1 + k_f) k) / (Lambda k).
"""

from __future__ import annotations

from typing import Any, NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control import _task_space as ts
from pegasus.control import cartesian_gains as cg
from pegasus.control._task_space import (
    _apply_wrench,
    _approach,
    _arm_terms,
    _force_reference,
    _normal_force,
)
from pegasus.control.base import Measurement
from pegasus.control.cartesian_gains import CartesianGains
from pegasus.control.compiled import CompiledController
from pegasus.dynamics.model import as_vector

FloatArray = NDArray[np.float64]


class ParallelParams(NamedTuple):
    """The compiled parallel force/position law's parameters (module docstring)."""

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
    """One sample (state: [q_prev, v_hat, integral of e_F [N s], s [m] of the approach])."""
    n = sample.q.shape[0]
    _arm_terms(p, sample, state)
    _approach(p.path, p.speed, sample.sample_time, state, 2 * n + 1, p.x_d, p.x_r, p.v_r)
    nv = p.normal
    f_r = _force_reference(p, state, 2 * n + 2, sample.sample_time)
    F = _normal_force(sample.measured_force, nv)
    ef = f_r - F
    if F > 0.0:
        state[2 * n] += ef * sample.sample_time
    push = f_r + p.kf * ef + p.ki * state[2 * n]
    for m in range(3):
        acc = -push * nv[m]
        for c in range(3):
            acc += (p.K[m, c] * (p.x_r[c] - p.tip[c])
                    + p.D[m, c] * (p.v_r[c] - p.xdot[c]))
        p.f[m] = acc
    _apply_wrench(p, sample.q, tau)


class ParallelForcePositionController(ts.TaskSpaceController, CompiledController):
    """Parallel force/position control at the tip (module docstring for the law).

    Args:
        robot: the controller's model.
        q_d: set point [rad], shape (n,) (x_d = tip there; posture target).
        normal: the model wall's normal (world axes, out of the wall).
        position_stiffness: K_p [N/m] >= 0 (isotropic; with damping).
        damping: D [N s/m] >= 0 (isotropic).
        gains: K and D as matrices (`pegasus.control.cartesian_gains`) instead of the two
            scalars above.
        force_ref: F_d [N] >= 0.
        force_gain: k_f [-] >= 0, proportional force gain.
        force_integral_gain: k_i [1/s] >= 0.
        approach_speed: v_a [m/s] >= 0 of the reference; 0: none.
        force_ramp: T_F [s] > 0, the force reference's rise time from 0 to F_d at the fastest.
        model_wall: the controller's wall model, needed when approach_speed > 0.
        posture_stiffness, posture_damping: null-space posture term [N m/rad], [N m s/rad].
        null_damping: eps [m^2] > 0.
        mode, velocity_bandwidth: as `pegasus.control.impedance.ImpedanceController`.

    Raises:
        ParameterError: a negative or non-finite gain (named), both or neither of the
            scalar gains and ``gains``, a wrong mode.
    """

    reads_force = True  # F = Sample.measured_force . n: a run needs a force sensor

    def __init__(self, robot: Any, q_d: ArrayLike, normal: ArrayLike, *,
                 position_stiffness: float | None = None, damping: float | None = None,
                 gains: CartesianGains | None = None, force_ref: float,
                 force_gain: float, force_integral_gain: float,
                 approach_speed: float = 0.0, model_wall: Any = None,
                 force_ramp: float = 0.05,
                 posture_stiffness: Any = 0.0, posture_damping: Any = 0.0,
                 null_damping: float = 1e-4, mode: str = "full",
                 velocity_bandwidth: float = 300.0) -> None:
        n = robot.n
        qd = np.array(as_vector("q_d", q_d, n), dtype=float)
        out = ts.check_mode(mode, velocity_bandwidth)
        nv = ts.unit_normal(normal)
        gains = cg.resolve("parallel", nv, gains,
                           dict(stiffness=position_stiffness, damping=damping))
        speed = ts.nonneg("parallel approach_speed [m/s]", approach_speed)
        wall_point, k_model = cg.model_wall_terms("parallel", speed, model_wall)
        x_d = np.array(robot.tip_position(qd), dtype=float)
        params = ParallelParams(
            plant=ts.packed_model(robot), x_d=x_d, normal=nv,
            K=np.array(gains.stiffness), D=np.array(gains.damping),
            force_ref=ts.nonneg("force_ref [N]", force_ref), speed=speed,
            path=ts.path_at(x_d, nv), wall_point=wall_point, model_stiffness=k_model,
            force_ramp=ts.positive("force_ramp [s]", force_ramp),
            x_r=np.zeros(3), v_r=np.zeros(3),
            kf=ts.nonneg("parallel force_gain [-]", force_gain),
            ki=ts.nonneg("parallel force_integral_gain [1/s]", force_integral_gain),
            q_d=qd,
            kq=ts.per_joint("parallel posture_stiffness [N m/rad]", posture_stiffness, n),
            dq=ts.per_joint("parallel posture_damping [N m s/rad]", posture_damping, n),
            null_damping=ts.positive("null_damping [m^2]", null_damping),
            output_mode=out, bandwidth=float(velocity_bandwidth), **ts.scratch(n))
        self.robot, self.q_d, self.gains = robot, qd, gains
        super().__init__(ts.compile_law(_parallel_law), params, n, state=np.zeros(2 * n + 3))

    def reset(self, measurement: Measurement) -> None:
        """Restart the velocity estimate, the force integral and the approach."""
        super().reset(measurement)
        p = cast(ParallelParams, self.params)
        ts.set_path(p.path, np.asarray(self.robot.tip_position(measurement.q), dtype=float),
                    p.x_d, p.normal)
