"""Sliding mode with integral surface and H-infinity attenuator, eqs (12)-(13).

Surface (12), with the integrator of u_inf written as a state eta (notes E17):

    s = nu x1 + mu x2 + x3 - eta,    x1 = integral of x2,   eta' = u_inf,
    x2 = q - q_d,  x3 = v,  eta(0) = nu x1(0) + mu x2(0) + x3(0)   so that s(0) = 0.

Control law (13) with the gains nu and mu restored (E15), beta applied as a joint torque by
default (E19, ``beta_mode="torque"``) or inside M as printed (``beta_mode="accel"``)::

    u = C(q, x3) x3 + G(q) + sigma0 x3 + x4 - tau_c(q)
        - M(q) [nu x2 + mu x3 - u_inf + lambda s (+ beta sgn s   if accel)]
        (- beta sgn s   if torque)

so that on the plant s' = -lambda s - beta' sgn(s) + M^-1 w1 and, once s = 0, the sliding
dynamics (18): x3' = -nu x2 - mu x3 + u_inf. tau_c(q) = J(q)^T f is the model-based wall
torque (E6), evaluated with the measured q and the known wall.

Sampled-data: the law is evaluated once per sample (Ts) and held; sgn(s) is therefore held
per sample (a discrete quasi-sliding mode of width O(Ts), notes "Sampled-data"); x1 and eta
are integrated by forward Euler at Ts. A boundary layer sat(s / phi) replaces sgn(s) only when
asked (``switching="boundary-layer"``), as a labelled deviation from the paper.

Modes (E18): ``"full"`` uses the true velocity and Dahl state (checks Theorem 1 and Lemma 1);
``"output"`` uses only the measured q: x3 from a filtered derivative, x4 from the Dahl model
driven by it, as on the rig.

Force feedback (``force_feedback="integral"``), an extension beyond the paper (off by
default; docs/force-feedback.md): an outer loop on the measured normal force moves the set
point along the model wall's normal, q_d,eff = q_d - J(q_d)^+ n delta with
delta' = (k_I / k_model) (F_d - F_measured) once the tip is at its set point (anti-windup:
`_k_force_set_point`), and the contact feed-forward
uses the measured force instead of the model's spring (`_k_force_set_point`,
`_k_force_feedforward` in `pegasus.integration.kernels_laws`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control.base import Controller, Measurement
from pegasus.control.force_feedback import (
    DEFAULT_FORCE_CONTACT_THRESHOLD,
    DEFAULT_FORCE_INTEGRAL_GAIN,
    ForceFeedback,
    set_point_geometry,
)
from pegasus.dynamics.contact import Wall, printed_eq7_torque
from pegasus.dynamics.friction import DahlFriction
from pegasus.dynamics.model import RobotModel, as_vector
from pegasus.errors import ParameterError, ShapeError
from pegasus.observer.joint_state import JointStateEstimator

FloatArray = NDArray[np.float64]
Mode = Literal["full", "output"]



class Attenuator(Protocol):
    """What provides u_inf: the H-infinity observer of eqs (35)-(36) (`HinfObserver`)."""

    def reset(self, q_meas: ArrayLike | None = None) -> None:
        """Start from the first measured q [rad]."""

    def update(self, q_meas: ArrayLike) -> FloatArray:
        """u_inf [rad/s^2] for this sample from the measured q [rad]; then advance."""
        ...


def _measured(name: str, x: ArrayLike, n: int) -> FloatArray:
    """``x`` as a finite float array of shape (n,), or `ShapeError` (one cheap test).

    x @ x is finite exactly when every entry is (barring overflow of a huge but finite x,
    which falls through to the full check).
    """
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):
        if math.isfinite(x @ x):
            return x
    arr = np.asarray(x, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name} has non-finite entries {arr.tolist()}")
    return arr


def _unchecked_update(att: Attenuator) -> Callable[[FloatArray], FloatArray] | None:
    """The observer's unchecked update if ``att`` is a plain `HinfObserver`, else None.

    A subclass or an instance that overrides ``update`` keeps its own ``update``.
    """
    mod = sys.modules.get("pegasus.observer.hinf_observer")
    if (
        mod is not None
        and type(att).update is mod.HinfObserver.update
        and "update" not in getattr(att, "__dict__", {})
    ):
        fast: Callable[[FloatArray], FloatArray] = att._update_unchecked  # type: ignore[attr-defined]
        return fast
    return None


def _gain(
    name: str,
    value: float | Sequence[float] | FloatArray,
    n: int,
    *,
    strict: bool = True,
    unit: str = "",
) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.shape != (n,):
        raise ParameterError(f"gain {name} has {arr.size} entries; give one per joint ({n})")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"gain {name} must be finite, got {arr.tolist()}")
    if strict and np.any(arr <= 0):
        raise ParameterError(f"gain {name} must be > 0 {unit} per joint, got {arr.tolist()}")
    if not strict and np.any(arr < 0):
        raise ParameterError(f"gain {name} must be >= 0 {unit} per joint, got {arr.tolist()}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class SlidingModeGains:
    """Diagonal gains of eqs (12)-(13), one entry per joint (Table 2, notes E38-E39).

    Attributes:
        lambda_: reaching gain lambda [1/s] > 0.
        mu: surface gain on x2 [1/s] > 0.
        nu: surface gain on x1 [1/s^2] > 0 (Table 2's row printed as "gamma").
        beta: switching gain >= 0: [N m] for beta_mode "torque", [rad/s^2] for "accel".
    """

    lambda_: tuple[float, ...]
    mu: tuple[float, ...]
    nu: tuple[float, ...]
    beta: tuple[float, ...]

    def __post_init__(self) -> None:
        n = np.atleast_1d(np.asarray(self.lambda_, dtype=float)).size
        if n == 1:
            n = max(
                np.atleast_1d(np.asarray(g, dtype=float)).size
                for g in (self.mu, self.nu, self.beta)
            )
        object.__setattr__(self, "lambda_", _gain("lambda", self.lambda_, n, unit="1/s"))
        object.__setattr__(self, "mu", _gain("mu", self.mu, n, unit="1/s"))
        object.__setattr__(self, "nu", _gain("nu", self.nu, n, unit="1/s^2"))
        object.__setattr__(self, "beta", _gain("beta", self.beta, n, strict=False))

    @classmethod
    def table2(cls) -> SlidingModeGains:
        """Table 2's gains: lambda {40,30,30}, mu {7,9,9}, nu {9,16,16}, beta {1,1,1}."""
        return cls((40.0, 30.0, 30.0), (7.0, 9.0, 9.0), (9.0, 16.0, 16.0), (1.0, 1.0, 1.0))

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.lambda_)

    def sliding_poles(self) -> NDArray[np.complex128]:
        """Roots of s^2 + mu_i s + nu_i per joint (the sliding dynamics (18)), shape (n, 2)."""
        return np.array([np.roots([1.0, m, v]) for m, v in zip(self.mu, self.nu, strict=True)])

    def lyapunov_matrix(self) -> FloatArray:
        """P of a valid Lyapunov function V = x^T P x for (18) with u_inf = 0 (notes E22).

        Per joint V_i = (nu + mu^2/2) x2^2 + mu x2 x3 + x3^2 gives
        V' = -(mu nu x2^2 + mu x3^2); returned as the (2n, 2n) matrix on (x2, x3).
        """
        n = self.n
        P = np.zeros((2 * n, 2 * n))
        for i, (m, v) in enumerate(zip(self.mu, self.nu, strict=True)):
            P[i, i] = v + m * m / 2
            P[i, n + i] = P[n + i, i] = m / 2
            P[n + i, n + i] = 1.0
        return P

    def paper_lemma1_condition(self) -> FloatArray:
        """The diagonal of 6 - 2 mu - 4 nu that Lemma 1 asks to be zero (E22), shape (n,)."""
        return 6.0 - 2.0 * np.asarray(self.mu) - 4.0 * np.asarray(self.nu)


class SlidingModeController(Controller):
    """The paper's controller (12)-(13) for any `RobotModel` with n joints.

    Args:
        robot: the model the controller uses for M, C, G and the tip Jacobian.
        q_d: set point [rad], shape (n,).
        gains: `SlidingModeGains`.
        wall: the controller's model of the wall for the feed-forward -tau_c(q); None for
            no contact compensation.
        friction: the controller's friction model (sigma0, and the Dahl model that drives
            the x4 estimate in output mode); None for no friction compensation.
        mode: "full" (true v and Dahl state) or "output" (only q measured).
        attenuator: the H-infinity observer of eqs (35)-(36) that provides u_inf, or None
            for u_inf = 0 (sliding mode without the H-infinity term).
        beta_mode: "torque" (default: beta [N m] outside M) or "accel" (as printed).
        switching: "sign" (the paper) or "boundary-layer" (sat(s / phi), a deviation).
        boundary_layer: phi [rad/s] > 0 per joint, for "boundary-layer".
        velocity_bandwidth: cut-off [rad/s] of the filtered derivative (output mode).
        contact_feedforward: "jacobian" (J^T f, correct), "printed" (eq 7 as printed,
            ablation) or "none".
        printed_law: use the law exactly as printed (nu = mu = 1 inside the bracket, E15)
            as an ablation.
        force_feedback: "none" (the paper) or "integral": the outer force loop, an
            extension beyond the paper (module docstring); it reads
            `Measurement.measured_force` (``reads_force``) and needs ``wall`` and
            ``force_ref``, and runs only in the compiled law (`_k_smc`).
        force_integral_gain: k_I [1/s] > 0 of the outer loop, normalised by the model's
            stiffness: delta' = (k_I / k_model) (F_d - F) [m/s], so the force loop's pole
            is k_I k_true / k_model [1/s] (k_I itself with the exact k).
        force_ref: F_d [N] >= 0, the desired normal force (force feedback only).
        force_contact_threshold: F_on [N] > 0, the loop's force resolution: below it the
            tip is out of contact; the integrator holds while the tip is more than
            F_on / k_model outside its set point, and out of contact at its set point it
            moves the set point on at the rate of F_on (seeking a wall farther than the
            model's).
        force_feedforward: with force feedback, the contact feed-forward from the
            "measured" force (default) or from the "model" wall (the paper's).
    """

    reads_force: bool = False

    def __init__(
        self,
        robot: RobotModel,
        q_d: ArrayLike,
        gains: SlidingModeGains,
        *,
        wall: Wall | None = None,
        friction: DahlFriction | None = None,
        mode: Mode = "full",
        attenuator: Attenuator | None = None,
        beta_mode: Literal["torque", "accel"] = "torque",
        switching: Literal["sign", "boundary-layer"] = "sign",
        boundary_layer: float | Sequence[float] = 0.0,
        velocity_bandwidth: float = 300.0,
        contact_feedforward: Literal["jacobian", "printed", "none"] = "jacobian",
        printed_law: bool = False,
        force_feedback: Literal["none", "integral"] = "none",
        force_integral_gain: float = DEFAULT_FORCE_INTEGRAL_GAIN,
        force_ref: float | None = None,
        force_contact_threshold: float = DEFAULT_FORCE_CONTACT_THRESHOLD,
        force_feedforward: Literal["measured", "model"] = "measured",
    ) -> None:
        self.robot = robot
        self.n = robot.n
        self.q_d = as_vector("q_d", q_d, self.n)
        if gains.n != self.n:
            raise ParameterError(f"gains are for {gains.n} joints; the robot has {self.n}")
        self.gains = gains
        if mode not in ("full", "output"):
            raise ParameterError(f"mode must be 'full' or 'output', got {mode!r}")
        if beta_mode not in ("torque", "accel"):
            raise ParameterError(f"beta_mode must be 'torque' or 'accel', got {beta_mode!r}")
        if switching not in ("sign", "boundary-layer"):
            raise ParameterError(f"switching must be 'sign' or 'boundary-layer', got {switching!r}")
        if contact_feedforward not in ("jacobian", "printed", "none"):
            raise ParameterError(
                "contact_feedforward must be 'jacobian', 'printed' or 'none', got "
                f"{contact_feedforward!r}"
            )
        if friction is not None and friction.n != self.n:
            raise ParameterError(f"friction is for {friction.n} joints; the robot has {self.n}")
        self.phi = np.asarray(_gain("boundary_layer", boundary_layer, self.n, strict=False))
        if switching == "boundary-layer" and np.any(self.phi <= 0):
            raise ParameterError(
                "switching='boundary-layer' needs boundary_layer phi > 0 rad/s per joint"
            )
        self.mode: Mode = mode
        self.wall = wall
        self.friction = friction
        self.attenuator = attenuator
        self.beta_mode = beta_mode
        self.switching = switching
        self.contact_feedforward = contact_feedforward
        self.printed_law = printed_law
        self.velocity_bandwidth = float(velocity_bandwidth)
        self._lam = np.asarray(gains.lambda_)
        self._mu = np.asarray(gains.mu)
        self._nu = np.asarray(gains.nu)
        self._beta = np.asarray(gains.beta)
        self._sigma0 = np.zeros(self.n) if friction is None else np.asarray(friction.sigma0)
        self.x1 = np.zeros(self.n)
        self.eta = np.zeros(self.n)
        self._ts = 0.0
        self._tele: dict[str, FloatArray] = {}
        self._estimator = JointStateEstimator(self.n, mode, friction, velocity_bandwidth)
        self._att_seen: Attenuator | None = None
        self._att_fast: Callable[[FloatArray], FloatArray] | None = None
        self._kernel: Any = None  # the compiled law `kernels._k_smc`, packed at reset
        self._init_force_feedback(force_feedback, force_integral_gain, force_ref,
                                  force_contact_threshold, force_feedforward)

    def _init_force_feedback(self, mode: str, gain: float, force_ref: float | None,
                             threshold: float, feedforward: str) -> None:
        """Validate (`ForceFeedback`) and store the force-loop options."""
        ff = ForceFeedback(mode, gain, force_ref, threshold, feedforward)
        self.force_feedback = ff.mode
        self.force_integral_gain = float(ff.integral_gain)
        self.force_contact_threshold = float(ff.contact_threshold)
        self.force_feedforward = ff.feedforward
        self.force_ref = None if ff.force_ref is None else float(ff.force_ref)
        self.force_offset = 0.0  # delta [m], the outer loop's state
        self.reads_force = ff.mode == "integral"
        self.set_point_direction = np.zeros(self.n)  # d = J(q_d)^+ n [rad/m]
        self.normal_row = np.zeros(self.n)  # w = J(q_d)^T n [m/rad]
        if self.reads_force:
            self.set_point_direction, self.normal_row = set_point_geometry(
                self.robot, self.q_d, self.wall)

    # ----------------------------------------------------------------------------------
    def reset(self, measurement: Measurement) -> None:
        """x1(0) = 0 and eta(0) so that s(0) = 0 (E17); observers start from y(0)."""
        self._ts = measurement.sample_time
        q = as_vector("measurement.q", measurement.q, self.n)
        x3, _ = self._estimator.reset(measurement)
        self.x1 = np.zeros(self.n)
        self.eta = self._nu * self.x1 + self._mu * (q - self.q_d) + x3
        if self.attenuator is not None:
            self.attenuator.reset(q)
        self.force_offset = 0.0
        from pegasus.integration.controller_params import _SmcKernel

        self._kernel = _SmcKernel.pack(self)
        if self.force_feedback == "integral" and self._kernel is None:
            self._refuse_python_force_feedback()

    def _refuse_python_force_feedback(self) -> None:
        raise ParameterError(
            "force_feedback='integral' runs only in the compiled law (_k_smc), which does "
            "not implement this controller (contact_feedforward='printed', an attenuator "
            "other than a plain HinfObserver with g1='linear', a subclass, or a robot the "
            "kernels do not support); use force_feedback='none' for this variant")

    def sliding_surface(self, x2: FloatArray, x3: FloatArray) -> FloatArray:
        """S = nu x1 + mu x2 + x3 - eta (12) [rad/s], shape (n,), with the current x1, eta."""
        return self._nu * self.x1 + self._mu * x2 + x3 - self.eta

    def _switch(self, s: FloatArray) -> FloatArray:
        if self.switching == "sign":
            return np.sign(s)
        return np.clip(s / self.phi, -1.0, 1.0)

    def torque(self, measurement: Measurement) -> FloatArray:
        """The law (13) at this sample [N m], shape (n,); advances x1, eta and observers.

        The compiled law `pegasus.integration.kernels._k_smc`, the same function the
        compiled sample loop calls: the object's state (x1, eta, the estimators' and the
        attenuator's states) is copied into the law's state array, advanced by one sample
        and copied back, so the object stays the owner of its state. The options are those
        of the last `reset`. The variants `_k_smc` does not implement (the printed eq-7
        feed-forward, an attenuator other than a plain linear-g1 `HinfObserver`, a subclass,
        a robot the kernels do not support) run `_torque_python`.
        """
        k = self._kernel
        if k is None or k.ctrl is not self or self.attenuator is not k.attenuator:
            return self._torque_python(measurement)
        n = self.n
        _measured("measurement.q", measurement.q, n)
        if self.mode == "full":
            _measured("measurement.v", measurement.v, n)
        from pegasus.control.compiled import sample_of

        k.load()
        k.step(sample_of(measurement))
        k.store()
        return k.u.copy()

    def _torque_python(self, measurement: Measurement) -> FloatArray:
        """Python variant of law (13), for the ablations `_k_smc` does not implement.

        The printed eq-7 contact feed-forward (``contact_feedforward="printed"``), an
        attenuator other than a plain `HinfObserver` with the linear g1 (the nonlinear g1
        ablation, a user's attenuator), subclasses, and robots the compiled kernels do not
        support. The measurement is validated once here (finite, shape (n,)); the model and
        the observers are then called through their unchecked private methods. Force
        feedback is not implemented here: a `ParameterError`.
        """
        if self.force_feedback == "integral":
            self._refuse_python_force_feedback()
        n = self.n
        robot = self.robot
        q = _measured("measurement.q", measurement.q, n)
        x2 = q - self.q_d
        x3, x4 = self._estimator._update_unchecked(measurement, q)
        if self.mode == "full":
            x3 = _measured("measurement.v", x3, n)
        att = self.attenuator
        if att is None:
            u_inf = np.zeros(n)
        else:
            if att is not self._att_seen:
                self._att_seen, self._att_fast = att, _unchecked_update(att)
            if self._att_fast is not None:
                u_inf = self._att_fast(q)
            else:
                u_inf = np.asarray(att.update(q), dtype=float)
        s = self.sliding_surface(x2, x3)
        sw = self._switch(s)
        if self.printed_law:
            inner = x2 + x3 - u_inf + self._lam * s
        else:
            inner = self._nu * x2 + self._mu * x3 - u_inf + self._lam * s
        if self.beta_mode == "accel":
            inner = inner + self._beta * sw
        qu = robot._to_urdf(q)
        F, tau_c = self._contact(q, qu)
        u = (
            robot._nonlinear_effects_u(qu, robot._to_urdf(x3))
            + self._sigma0 * x3
            + x4
            - tau_c
            - robot._mass_matrix_u(qu) @ inner
        )
        if self.beta_mode == "torque":
            u = u - self._beta * sw
        # forward-Euler integrators of x1 and eta, after their use at this sample
        self.x1 = self.x1 + self._ts * x2
        self.eta = self.eta + self._ts * u_inf
        self._tele = {
            "s": s,
            "u_inf": u_inf,
            "x3_hat": x3,
            "x4_hat": x4,
            "contact_force_model": np.array([F]),
        }
        return np.asarray(u)

    def _contact(self, q: FloatArray, qu: FloatArray) -> tuple[float, FloatArray]:
        """F [N] and tau_c [N m] of `contact_torque` (q validated, qu = T q)."""
        if self.wall is None or self.contact_feedforward == "none":
            return 0.0, np.zeros(self.n)
        if self.contact_feedforward == "printed":
            return printed_eq7_torque(self.robot, q, self.wall)
        wall = self.wall
        F = wall.force_magnitude(wall.gap(self.robot._tip_position_u(qu)))
        if F == 0.0:
            return 0.0, np.zeros(self.n)
        return F, self.robot._tip_jacobian_u(qu).T @ (F * wall.n)

    def telemetry(self) -> dict[str, FloatArray]:
        """s, u_inf, the x3 and x4 used, and the model's contact force at the last sample."""
        return self._tele


def default_gains(
    robot: RobotModel,
    q_d: ArrayLike,
    *,
    disturbance_bound: float | Sequence[float] = 0.1,
    sample_time: float = 1e-3,
) -> tuple[SlidingModeGains, FloatArray]:
    """Sensible per-joint gains for any robot, and the predicted quasi-sliding band.

    Rules (documented in the README, "Your own robot"):

    * nu_i = omega^2, mu_i = 2 zeta omega with omega = 4 rad/s, zeta = 1.125: Table 2's
      elbow pair (16, 9), overdamped sliding dynamics (poles -2.44, -6.56 1/s), so the tip
      does not overshoot toward the wall;
    * lambda_i = min(30, 0.1 / Ts) 1/s: Table 2's value, kept well inside the discrete
      stability limit lambda Ts < 2;
    * beta_i = 2 N_i [N m]: the reaching condition beta_i > N_i (torque reading, E19) with a
      margin of 2 for the disturbance bound N_i.

    The returned band a_i = Ts sum_j |(M^-1(q_d) beta)_ij| / (2 - lambda_i Ts) [rad/s] is the
    amplitude of the sampled sign's limit cycle in s (notes "Sampled-data"): a robot with
    light distal links (large M^-1) chatters more for the same beta.
    """
    n = robot.n
    qd = as_vector("q_d", q_d, n)
    N = np.asarray(_gain("disturbance_bound", disturbance_bound, n, unit="N m"))
    if not (sample_time > 0 and np.isfinite(sample_time)):
        raise ParameterError(f"sample_time must be > 0 s, got {sample_time!r}")
    omega, zeta = 4.0, 1.125
    lam = min(30.0, 0.1 / sample_time)
    gains = SlidingModeGains((lam,) * n, (2 * zeta * omega,) * n, (omega * omega,) * n,
                             tuple(2.0 * N))
    Minv = np.linalg.inv(robot.mass_matrix(qd))
    band = sample_time * np.abs(Minv * (2.0 * N)[None, :]).sum(axis=1) / (2 - lam * sample_time)
    return gains, band
