"""The plant's right-hand side with Pinocchio: rigid arm, Dahl friction, compliant wall.

State y = (q, v, z) in the model's coordinates: joint positions [rad], velocities [rad/s] and
the Dahl friction state [N m]. With the torque tau [N m] held by the controller (ZOH), the
right-hand side of eqs 1-6 of the paper is

    M(q) dv/dt = tau + tau_c(q, v) + w1(t) - C(q, v) v - G(q) - (sigma0 v + z),   (1), (4)
    dz/dt      = sigma1 v - sigma1 |v| z / Fc + w2(t),                            (5)

with tau_c = J(q)^T F n the wall's torque, F = k max(0, -g) - c dg/dt clamped at >= 0 (eq 6,
`pegasus.dynamics.contact`). M a = ... is solved by Pinocchio's articulated-body algorithm in
URDF coordinates (q_urdf = T q, tau_urdf = T^-T tau, `pegasus.dynamics.coordinates`).

`_Plant` is the straightforward implementation: the test oracle of the compiled kernels (the
"reference" method of `pegasus.simulator.IntegratorOptions`), and the source of the compiled
kernels' parameters (`pegasus.integration.kernel_params`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pegasus.dynamics.contact import Wall
from pegasus.dynamics.friction import DahlFriction
from pegasus.dynamics.model import RobotModel
from pegasus.errors import ParameterError

FloatArray = NDArray[np.float64]
Signal = Callable[[float], FloatArray]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class _Plant:
    """The right-hand side of the plant with Pinocchio data reused across calls."""

    def __init__(
        self,
        robot: RobotModel,
        wall: Wall | None,
        friction: DahlFriction | None,
        torque_disturbance: Signal | None,
        friction_disturbance: Signal | None,
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.fid = robot.tip_frame_id
        self.n = robot.n
        self.pin_q = robot.configuration.to_pin  # n angles -> Pinocchio's configuration
        cm = robot.coordinates
        self.identity = cm.is_identity
        self.T = cm.T
        self.T_inv = cm.T_inv
        self.T_inv_T = np.ascontiguousarray(cm.T_inv.T)
        self.wall = wall
        if wall is not None:
            self.wn = wall.n.copy()
            self.wp = wall.p.copy()
            self.k = wall.stiffness
            self.c = wall.damping
        if friction is not None and friction.n != self.n:
            raise ParameterError(
                f"friction has parameters for {friction.n} joints; the robot has {self.n}"
            )
        self.friction = friction
        if friction is not None:
            self.s0 = np.asarray(friction.sigma0)
            self.s1 = np.asarray(friction.sigma1)
            self.s1_fc = self.s1 / np.asarray(friction.coulomb)
        self.w1 = torque_disturbance
        self.w2 = friction_disturbance
        self.tau = np.zeros(self.n)
        self.evaluations = 0

    def _to_urdf(self, x: FloatArray) -> FloatArray:
        return x if self.identity else self.T @ x

    def tip(self, q: FloatArray) -> FloatArray:
        pin.forwardKinematics(self.model, self.data, self.pin_q(self._to_urdf(q)))
        return np.asarray(pin.updateFramePlacement(self.model, self.data, self.fid).translation)

    def jacobian(self, q: FloatArray) -> FloatArray:
        J = pin.computeFrameJacobian(self.model, self.data, self.pin_q(self._to_urdf(q)), self.fid,
                                     _LWA)
        J = np.asarray(J).reshape(6, self.n)[:3]
        return J if self.identity else J @ self.T

    def gap(self, q: FloatArray) -> float:
        if self.wall is None:
            return math.inf
        return float(self.wn @ (self.tip(q) - self.wp))

    def contact(self, q: FloatArray, v: FloatArray) -> tuple[float, float, FloatArray]:
        """Gap [m], force magnitude [N] and joint torque of the wall [N m]."""
        n = self.n
        if self.wall is None:
            return math.inf, 0.0, np.zeros(n)
        g = float(self.wn @ (self.tip(q) - self.wp))
        if g >= 0.0:
            return g, 0.0, np.zeros(n)
        J = self.jacobian(q)
        rate = float(self.wn @ (J @ v)) if self.c > 0.0 else 0.0
        F = -self.k * g - self.c * rate
        if F <= 0.0:
            return g, 0.0, np.zeros(n)
        return g, F, J.T @ (F * self.wn)

    def rhs(self, t: float, y: FloatArray) -> FloatArray:
        n = self.n
        self.evaluations += 1
        q = y[:n]
        v = y[n : 2 * n]
        z = y[2 * n :]
        _, _, tau_c = self.contact(q, v)
        tau = self.tau + tau_c
        if self.w1 is not None:
            tau = tau + self.w1(t)
        dz = np.zeros(n)
        if self.friction is not None:
            tau = tau - self.s0 * v - z
            dz = self.s1 * v - self.s1_fc * np.abs(v) * z
            if self.w2 is not None:
                dz = dz + self.w2(t)
        if self.identity:
            a = pin.aba(self.model, self.data, self.pin_q(q), v, tau)
        else:
            a = self.T_inv @ pin.aba(
                self.model, self.data, self.pin_q(self.T @ q), self.T @ v, self.T_inv_T @ tau
            )
        out = np.empty(3 * n)
        out[:n] = v
        out[n : 2 * n] = a
        out[2 * n :] = dz
        return out


def _sinusoid_params(w: Signal | None, n: int) -> FloatArray | None:
    """(4, n) [amplitude, omega, phase, offset] of a `Sinusoid`, zeros for None, else None."""
    from pegasus.disturbances import Sinusoid

    if w is None:
        return np.zeros((4, n))
    if type(w) is not Sinusoid or w.n != n:
        return None
    return np.array([w.amplitude, w.omega, w.phase, w.offset], dtype=float)
