"""Packing of a controller for the compiled sample loop: the door of compiled laws.

The compiled simulator calls a controller's law inside its sample loop
(`pegasus.integration.kernels._k_samples`) when the controller is a compiled one: a
`pegasus.control.compiled.CompiledController` (a user's law) or a `SlidingModeController`
that the paper's compiled law `_k_smc` implements exactly (law 13 with the H-infinity
attenuator of eqs 35-36 and the output-feedback estimators); every other controller runs in
Python. `_LawKernel` holds what the loop passes to the law: the law, its parameters (a named
tuple), its state array and its telemetry row. For the paper's law (`_SmcKernel`) the
controller object stays the owner of the state: it is reset in Python, packed into
`SmcParams` and the state array [x1, eta, q_prev, v_hat, z_hat, xi, delta] (7 n + 1,),
advanced by the
kernel, and written back (`store`) when the run ends, so after `simulate` the object is
exactly where the Python path would have left it (to rounding).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from pegasus.integration.kernel_params import _kernel_params
from pegasus.integration.plant import _Plant

FloatArray = NDArray[np.float64]

TELEMETRY_KEYS = ("s", "u_inf", "x3_hat", "x4_hat", "contact_force_model")
#: telemetry of the force loop (force feedback on the paper's law): delta [m], F_d - F [N]
FORCE_LOOP_KEYS = ("force_offset_m", "force_error_N")


def split_telemetry(rows: FloatArray, n: int) -> dict[str, FloatArray]:
    """Telemetry rows (..., 4 n + 1) of the compiled law, named as the Python controller names them.

    s, u_inf, x3_hat, x4_hat (n each) and contact_force_model (1).
    """
    return {key: rows[..., j * n : min((j + 1) * n, 4 * n + 1)].copy()
            for j, key in enumerate(TELEMETRY_KEYS)}


class SmcParams(NamedTuple):
    """The paper's compiled law `_k_smc`: gains, options, model, observer matrices, scratch.

    Per joint (n,): q_d [rad], lambda_, mu, nu [1/s], beta [N m or rad/s^2], sigma0
    [N m s/rad], phi (boundary layer of s), attenuator_q_d [rad]. Options (bool):
    output_mode, has_attenuator, boundary_layer (else sign switching), beta_in_acceleration,
    printed_law (eq 13 as printed), jacobian_feedforward (tau_c = J^T F n), dahl_model
    (the controller's friction model), has_wall_model. The controller's wall: wall_normal,
    wall_point [m], wall_stiffness [N/m], wall_damping [N s/m]. Sample times [s]:
    integrator_ts (x1, eta), diff_ts with diff_pole a (the filtered difference), dahl_ts;
    dahl_sigma1, dahl_coulomb (n,) of the Dahl estimate. The attenuator's exact ZOH
    matrices Ad (2n, 2n), Bd (2n, n) and its output Ck (n, 2n). plant: the controller's
    robot packed for the kernels (`pegasus.integration.kernel_params`). The remaining
    fields up to telemetry are scratch the law overwrites, and telemetry (4 n + 1,):
    [s, u_inf, x3, x4, F], or (4 n + 3,) with [delta, F_d - F] appended under force
    feedback.

    Force feedback (an extension beyond the paper, `_k_force_set_point`): force_integral
    (on), measured_feedforward (tau_c from the measured force), force_ref F_d [N],
    force_gain g = k_I / k_model [m / (N s)], force_threshold F_on [N] (below it: out of
    contact), set_point_direction d = J(q_d)^+ n [rad/m] (n,), normal_row w = J(q_d)^T n
    [m/rad] (n,) and seek_distance F_on / k_model [m] (the integrator runs out of contact
    only with the tip that close to its set point); scratch set_point,
    attenuator_set_point (n,) and force_loop (2,): [delta, e_F].
    """

    plant: Any
    q_d: FloatArray
    lambda_: FloatArray
    mu: FloatArray
    nu: FloatArray
    beta: FloatArray
    sigma0: FloatArray
    phi: FloatArray
    attenuator_q_d: FloatArray
    output_mode: bool
    has_attenuator: bool
    boundary_layer: bool
    beta_in_acceleration: bool
    printed_law: bool
    jacobian_feedforward: bool
    dahl_model: bool
    has_wall_model: bool
    wall_normal: FloatArray
    wall_point: FloatArray
    wall_stiffness: float
    wall_damping: float
    integrator_ts: float
    diff_pole: float
    diff_ts: float
    dahl_ts: float
    dahl_sigma1: FloatArray
    dahl_coulomb: FloatArray
    Ad: FloatArray
    Bd: FloatArray
    Ck: FloatArray
    x2: FloatArray
    x3: FloatArray
    x4: FloatArray
    u_inf: FloatArray
    s: FloatArray
    switch: FloatArray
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
    xi_next: FloatArray
    telemetry: FloatArray
    force_integral: bool
    measured_feedforward: bool
    force_ref: float
    force_gain: float
    force_threshold: float
    set_point_direction: FloatArray
    normal_row: FloatArray
    seek_distance: float
    set_point: FloatArray
    attenuator_set_point: FloatArray
    force_loop: FloatArray


class _LawKernel:
    """A compiled law as the sample loop calls it: ``law(params, state, sample, u)``."""

    def __init__(self, law: Any, params: Any, state: FloatArray, tele: FloatArray,
                 n: int) -> None:
        self.law, self.params, self.state, self.tele, self.n = law, params, state, tele, n
        self.u = np.zeros(n)
        self.qm = np.zeros(n)  # measured q, scratch of the compiled sample loop
        from pegasus.integration.kernels import samples_loop

        self.loop = samples_loop(law)  # `_k_samples` calling this law

    @classmethod
    def of(cls, ctrl: Any) -> _LawKernel | None:
        """The kernel of a compiled controller (after its `reset`), or None (Python)."""
        from pegasus.control.baselines import ComputedTorqueController, PDGravityController
        from pegasus.control.compiled import CompiledController
        from pegasus.integration.baseline_params import _CtKernel

        if isinstance(ctrl, CompiledController):
            return cls(ctrl.law, ctrl.params, ctrl.state, ctrl.tele, ctrl.n)
        if type(ctrl) is PDGravityController and "torque" not in vars(ctrl):
            return ctrl._kernel
        if type(ctrl) is ComputedTorqueController and "torque" not in vars(ctrl):
            kc: _LawKernel | None = ctrl._kernel
            if isinstance(kc, _CtKernel):
                kc.load()
            return kc
        k = getattr(ctrl, "_kernel", None)
        if (isinstance(k, _SmcKernel) and k.ctrl is ctrl and k.attenuator is ctrl.attenuator
                and _SmcKernel.supported(ctrl)):
            k.load()  # the kernel the controller packed at its reset (its own torque runs it)
            return k
        return _SmcKernel.pack(ctrl)

    def step(self, sample: Any) -> None:
        """One sample: torque into ``self.u`` [N m], telemetry into ``self.tele``."""
        self.law(self.params, self.state, sample, self.u)

    def store(self) -> None:
        """Write the state back into the controller object (a user's law: shared already)."""

    #: names of the n-wide telemetry columns the law writes into ``tele`` (none: a user's law)
    telemetry_keys: tuple[str, ...] = ()

    def record_telemetry(self, rec: Any, t: FloatArray, rows: FloatArray) -> None:
        """Record telemetry rows (K, len(tele)) at the times t (K,)."""
        n = self.n
        if self.telemetry_keys:
            rec.add_telemetry_columns(
                t, {k: rows[:, j * n : (j + 1) * n] for j, k in enumerate(self.telemetry_keys)})



def _wall_model_fields(wall: Any) -> dict[str, Any]:
    """The wall-model fields shared by `SmcParams` and `CtParams` (zeros without a wall)."""
    return dict(
        has_wall_model=wall is not None,
        wall_normal=np.array(wall.n, dtype=float) if wall is not None else np.zeros(3),
        wall_point=np.array(wall.p, dtype=float) if wall is not None else np.zeros(3),
        wall_stiffness=float(wall.stiffness) if wall is not None else 0.0,
        wall_damping=float(wall.damping) if wall is not None else 0.0,
    )


def _estimator_fields(est: Any, output: bool, n: int) -> dict[str, Any]:
    """The output-feedback estimators' constants shared by `SmcParams` and `CtParams`."""
    dahl = output and est._dahl is not None

    def vec(x: Any) -> FloatArray:
        return np.array(np.broadcast_to(np.asarray(x, dtype=float), (n,)))

    return dict(
        diff_pole=float(est._diff._a) if output else 0.0,
        diff_ts=float(est._diff._ts) if output else 0.0,
        dahl_ts=float(est._dahl._ts) if dahl else 0.0,
        dahl_sigma1=vec(est._dahl._s1) if dahl else np.ones(n),
        dahl_coulomb=vec(est._dahl._fc) if dahl else np.ones(n),
    )


def _model_scratch(n: int) -> dict[str, Any]:
    """Scratch of `_k_model_terms` (shared by `SmcParams` and `CtParams`)."""
    return dict(
        inner=np.zeros(n), q_urdf=np.zeros(n), x3_urdf=np.zeros(n), h_urdf=np.zeros(n),
        h=np.zeros(n), tau_c=np.zeros(n),
        M_urdf=np.zeros((n, n)), M=np.zeros((n, n)), TM=np.zeros((n, n)),
        tip=np.zeros(3), tip_jacobian_urdf=np.zeros((3, n)), tip_jacobian=np.zeros((3, n)),
    )


def _force_loop_fields(ctrl: Any, wall: Any, n: int) -> dict[str, Any]:
    """The force-feedback fields of `SmcParams` (zeros when the loop is off)."""
    on = ctrl.force_feedback == "integral"
    return dict(
        force_integral=on,
        measured_feedforward=on and ctrl.force_feedforward == "measured",
        force_ref=float(ctrl.force_ref) if on else 0.0,
        force_gain=float(ctrl.force_integral_gain / wall.stiffness) if on else 0.0,
        force_threshold=float(ctrl.force_contact_threshold),
        set_point_direction=np.array(ctrl.set_point_direction, dtype=float),
        normal_row=np.array(ctrl.normal_row, dtype=float),
        seek_distance=float(ctrl.force_contact_threshold / wall.stiffness) if on else 0.0,
        set_point=np.zeros(n), attenuator_set_point=np.zeros(n), force_loop=np.zeros(2),
    )


class _SmcKernel(_LawKernel):
    """A SlidingModeController packed for `_k_smc`, or `pack` returns None."""

    def __init__(self, ctrl: Any, params: SmcParams) -> None:
        from pegasus.integration.kernels import _compiled

        super().__init__(_compiled()["_k_smc"], params, np.zeros(7 * ctrl.n + 1),
                         params.telemetry, ctrl.n)
        self.ctrl = ctrl
        self.attenuator = ctrl.attenuator  # the attenuator packed (its matrices are in params)

    def record_telemetry(self, rec: Any, t: FloatArray, rows: FloatArray) -> None:
        """The law's row layout [s, u_inf, x3_hat, x4_hat, F] (`split_telemetry`).

        With force feedback the two last columns, [delta, F_d - F], are recorded as
        `FORCE_LOOP_KEYS`.
        """
        w = 4 * self.n + 1
        rec.add_telemetry_rows(t, rows[:, :w])
        if rows.shape[1] > w:
            rec.add_telemetry_extra(
                {k: rows[:, w + j : w + j + 1] for j, k in enumerate(FORCE_LOOP_KEYS)})

    @staticmethod
    def supported(ctrl: Any) -> bool:
        """True if `_k_smc` implements this controller exactly."""
        from pegasus.control.sliding_mode import SlidingModeController
        from pegasus.observer.hinf_observer import HinfObserver

        if type(ctrl) is not SlidingModeController or "torque" in vars(ctrl):
            return False
        if ctrl.contact_feedforward == "printed":
            return False
        att = ctrl.attenuator
        if att is not None and (
            type(att) is not HinfObserver or "update" in vars(att) or att.g1 != "linear"
        ):
            return False
        return True

    @classmethod
    def pack(cls, ctrl: Any) -> _SmcKernel | None:
        """Pack ``ctrl`` after its `reset`, or None if it is not supported."""
        if not cls.supported(ctrl):
            return None
        Pc = _kernel_params(_Plant(ctrl.robot, None, None, None, None))
        if Pc is None:
            return None
        n = ctrl.n
        est = ctrl._estimator
        att = ctrl.attenuator
        wall = ctrl.wall
        output = ctrl.mode == "output"
        if att is not None:
            Ad, Bd = (np.array(m, dtype=float) for m in att.discrete_matrices)
            Ck = np.array(att.synthesis.Ck, dtype=float)
        else:
            Ad, Bd, Ck = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, n)), np.zeros((n, 2 * n))

        def vec(x: Any) -> FloatArray:
            return np.array(np.broadcast_to(np.asarray(x, dtype=float), (n,)))

        params = SmcParams(
            plant=Pc,
            q_d=vec(ctrl.q_d), lambda_=vec(ctrl._lam), mu=vec(ctrl._mu), nu=vec(ctrl._nu),
            beta=vec(ctrl._beta), sigma0=vec(ctrl._sigma0), phi=vec(ctrl.phi),
            attenuator_q_d=vec(att.q_d) if att is not None else np.zeros(n),
            output_mode=output,
            has_attenuator=att is not None,
            boundary_layer=ctrl.switching == "boundary-layer",
            beta_in_acceleration=ctrl.beta_mode == "accel",
            printed_law=bool(ctrl.printed_law),
            jacobian_feedforward=ctrl.contact_feedforward == "jacobian",
            dahl_model=ctrl.friction is not None,
            **_wall_model_fields(wall),
            integrator_ts=float(ctrl._ts),
            **_estimator_fields(est, output, n),
            Ad=Ad, Bd=Bd, Ck=Ck,
            x2=np.zeros(n), x3=np.zeros(n), x4=np.zeros(n), u_inf=np.zeros(n), s=np.zeros(n),
            switch=np.zeros(n), **_model_scratch(n),
            xi_next=np.zeros(2 * n),
            telemetry=np.zeros(4 * n + (3 if ctrl.force_feedback == "integral" else 1)),
            **_force_loop_fields(ctrl, wall, n),
        )
        k = cls(ctrl, params)
        k.load()
        return k

    def load(self) -> None:
        """Copy the controller object's state into cs."""
        c, n, cs = self.ctrl, self.n, self.state
        cs[0:n], cs[n : 2 * n] = c.x1, c.eta
        est = c._estimator
        if c.mode == "output":
            cs[2 * n : 3 * n] = est._diff._q_prev
            cs[3 * n : 4 * n] = est._diff._v
            if est._dahl is not None:
                cs[4 * n : 5 * n] = est._dahl._z
        if c.attenuator is not None:
            cs[5 * n : 7 * n] = c.attenuator._xi
        cs[7 * n] = c.force_offset

    def telemetry(self) -> dict[str, FloatArray]:
        """The last sample's telemetry, as `SlidingModeController.telemetry` gives it."""
        w = 4 * self.n + 1
        out = split_telemetry(self.tele[:w], self.n)
        for j, key in enumerate(FORCE_LOOP_KEYS[: self.tele.shape[0] - w]):
            out[key] = self.tele[w + j : w + j + 1].copy()
        return out

    def store(self) -> None:
        """Write cs and the last telemetry back into the controller object."""
        c, n, cs = self.ctrl, self.n, self.state
        c.x1, c.eta = cs[0:n].copy(), cs[n : 2 * n].copy()
        est = c._estimator
        if c.mode == "output":
            est._diff._q_prev = cs[2 * n : 3 * n].copy()
            est._diff._v = cs[3 * n : 4 * n].copy()
            if est._dahl is not None:
                est._dahl._z = cs[4 * n : 5 * n].copy()
        if c.attenuator is not None:
            c.attenuator._xi = cs[5 * n : 7 * n].copy()
        c.force_offset = float(cs[7 * n])
        c._tele = self.telemetry()
