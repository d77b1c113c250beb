"""Packing of the PD and computed-torque baselines for the compiled sample loop.

`PdParams` / `_PdKernel` (`pegasus.integration.kernels_laws._k_pd`) and `CtParams` /
`_CtKernel` (`_k_ct`): the same door as the paper's law (`pegasus.integration.
controller_params._LawKernel`), with the wall-model, estimator and model-scratch fields
shared with `SmcParams`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from pegasus.integration.controller_params import (
    _estimator_fields,
    _LawKernel,
    _model_scratch,
    _wall_model_fields,
)
from pegasus.integration.kernel_params import _kernel_params
from pegasus.integration.plant import _Plant

FloatArray = NDArray[np.float64]


class PdParams(NamedTuple):
    """`PDGravityController` compiled (`pegasus.integration.kernels._k_pd`).

    plant: the controller's robot packed for the kernels; q_d [rad], kp [N m/rad], kd
    [N m s/rad], tau_ff [N m] (n,); output_mode; diff_pole, diff_ts [s] of the filtered
    difference; scratch x3, q_urdf, zero, h_urdf, g (n,); telemetry (n,): x3.
    """

    plant: Any
    q_d: FloatArray
    kp: FloatArray
    kd: FloatArray
    tau_ff: FloatArray
    output_mode: bool
    diff_pole: float
    diff_ts: float
    x3: FloatArray
    q_urdf: FloatArray
    zero: FloatArray
    h_urdf: FloatArray
    g: FloatArray
    telemetry: FloatArray


class _PdKernel(_LawKernel):
    """A `PDGravityController` as `_k_pd`: the controller's own torque runs this kernel."""

    @classmethod
    def pack(cls, ctrl: Any) -> _PdKernel | None:
        """Pack ``ctrl`` after its estimator's reset, or None if the robot is unsupported."""
        from pegasus.integration.kernels import _compiled

        Pc = _kernel_params(_Plant(ctrl.robot, None, None, None, None))
        if Pc is None:
            return None
        n = ctrl.n
        est = ctrl._estimator
        output = est.mode == "output"
        diff = est._diff
        params = PdParams(
            plant=Pc, q_d=np.array(ctrl.q_d, dtype=float), kp=np.array(ctrl.kp, dtype=float),
            kd=np.array(ctrl.kd, dtype=float), tau_ff=np.array(ctrl.tau_ff, dtype=float),
            output_mode=output,
            diff_pole=float(diff._a) if output else 0.0,
            diff_ts=float(diff._ts) if output else 0.0,
            x3=np.zeros(n), q_urdf=np.zeros(n), zero=np.zeros(n), h_urdf=np.zeros(n),
            g=np.zeros(n), telemetry=np.zeros(n),
        )
        state = np.zeros(2 * n)
        if output:
            state[0:n], state[n:] = diff._q_prev, diff._v
        return cls(_compiled()["_k_pd"], params, state, params.telemetry, n)

    telemetry_keys = ("x3_hat",)


class CtParams(NamedTuple):
    """`ComputedTorqueController` compiled (`pegasus.integration.kernels._k_ct`).

    plant: the controller's robot packed for the kernels; q_d [rad], kp [1/s^2], kd [1/s],
    sigma0 [N m s/rad] (n,). The estimators' constants and the wall model have the names
    and meanings of `SmcParams` (the two laws share `_k_estimate` and `_k_model_terms`).
    The remaining fields are scratch, and telemetry (2 n,): [x3, x4].
    """

    plant: Any
    q_d: FloatArray
    kp: FloatArray
    kd: FloatArray
    sigma0: FloatArray
    output_mode: bool
    dahl_model: bool
    jacobian_feedforward: bool
    has_wall_model: bool
    wall_normal: FloatArray
    wall_point: FloatArray
    wall_stiffness: float
    wall_damping: float
    diff_pole: float
    diff_ts: float
    dahl_ts: float
    dahl_sigma1: FloatArray
    dahl_coulomb: FloatArray
    x3: FloatArray
    x4: FloatArray
    inner: FloatArray
    q_urdf: FloatArray
    x3_urdf: FloatArray
    h_urdf: FloatArray
    h: FloatArray
    tau_c: FloatArray
    M_urdf: FloatArray
    M: FloatArray
    TM: FloatArray
    tip: FloatArray
    tip_jacobian_urdf: FloatArray
    tip_jacobian: FloatArray
    telemetry: FloatArray


class _CtKernel(_LawKernel):
    """A `ComputedTorqueController` as `_k_ct`: the controller's own torque runs this kernel.

    The controller object stays the owner of the estimators' state: `load` copies it into
    the state array [q_prev, v_hat, z_hat] (3 n,) and `store` copies it back.
    """

    telemetry_keys = ("x3_hat", "x4_hat")

    def __init__(self, ctrl: Any, params: CtParams) -> None:
        from pegasus.integration.kernels import _compiled

        super().__init__(_compiled()["_k_ct"], params, np.zeros(3 * ctrl.n),
                         params.telemetry, ctrl.n)
        self.ctrl = ctrl

    @classmethod
    def pack(cls, ctrl: Any) -> _CtKernel | None:
        """Pack ``ctrl`` after its estimator's reset, or None if the robot is unsupported."""
        Pc = _kernel_params(_Plant(ctrl.robot, None, None, None, None))
        if Pc is None:
            return None
        n = ctrl.n
        est = ctrl._estimator
        wall = ctrl.wall
        output = est.mode == "output"
        params = CtParams(
            plant=Pc, q_d=np.array(ctrl.q_d, dtype=float), kp=np.array(ctrl.kp, dtype=float),
            kd=np.array(ctrl.kd, dtype=float), sigma0=np.array(ctrl._sigma0, dtype=float),
            output_mode=output, dahl_model=est.friction is not None,
            jacobian_feedforward=True, **_wall_model_fields(wall),
            **_estimator_fields(est, output, n),
            x3=np.zeros(n), x4=np.zeros(n), **_model_scratch(n),
            telemetry=np.zeros(2 * n),
        )
        k = cls(ctrl, params)
        k.load()
        return k

    def load(self) -> None:
        """Copy the controller's estimator state into the state array."""
        n, est, cs = self.n, self.ctrl._estimator, self.state
        if est.mode == "output":
            cs[0:n], cs[n : 2 * n] = est._diff._q_prev, est._diff._v
            if est._dahl is not None:
                cs[2 * n : 3 * n] = est._dahl._z

    def store(self) -> None:
        """Write the state array back into the controller's estimators."""
        n, c, cs = self.n, self.ctrl, self.state
        est = c._estimator
        if est.mode == "output":
            est._diff._q_prev = cs[0:n].copy()
            est._diff._v = cs[n : 2 * n].copy()
            if est._dahl is not None:
                est._dahl._z = cs[2 * n : 3 * n].copy()
        c._tele = {"x3_hat": self.tele[0:n].copy(), "x4_hat": self.tele[n:].copy()}
