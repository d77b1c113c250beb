"""Packing of a `SlidingModeController` into the arrays of the compiled law (`_k_smc`).

The compiled simulator runs the paper's controller (law 13 with the H-infinity attenuator of
eqs 35-36 and the output-feedback estimators) as a numba kernel instead of the Python
object when the controller is one it implements; every other controller runs in Python.
`_ControllerKernel` holds the packed arrays; the controller object stays the owner of the
state: it is reset in Python, packed, advanced by the kernel, and written back
(`store`) when the run ends, so after `simulate` the object is exactly where the Python path
would have left it (to rounding).

Layout of C (n joints): C[0] (8, n): q_d, lambda, mu, nu, beta, sigma0, phi, the
attenuator's q_d; C[1] (8,) int: output mode, has attenuator, boundary-layer switching,
beta in acceleration units, printed law, Jacobian contact feed-forward, friction model, wall
model; C[2] (8,): wall normal, wall point [m], k [N/m], damping [N s/m]; C[3] (4,): Ts of
the integrators, the differentiator's pole a and Ts, the Dahl estimator's Ts [s]; C[4]
(2, n): sigma1, Fc; C[5:8]: the attenuator's Ad (2n, 2n), Bd (2n, n), Ck (n, 2n);
C[8:12]: scratch. The state cs (7 n,) is [x1, eta, q_prev, v_hat, z_hat, xi].
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.integration.kernel_params import _kernel_params
from pegasus.integration.plant import _Plant

FloatArray = NDArray[np.float64]

TELEMETRY_KEYS = ("s", "u_inf", "x3_hat", "x4_hat", "contact_force_model")


def split_telemetry(rows: FloatArray, n: int) -> dict[str, FloatArray]:
    """Telemetry rows (..., 4 n + 1) of the compiled law, named as the Python controller names them.

    s, u_inf, x3_hat, x4_hat (n each) and contact_force_model (1).
    """
    return {key: rows[..., j * n : min((j + 1) * n, 4 * n + 1)].copy()
            for j, key in enumerate(TELEMETRY_KEYS)}


class _ControllerKernel:
    """A SlidingModeController packed for `_k_smc`, or `pack` returns None."""

    def __init__(self, ctrl: Any, Pc: tuple[Any, ...], C: tuple[Any, ...]) -> None:
        from pegasus.integration.kernels import _compiled

        self._k_smc = _compiled()["_k_smc"]
        self.ctrl = ctrl
        self.Pc = Pc
        self.C = C
        n = ctrl.n
        self.n = n
        self.cs = np.zeros(7 * n)
        self.u = np.zeros(n)
        self.tele = np.zeros(4 * n + 1)
        self.qm = np.zeros(n)  # measured q, scratch of the compiled sample loop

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
    def pack(cls, ctrl: Any) -> _ControllerKernel | None:
        """Pack ``ctrl`` after its `reset`, or None if it is not supported."""
        if not cls.supported(ctrl):
            return None
        Pc = _kernel_params(_Plant(ctrl.robot, None, None, None, None))
        if Pc is None:
            return None
        n = ctrl.n
        est = ctrl._estimator
        G = np.zeros((8, n))
        G[0] = ctrl.q_d
        G[1], G[2], G[3], G[4] = ctrl._lam, ctrl._mu, ctrl._nu, ctrl._beta
        G[5] = ctrl._sigma0
        G[6] = ctrl.phi
        att = ctrl.attenuator
        wall = ctrl.wall
        fr = ctrl.friction
        flags = np.array(
            [
                ctrl.mode == "output",
                att is not None,
                ctrl.switching == "boundary-layer",
                ctrl.beta_mode == "accel",
                ctrl.printed_law,
                ctrl.contact_feedforward == "jacobian",
                fr is not None,
                wall is not None,
            ],
            dtype=np.int64,
        )
        wl = np.zeros(8)
        if wall is not None:
            wl[0:3], wl[3:6], wl[6], wl[7] = wall.n, wall.p, wall.stiffness, wall.damping
        sc = np.zeros(4)
        sc[0] = ctrl._ts
        dahl = np.ones((2, n))
        if ctrl.mode == "output":
            sc[1], sc[2] = est._diff._a, est._diff._ts
            if est._dahl is not None:
                sc[3] = est._dahl._ts
                dahl[0], dahl[1] = est._dahl._s1, est._dahl._fc
        if att is not None:
            G[7] = att.q_d
            Ad, Bd = (np.array(m, dtype=float) for m in att.discrete_matrices)
            Ck = np.array(att.synthesis.Ck, dtype=float)
        else:
            Ad, Bd, Ck = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, n)), np.zeros((n, 2 * n))
        C = (
            G, flags, wl, sc, dahl, Ad, Bd, Ck,
            np.zeros((12, n)), np.zeros((3, n, n)), np.zeros(2 * n), np.zeros((3, n)),
        )
        k = cls(ctrl, Pc, C)
        k.load()
        return k

    def step(self, q: FloatArray, v: FloatArray, z: FloatArray) -> None:
        """One sample: torque into ``self.u`` [N m], telemetry into ``self.tele``."""
        self._k_smc(self.Pc, self.C, self.cs, q, v, z, self.u, self.tele)

    def load(self) -> None:
        """Copy the controller object's state into cs."""
        c, n, cs = self.ctrl, self.n, self.cs
        cs[0:n], cs[n : 2 * n] = c.x1, c.eta
        est = c._estimator
        if c.mode == "output":
            cs[2 * n : 3 * n] = est._diff._q_prev
            cs[3 * n : 4 * n] = est._diff._v
            if est._dahl is not None:
                cs[4 * n : 5 * n] = est._dahl._z
        if c.attenuator is not None:
            cs[5 * n : 7 * n] = c.attenuator._xi

    def telemetry(self) -> dict[str, FloatArray]:
        """The last sample's telemetry, as `SlidingModeController.telemetry` gives it."""
        return split_telemetry(self.tele, self.n)

    def store(self) -> None:
        """Write cs and the last telemetry back into the controller object."""
        c, n, cs = self.ctrl, self.n, self.cs
        c.x1, c.eta = cs[0:n].copy(), cs[n : 2 * n].copy()
        est = c._estimator
        if c.mode == "output":
            est._diff._q_prev = cs[2 * n : 3 * n].copy()
            est._diff._v = cs[3 * n : 4 * n].copy()
            if est._dahl is not None:
                est._dahl._z = cs[4 * n : 5 * n].copy()
        if c.attenuator is not None:
            c.attenuator._xi = cs[5 * n : 7 * n].copy()
        c._tele = self.telemetry()
