"""Admittance control: the measured force drives a virtual mass-spring-damper (compiled law).

Along the wall normal n (of the controller's model), the displacement e [m] of the
reference into the wall obeys

    M_a e'' + D_a e' + K_a e = F_d - F

(F the measured normal force: `Sample.measured_force` projected on the model normal n),
integrated at the control rate by implicit (backward) Euler,

    e'_{k+1} = (e'_k + Ts (F_d - F - K_a e_k) / M_a) / (1 + Ts D_a / M_a + Ts^2 K_a / M_a),
    e_{k+1} = e_k + Ts e'_{k+1},

stable at any rate (explicit or semi-implicit Euler needs Ts D_a / M_a < 2: 500 N s/m on
1 kg is at that bound at 250 Hz, where it chattered).
The reference x_r = x_0 - e n starts at the tip's normal coordinate at the first sample
(x_0: the tangential part of x_d, the tip at q_d, and the normal coordinate of the initial
tip), so out of contact the reference walks toward the wall at the speed F_d / D_a that the
damper sets. An inner Cartesian position loop (ros2_control's admittance controller's
structure with a Cartesian inner loop) tracks it:

    tau = G(q) + J^T (K_i (x_r - x) - D_i xdot) + N(q) (K_q (q_d - q) - D_q v),

K_i [N/m] and D_i [N s/m] symmetric 3 x 3 (`pegasus.control.cartesian_gains`: isotropic, or a
bandwidth and damping ratio on the arm's apparent mass at q_d).

With K_a = 0 (the default) the steady state is F = F_d exactly (the damper integrates the
force error); K_a > 0 leaves F_d - F = K_a e.
"""

from __future__ import annotations

from typing import Any, NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control import _task_space as ts
from pegasus.control import cartesian_gains as cg
from pegasus.control._task_space import _apply_wrench, _arm_terms, _normal_force
from pegasus.control.base import Measurement
from pegasus.control.cartesian_gains import CartesianGains
from pegasus.control.compiled import CompiledController
from pegasus.dynamics.model import as_vector

FloatArray = NDArray[np.float64]


class AdmittanceParams(NamedTuple):
    """The compiled admittance law's parameters (module docstring)."""

    plant: Any
    x_0: FloatArray
    normal: FloatArray
    mass: float
    damping: float
    stiffness: float
    force_ref: float
    K: FloatArray
    D: FloatArray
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


def _admittance_law(p: Any, state: Any, sample: Any, tau: Any) -> None:
    """One sample (state: [q_prev, v_hat, e [m], e' [m/s]])."""
    n = sample.q.shape[0]
    _arm_terms(p, sample, state)
    h = sample.sample_time
    e = state[2 * n]
    de = state[2 * n + 1]
    F = _normal_force(sample.measured_force, p.normal)
    de = ((de + h * (p.force_ref - F - p.stiffness * e) / p.mass)
          / (1.0 + h * p.damping / p.mass + h * h * p.stiffness / p.mass))
    e += de * h
    state[2 * n] = e
    state[2 * n + 1] = de
    for m in range(3):
        acc = 0.0
        for c in range(3):
            acc += (p.K[m, c] * (p.x_0[c] - e * p.normal[c] - p.tip[c])
                    - p.D[m, c] * p.xdot[c])
        p.f[m] = acc
    _apply_wrench(p, sample.q, tau)


class AdmittanceController(ts.TaskSpaceController, CompiledController):
    """Admittance control with a Cartesian inner position loop (module docstring).

    Args:
        robot: the controller's model.
        q_d: set point [rad], shape (n,) (tangential reference: the tip there; posture).
        normal: the model wall's normal (world axes, out of the wall).
        mass: M_a [kg] > 0.
        damping: D_a [N s/m] > 0.
        stiffness: K_a [N/m] >= 0.
        force_ref: F_d [N] >= 0.
        inner_stiffness: K_i [N/m] > 0 of the inner loop (isotropic; with inner_damping).
        inner_damping: D_i [N s/m] >= 0 (isotropic).
        gains: K_i and D_i as matrices (`pegasus.control.cartesian_gains`) instead of the
            two scalars above.
        posture_stiffness, posture_damping, null_damping, mode, velocity_bandwidth: as
            `pegasus.control.impedance.ImpedanceController`.

    Raises:
        ParameterError: a negative, zero (where > 0 is needed) or non-finite gain, named.
    """

    reads_force = True  # F = Sample.measured_force . n: a run needs a force sensor

    def __init__(self, robot: Any, q_d: ArrayLike, normal: ArrayLike, *, mass: float,
                 damping: float, stiffness: float, force_ref: float,
                 inner_stiffness: float | None = None, inner_damping: float | None = None,
                 gains: CartesianGains | None = None, posture_stiffness: Any = 0.0,
                 posture_damping: Any = 0.0, null_damping: float = 1e-4, mode: str = "full",
                 velocity_bandwidth: float = 300.0) -> None:
        n = robot.n
        qd = np.array(as_vector("q_d", q_d, n), dtype=float)
        out = ts.check_mode(mode, velocity_bandwidth)
        self.x_d = np.array(robot.tip_position(qd), dtype=float)
        if inner_stiffness is not None:
            ts.positive("admittance inner_stiffness [N/m]", inner_stiffness)
        gains = cg.resolve("admittance", ts.unit_normal(normal), gains,
                           dict(stiffness=inner_stiffness, damping=inner_damping))
        params = AdmittanceParams(
            plant=ts.packed_model(robot), x_0=self.x_d.copy(), normal=ts.unit_normal(normal),
            mass=ts.positive("admittance mass [kg]", mass),
            damping=ts.positive("admittance damping [N s/m]", damping),
            stiffness=ts.nonneg("admittance stiffness [N/m]", stiffness),
            force_ref=ts.nonneg("force_ref [N]", force_ref),
            K=np.array(gains.stiffness), D=np.array(gains.damping),
            q_d=qd,
            kq=ts.per_joint("admittance posture_stiffness [N m/rad]", posture_stiffness, n),
            dq=ts.per_joint("admittance posture_damping [N m s/rad]", posture_damping, n),
            null_damping=ts.positive("null_damping [m^2]", null_damping),
            output_mode=out, bandwidth=float(velocity_bandwidth), **ts.scratch(n))
        self.robot, self.q_d, self.gains = robot, qd, gains
        super().__init__(ts.compile_law(_admittance_law), params, n,
                         state=np.zeros(2 * n + 2))

    def reset(self, measurement: Measurement) -> None:
        """Restart the virtual dynamics at rest at the measured tip's normal coordinate."""
        super().reset(measurement)
        p = cast(AdmittanceParams, self.params)
        nv = p.normal
        tip = np.asarray(self.robot.tip_position(measurement.q), dtype=float)
        p.x_0[:] = self.x_d - float(nv @ (self.x_d - tip)) * nv
