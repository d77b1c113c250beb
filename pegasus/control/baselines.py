"""Baseline controllers to compare rebounds against, behind the same `Controller` interface.

* `PDGravityController`: tau = G(q) - Kp x2 - Kd x3 - tau_c(q_d; F_d), a PD law with gravity
  compensation and the static feed-forward of the desired contact torque (without it a PD law
  cannot press the wall at all at q_d). Its stiffness must exceed the wall's negative
  stiffness on the joints: pushing F along link 2 adds dtau_c3/dq3 = F l2 = 7.4 N m/rad at
  q_d (a column in compression), so Kp3 < 7.4 N m/rad buckles the elbow away from q_d.
* `ComputedTorqueController`: the same model cancellation as (13) (M, C, G, friction,
  contact) toward a PD target, tau = M(q)(-Kp x2 - Kd x3) + C x3 + G + sigma0 x3 + x4 -
  tau_c(q): no switching, no integral action. The paper scenario's gains Kp = lambda mu + nu,
  Kd = lambda + mu are the proportional-derivative part of the sliding law (s' = -lambda s
  with s = mu x2 + x3, plus nu x2), so the comparison isolates the integral surface and the
  switching.
* Sliding mode without the H-infinity term is `SlidingModeController(attenuator=None)`.

x2 = q - q_d, x3 = v (true or estimated, `JointStateEstimator`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control.base import Controller, Measurement
from pegasus.control.sliding_mode import _gain, _measured
from pegasus.dynamics.contact import Wall, contact_torque
from pegasus.dynamics.friction import DahlFriction
from pegasus.dynamics.model import RobotModel, as_vector
from pegasus.observer.joint_state import JointStateEstimator

FloatArray = NDArray[np.float64]
Mode = Literal["full", "output"]


class PDGravityController(Controller):
    """PD with gravity compensation and desired-contact-torque feed-forward.

    Args:
        robot: the model (for G and the tip Jacobian).
        q_d: set point [rad], shape (n,).
        kp: proportional gains [N m/rad] > 0, shape (n,).
        kd: derivative gains [N m s/rad] >= 0, shape (n,).
        wall: the controller's wall model; with ``force_ref`` it gives the feed-forward
            -J(q_d)^T F_d n; None for none.
        force_ref: desired force F_d [N] for the feed-forward.
        mode: "full" or "output" (velocity from a filtered derivative).
        velocity_bandwidth: [rad/s], output mode.
    """

    def __init__(
        self,
        robot: RobotModel,
        q_d: ArrayLike,
        kp: float | Sequence[float],
        kd: float | Sequence[float],
        *,
        wall: Wall | None = None,
        force_ref: float = 0.0,
        mode: Mode = "full",
        velocity_bandwidth: float = 300.0,
    ) -> None:
        self.robot = robot
        self.n = robot.n
        self.q_d = as_vector("q_d", q_d, self.n)
        self.kp = np.asarray(_gain("kp", kp, self.n, unit="N m/rad"))
        self.kd = np.asarray(_gain("kd", kd, self.n, strict=False, unit="N m s/rad"))
        self._estimator = JointStateEstimator(self.n, mode, None, velocity_bandwidth)
        self.tau_ff = np.zeros(self.n)
        if wall is not None and force_ref > 0:
            self.tau_ff = -robot.tip_jacobian(self.q_d).T @ (float(force_ref) * wall.n)
        self._tele: dict[str, FloatArray] = {}
        self._kernel: Any = None  # the compiled law, packed at reset

    def reset(self, measurement: Measurement) -> None:
        """Start the velocity estimate; pack the compiled law (`kernels._k_pd`)."""
        from pegasus.integration.baseline_params import _PdKernel

        self._estimator.reset(measurement)
        self._kernel = _PdKernel.pack(self)

    def torque(self, measurement: Measurement) -> FloatArray:
        """Tau = G(q) - Kp (q - q_d) - Kd v + tau_ff [N m], shape (n,).

        The compiled law `pegasus.integration.kernels._k_pd`, the same function the compiled
        sample loop calls (a robot the kernels do not support: the same formula with
        Pinocchio's G(q)).
        """
        from pegasus.control.compiled import sample_of

        q = _measured("measurement.q", measurement.q, self.n)
        if self._estimator.mode == "full":
            _measured("measurement.v", measurement.v, self.n)
        k = self._kernel
        if k is None:
            x3, _ = self._estimator.update(measurement)
            self._tele = {"x3_hat": x3}
            return np.asarray(self.robot.gravity_torque(q) - self.kp * (q - self.q_d)
                              - self.kd * x3 + self.tau_ff)
        k.step(sample_of(measurement))
        self._tele = {"x3_hat": k.tele.copy()}
        return k.u.copy()

    def telemetry(self) -> dict[str, FloatArray]:
        """The velocity used at the last sample."""
        return self._tele


class ComputedTorqueController(Controller):
    """Model cancellation toward x3' = -Kp x2 - Kd x3, without switching or integral term.

    Args:
        robot: the model.
        q_d: set point [rad], shape (n,).
        kp: stiffness of the target dynamics [1/s^2] > 0, shape (n,).
        kd: damping of the target dynamics [1/s] > 0, shape (n,).
        wall: the controller's wall model for -tau_c(q) (None: no compensation).
        friction: the controller's friction model (None: none).
        mode: "full" or "output".
        velocity_bandwidth: [rad/s], output mode.
    """

    def __init__(
        self,
        robot: RobotModel,
        q_d: ArrayLike,
        kp: float | Sequence[float],
        kd: float | Sequence[float],
        *,
        wall: Wall | None = None,
        friction: DahlFriction | None = None,
        mode: Mode = "full",
        velocity_bandwidth: float = 300.0,
    ) -> None:
        self.robot = robot
        self.n = robot.n
        self.q_d = as_vector("q_d", q_d, self.n)
        self.kp = np.asarray(_gain("kp", kp, self.n, unit="1/s^2"))
        self.kd = np.asarray(_gain("kd", kd, self.n, unit="1/s"))
        self.wall = wall
        self._sigma0 = np.zeros(self.n) if friction is None else np.asarray(friction.sigma0)
        self._estimator = JointStateEstimator(self.n, mode, friction, velocity_bandwidth)
        self._tele: dict[str, FloatArray] = {}
        self._kernel: Any = None  # the compiled law, packed at reset

    def reset(self, measurement: Measurement) -> None:
        """Start the estimators; pack the compiled law (`kernels._k_ct`)."""
        from pegasus.integration.baseline_params import _CtKernel

        self._estimator.reset(measurement)
        self._kernel = _CtKernel.pack(self)

    def torque(self, measurement: Measurement) -> FloatArray:
        """The computed torque [N m], shape (n,).

        The compiled law `pegasus.integration.kernels._k_ct`, the same function the compiled
        sample loop calls; the estimators' state is copied in and back, so the object stays
        its owner. A robot the kernels do not support runs `_torque_python`.
        """
        k = self._kernel
        if k is None:
            return self._torque_python(measurement)
        _measured("measurement.q", measurement.q, self.n)
        if self._estimator.mode == "full":
            _measured("measurement.v", measurement.v, self.n)
        from pegasus.control.compiled import sample_of

        k.load()
        k.step(sample_of(measurement))
        k.store()
        return k.u.copy()

    def _torque_python(self, measurement: Measurement) -> FloatArray:
        """Python variant of the law, for robots the compiled kernels do not support."""
        robot = self.robot
        q = _measured("measurement.q", measurement.q, self.n)
        x3, x4 = self._estimator._update_unchecked(measurement, q)
        if self._estimator.mode == "full":
            x3 = _measured("measurement.v", x3, self.n)
        tau_c = np.zeros(self.n)
        if self.wall is not None:
            _, tau_c = contact_torque(robot, q, self.wall)
        a_ref = -self.kp * (q - self.q_d) - self.kd * x3
        self._tele = {"x3_hat": x3, "x4_hat": x4}
        qu = robot._to_urdf(q)  # validated above: the unchecked model terms (same values)
        return np.asarray(
            robot._mass_matrix_u(qu) @ a_ref
            + robot._nonlinear_effects_u(qu, robot._to_urdf(x3))
            + self._sigma0 * x3
            + x4
            - tau_c
        )

    def telemetry(self) -> dict[str, FloatArray]:
        """The velocity and Dahl state used at the last sample."""
        return self._tele
