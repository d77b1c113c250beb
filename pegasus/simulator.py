"""Hybrid simulator: adaptive integration, exact contact events, sampled control with ZOH.

The plant state is y = (q, v, z): joint positions [rad], velocities [rad/s] and the Dahl
friction state [N m] (eqs 1-5). Its right-hand side is

    M(q) dv/dt = tau + tau_c(q, v) + w1(t) - C(q, v) v - G(q) - (sigma0 v + z),
    dz/dt      = sigma1 v - sigma1 |v| z / Fc + w2(t),

with tau held constant between control samples (zero-order hold) and tau_c = J^T f_W the
wall's torque (`pegasus.dynamics.contact`).

Integration method (and why). Between two control samples the right-hand side is smooth
except where the tip touches or leaves the wall (the spring force has a kink at zero gap) and
where a joint velocity changes sign (|v| in the Dahl model, a kink of the derivative only).
The simulator therefore integrates with an embedded Dormand-Prince 5(4) pair with
error-per-step control, restarted exactly at every control sample (so the held torque never
straddles a sample) and at every contact event. An event is detected as a sign change of the
gap over an accepted step and located by Illinois regula falsi on the step length tau of a
single Dormand-Prince step from the step's start, g(Phi(t_n, y_n, tau)) = 0, to 1e-12 s (the
issue asks for 1e-9 s): the event state is then on the integrator's own trajectory, not on an
interpolant. A high-order adaptive method is the right choice here: the dynamics are stiff
enough to matter (contact at ~45 rad/s, Dahl presliding at 30-45 rad/s) but far from
implicit-solver territory at 1 kHz control, and exact restarts make the kinks harmless.

Same inputs give the identical result: nothing random happens inside (noise signals are
seeded and indexed by sample).
"""

from __future__ import annotations

import importlib
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pegasus.control.base import Controller, Measurement, ZeroTorque
from pegasus.dynamics.contact import Wall
from pegasus.dynamics.friction import DahlFriction
from pegasus.dynamics.model import RobotModel, as_vector
from pegasus.errors import ParameterError, ShapeError, SimulationDiverged

FloatArray = NDArray[np.float64]
Signal = Callable[[float], FloatArray]

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

# Dormand-Prince 5(4) tableau (Hairer, Norsett & Wanner, Table 5.2).
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = [
    [],
    [1 / 5],
    [3 / 40, 9 / 40],
    [44 / 45, -56 / 15, 32 / 9],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
]
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
_E = _B - np.array(
    [5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40]
)


@dataclass(frozen=True)
class ContactEvent:
    """A contact onset or release, located to 1e-12 s on the integrated trajectory.

    Attributes:
        kind: "onset" (the tip reaches the wall) or "release" (it leaves).
        time: event time [s].
        tip_velocity: tip velocity [m/s], world axes, shape (3,).
        normal_velocity: n . v_tip [m/s] (< 0 approaching at onset, > 0 at release).
        force: contact force magnitude at the event [N] (0 for a pure spring).
        q: joint positions [rad], shape (n,).
        max_gap_after: for a release, the largest gap [m] reached before the next onset
            (or the end of the run); NaN for an onset.
    """

    kind: str
    time: float
    tip_velocity: FloatArray
    normal_velocity: float
    force: float
    q: FloatArray
    max_gap_after: float = float("nan")


_METHODS = ("auto", "compiled", "fast", "reference")


@dataclass(frozen=True)
class IntegratorOptions:
    """Tolerances of the Dormand-Prince integrator.

    Attributes:
        rtol: relative tolerance per step.
        atol: absolute tolerance per step (same unit as each state component).
        max_step: largest step [s]; None means the control period.
        event_tol: event-time tolerance [s].
        max_speed: a joint speed above this [rad/s or m/s] is a divergence.
        max_rhs_evaluations: budget of right-hand-side calls (None: unlimited).
        max_wall_time: budget of wall-clock seconds (None: unlimited).
        method: "auto" (the default: "compiled" when numba is installed and the model and
            disturbances are supported, else "fast"), "compiled" (numba kernels of the plant
            and of the step loop), "fast" (pure Python, one fused right-hand side and stacked
            stages) or "reference" (the straightforward implementation the others are tested
            against). All four take the same steps, so they agree to rounding.
    """

    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float | None = None
    event_tol: float = 1e-12
    max_speed: float = 1e3
    max_rhs_evaluations: int | None = None
    max_wall_time: float | None = None
    method: str = "auto"

    def __post_init__(self) -> None:
        if self.method not in _METHODS:
            raise ParameterError(
                f"integrator method must be one of {', '.join(_METHODS)}, got {self.method!r}"
            )
        for name in ("rtol", "atol", "event_tol", "max_speed"):
            val = getattr(self, name)
            if not (isinstance(val, int | float) and math.isfinite(val) and val > 0):
                raise ParameterError(f"integrator {name} must be a finite number > 0, got {val!r}")
        if self.max_step is not None and not (self.max_step > 0):
            raise ParameterError(f"max_step must be > 0 s, got {self.max_step}")


@dataclass
class SimulationResult:
    """Time-major record of a run: one row per control sample and per contact event.

    Attributes:
        t: times [s], shape (N,).
        q: joint positions [rad], shape (N, n).
        v: joint velocities [rad/s], shape (N, n).
        friction_state: Dahl state z [N m], shape (N, n).
        tau: torque held at that time [N m], shape (N, n).
        contact_force: wall force magnitude [N], shape (N,).
        gap: signed tip-wall distance [m], shape (N,) (> 0 separated).
        tip_position: tip position [m], world, shape (N, 3).
        is_sample: True for rows at control samples, False for rows added at events, (N,).
        events: contact onsets and releases in time order.
        telemetry: controller signals per control sample, name -> array (K, ...), with the
            sample times under "t".
        info: run statistics (rhs evaluations, steps, rejected steps, wall time, ...).
        status: "ok" or "diverged".
    """

    robot: RobotModel
    wall: Wall | None
    control_rate: float
    t: FloatArray
    q: FloatArray
    v: FloatArray
    friction_state: FloatArray
    tau: FloatArray
    contact_force: FloatArray
    gap: FloatArray
    tip_position: FloatArray
    is_sample: NDArray[np.bool_]
    events: list[ContactEvent]
    telemetry: dict[str, FloatArray] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    status: str = "ok"
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Simulated time span [s]."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    @property
    def onsets(self) -> list[ContactEvent]:
        """Contact onset events."""
        return [e for e in self.events if e.kind == "onset"]

    @property
    def releases(self) -> list[ContactEvent]:
        """Contact release events."""
        return [e for e in self.events if e.kind == "release"]

    @property
    def metrics(self) -> dict[str, Any]:
        """Summary figures (see `pegasus.metrics.basic_metrics`)."""
        from pegasus.metrics import basic_metrics

        return basic_metrics(self)

    @property
    def wall_time(self) -> float:
        """Wall-clock time of the run [s]."""
        return float(self.info.get("wall_time_s", float("nan")))

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        wt = self.wall_time
        return self.duration / wt if wt > 0 else float("inf")

    def show(self, **kwargs: Any) -> Any:
        """Play this result in a Meshcat viewer (see `pegasus.viz`)."""
        from pegasus.viz import show_result

        return show_result(self, **kwargs)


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
        pin.forwardKinematics(self.model, self.data, self._to_urdf(q))
        return np.asarray(pin.updateFramePlacement(self.model, self.data, self.fid).translation)

    def jacobian(self, q: FloatArray) -> FloatArray:
        J = pin.computeFrameJacobian(self.model, self.data, self._to_urdf(q), self.fid, _LWA)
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
            a = pin.aba(self.model, self.data, q, v, tau)
        else:
            a = self.T_inv @ pin.aba(
                self.model, self.data, self.T @ q, self.T @ v, self.T_inv_T @ tau
            )
        out = np.empty(3 * n)
        out[:n] = v
        out[n : 2 * n] = a
        out[2 * n :] = dz
        return out


class _Recorder:
    def __init__(self) -> None:
        self.rows: dict[str, list[Any]] = {
            k: [] for k in ("t", "q", "v", "z", "tau", "F", "gap", "tip", "sample")
        }
        self.tele: dict[str, list[Any]] = {}

    def add(
        self,
        plant: _Plant,
        t: float,
        y: FloatArray,
        tau: FloatArray,
        sample: bool = True,
        sample_info: FloatArray | None = None,
    ) -> None:
        n = plant.n
        r = self.rows
        r["t"].append(t)
        r["q"].append(y.copy())  # the whole state; split in `result`
        r["tau"].append(tau.copy())
        if sample_info is None:
            q, v = y[:n], y[n : 2 * n]
            g, F, _ = plant.contact(q, v)
            r["F"].append(F)
            r["gap"].append(g)
            r["tip"].append(plant.tip(q).copy())
        else:
            r["F"].append(float(sample_info[1]))
            r["gap"].append(float(sample_info[0]))
            r["tip"].append(sample_info[2:5].copy())
        r["sample"].append(sample)

    def add_telemetry(self, t: float, values: dict[str, FloatArray]) -> None:
        if not values:
            return
        self.tele.setdefault("t", []).append(t)
        for k, val in values.items():
            self.tele.setdefault(k, []).append(np.array(val, dtype=float, copy=True))

    def result(
        self,
        plant: _Plant,
        wall: Wall | None,
        rate: float,
        events: list[ContactEvent],
        info: dict[str, Any],
        status: str,
    ) -> SimulationResult:
        n = plant.n
        r = self.rows
        N = len(r["t"])

        def stack(key: str, width: int) -> FloatArray:
            return np.array(r[key], dtype=float).reshape(N, width)

        Y = stack("q", 3 * n)
        tele = {}
        for k, vals in self.tele.items():
            try:
                tele[k] = np.array(vals, dtype=float)
            except ValueError:  # ragged telemetry: keep as object array
                tele[k] = np.array(vals, dtype=object)
        return SimulationResult(
            robot=plant.robot,
            wall=wall,
            control_rate=rate,
            t=np.array(r["t"], dtype=float),
            q=Y[:, :n].copy(),
            v=Y[:, n : 2 * n].copy(),
            friction_state=Y[:, 2 * n :].copy(),
            tau=stack("tau", n),
            contact_force=np.array(r["F"], dtype=float),
            gap=np.array(r["gap"], dtype=float),
            tip_position=stack("tip", 3),
            is_sample=np.array(r["sample"], dtype=bool),
            events=events,
            telemetry=tele,
            info=info,
            status=status,
        )


def simulate(
    robot: RobotModel,
    *,
    q0: ArrayLike,
    v0: ArrayLike | None = None,
    duration: float,
    wall: Wall | None = None,
    friction: DahlFriction | None = None,
    controller: Controller | Callable[[Measurement], ArrayLike] | None = None,
    control_rate: float = 1000.0,
    z0: ArrayLike | None = None,
    torque_disturbance: Signal | None = None,
    friction_disturbance: Signal | None = None,
    sensor_noise: Signal | None = None,
    options: IntegratorOptions | None = None,
    t0: float = 0.0,
) -> SimulationResult:
    """Simulate the arm against the wall under a sampled controller.

    Args:
        robot: the robot model (its coordinates are the state's).
        q0: initial joint positions [rad], shape (n,).
        v0: initial joint velocities [rad/s], shape (n,); zeros by default.
        duration: simulated time [s] > 0.
        wall: the compliant plane, or None for free motion.
        friction: Dahl + viscous friction per joint, or None for none.
        controller: a `Controller`, or a callable ``f(measurement) -> tau``; None applies
            zero torque.
        control_rate: controller sample rate 1/Ts [Hz] > 0; tau is held between samples.
        z0: initial Dahl state [N m], shape (n,); zeros by default.
        torque_disturbance: w1(t) [N m], added to the joint torques, shape (n,).
        friction_disturbance: w2(t) [N m/s], added to dz/dt, shape (n,).
        sensor_noise: w0(t) [rad], added to the measured q at the samples, shape (n,).
        options: integrator tolerances and budgets.
        t0: initial time [s].

    Returns:
        The `SimulationResult`, with a row at every control sample and contact event.

    Raises:
        SimulationDiverged: the state became non-finite or too fast, a step budget ran out,
            or the controller returned a non-finite torque; ``.result`` keeps the trajectory
            up to that point.
    """
    n = robot.n
    q0 = as_vector("q0", q0, n)
    v0 = np.zeros(n) if v0 is None else as_vector("v0", v0, n)
    z0a = np.zeros(n) if z0 is None else as_vector("z0", z0, n)
    if not (isinstance(duration, int | float) and math.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration must be a finite number of seconds > 0, got {duration!r}")
    if not (
        isinstance(control_rate, int | float) and math.isfinite(control_rate) and control_rate > 0
    ):
        raise ParameterError(
            f"control_rate must be a finite rate > 0 Hz, got {control_rate!r} (1 kHz is the "
            "paper's rig)"
        )
    opts = options or IntegratorOptions()
    if controller is None:
        controller = ZeroTorque(n)
    ctrl = controller if isinstance(controller, Controller) else _CallableController(controller, n)

    method = opts.method
    plant_args = (robot, wall, friction, torque_disturbance, friction_disturbance)
    plant = (_Plant if method == "reference" else _FastPlant)(*plant_args)
    kern: dict[str, Any] | None = None
    P: tuple[Any, ...] | None = None
    if method in ("auto", "compiled"):
        P = _kernel_params(plant) if (method == "compiled" or numba_available()) else None
        if P is None and method == "compiled":
            raise ParameterError(
                "method='compiled' needs numba (pip install numba), a chain of revolute or "
                "prismatic joints and Sinusoid (or no) disturbances; use method='fast'"
            )
        if P is not None:
            kern = _compiled()
            method = "compiled"
        else:
            method = "fast"
    StepFn = Callable[..., tuple[FloatArray, float, FloatArray]]
    step_fn: StepFn = _dp_step
    reversal_fn = _velocity_reversal if method == "reference" else _velocity_reversal_fast
    Ts = 1.0 / float(control_rate)
    h_max = min(opts.max_step or Ts, Ts)
    n_samples = int(math.floor(duration * control_rate + 1e-9))
    t_end = t0 + duration

    y = np.concatenate([q0, v0, z0a])
    rec = _Recorder()
    events: list[ContactEvent] = []
    info: dict[str, Any] = {
        "steps": 0,
        "rejected_steps": 0,
        "event_iterations": 0,
        "velocity_reversals": 0,
        "control_samples": 0,
        "sample_time_s": Ts,
        "method": method,
    }
    g = plant.gap(q0)
    in_contact = g < 0.0
    if in_contact:
        logger.warning("initial posture penetrates the wall by %.3g m", -g)
    max_gap_since_release = -math.inf
    last_release: int | None = None
    wall_start = time.perf_counter()
    tau = np.zeros(n)
    t = t0
    h = min(h_max, 1e-4)

    def diverged(msg: str) -> SimulationDiverged:
        info["wall_time_s"] = time.perf_counter() - wall_start
        info["rhs_evaluations"] = plant.evaluations + int(ctr[3])
        info["diverged_at_s"] = t
        _close_release()
        res = rec.result(plant, wall, float(control_rate), events, info, "diverged")
        return SimulationDiverged(msg, res)

    def _close_release() -> None:
        if last_release is not None:
            e = events[last_release]
            events[last_release] = _replace_gap(e, max_gap_since_release)

    def check_state(t_now: float, y_now: FloatArray) -> None:
        if not np.all(np.isfinite(y_now)):
            raise diverged(
                f"state became non-finite at t = {t_now:.6g} s; reduce the gains or the wall "
                "stiffness, or raise the control rate"
            )
        speed = float(np.max(np.abs(y_now[n : 2 * n])))
        if speed > opts.max_speed:
            raise diverged(
                f"joint speed {speed:.3g} exceeds max_speed = {opts.max_speed:g} at t = "
                f"{t_now:.6g} s: the closed loop is unstable; reduce the gains or the wall "
                "stiffness, or raise the control rate"
            )
        evals = plant.evaluations + int(ctr[3])
        if opts.max_rhs_evaluations is not None and evals > opts.max_rhs_evaluations:
            raise diverged(
                f"right-hand-side budget of {opts.max_rhs_evaluations} evaluations exhausted at "
                f"t = {t_now:.6g} s; the problem is too stiff for the tolerances: reduce the "
                "wall stiffness or raise max_rhs_evaluations"
            )
        if opts.max_wall_time is not None and time.perf_counter() - wall_start > opts.max_wall_time:
            raise diverged(
                f"wall-clock budget of {opts.max_wall_time:g} s exhausted at t = {t_now:.6g} s; "
                "raise max_wall_time or simplify the problem"
            )

    ctr = np.zeros(4, dtype=np.int64)  # compiled path: steps, rejected, reversals, rhs calls
    n_state = 3 * n
    K = np.zeros((7, n_state))
    sinfo = np.zeros(5)
    ws = (np.zeros(n_state), np.zeros(n_state), K)
    f0 = np.zeros(n_state)
    if kern is not None:
        assert P is not None
        y_c = y.copy()
        kern["_k_sample_info"](P, y_c, sinfo)
        k_dp = kern["_k_dp"]
        ynew_ev, fnew_ev = np.zeros(n_state), np.zeros(n_state)

        def _step_compiled(
            f: Callable[[float, FloatArray], FloatArray],
            t_s: float,
            y_s: FloatArray,
            f_s: FloatArray,
            h_s: float,
            rtol: float,
            atol: float,
        ) -> tuple[FloatArray, float, FloatArray]:
            ctr[3] += 6
            err_s = k_dp(P, t_s, y_s, f_s, h_s, tau, rtol, atol, ynew_ev, fnew_ev, K)
            return ynew_ev.copy(), err_s, fnew_ev.copy()

        step_fn = _step_compiled
    elif method == "fast":

        def _step_fast(
            f: Callable[[float, FloatArray], FloatArray],
            t_s: float,
            y_s: FloatArray,
            f_s: FloatArray,
            h_s: float,
            rtol: float,
            atol: float,
        ) -> tuple[FloatArray, float, FloatArray]:
            return _dp_step_fast(f, t_s, y_s, f_s, h_s, rtol, atol, K)

        step_fn = _step_fast

    def on_crossing(h_c: float, g_end: float) -> None:
        """Locate the event inside the step [t, t + h_c] and record it."""
        nonlocal t, y, f0, in_contact, last_release, max_gap_since_release
        tau_ev, y_ev, f_ev, iters = _locate_event(
            plant,
            t,
            y,
            f0,
            h_c,
            g_prev=plant.gap(y[:n]),
            g_end=g_end,
            rtol=opts.rtol,
            atol=opts.atol,
            tol=opts.event_tol,
            step=step_fn,
        )
        info["event_iterations"] += iters
        t = t + tau_ev
        y = y_ev
        f0 = f_ev
        in_contact = not in_contact
        kind = "onset" if in_contact else "release"
        qe, ve = y[:n], y[n : 2 * n]
        J = plant.jacobian(qe)
        vt = J @ ve
        _, Fe, _ = plant.contact(qe, ve)
        if kind == "onset":
            _close_release()
            last_release = None
        events.append(ContactEvent(kind, t, vt, float(plant.wn @ vt), Fe, qe.copy()))
        if kind == "release":
            last_release = len(events) - 1
            max_gap_since_release = 0.0
        rec.add(plant, t, y, tau, sample=False)

    for k in range(n_samples + 1):
        t_k = t0 + k * Ts
        if k == n_samples and t_end - t_k < 1e-12:
            t_k = t_end
        # ---- control sample: measure, compute, hold
        t = t_k
        q, v, z = y[:n], y[n : 2 * n], y[2 * n :]
        q_meas = q + sensor_noise(t) if sensor_noise is not None else q.copy()
        if kern is None:
            _, F_now, _ = plant.contact(q, v)
        else:
            F_now = float(sinfo[1])
        meas = Measurement(t, q_meas, v.copy(), z.copy(), F_now, Ts)
        if k == 0:
            ctrl.reset(meas)
        raw = ctrl.torque(meas)
        tau_new = np.asarray(raw, dtype=float)
        if tau_new.shape != (n,):
            raise ShapeError(
                f"controller returned torque of shape {tau_new.shape}; expected ({n},)"
            )
        if not math.isfinite(float(tau_new.sum())) and not np.all(np.isfinite(tau_new)):
            raise diverged(
                f"controller returned a non-finite torque {tau_new.tolist()} at t = {t:.6g} s; "
                "check its gains and inputs"
            )
        tau = tau_new.copy()
        plant.tau = tau
        info["control_samples"] += 1
        rec.add(plant, t, y, tau, sample_info=sinfo if kern is not None else None)
        rec.add_telemetry(t, ctrl.telemetry())
        t_next = min(t0 + (k + 1) * Ts, t_end)
        if t_next <= t + 1e-15:
            break
        # ---- integrate over [t, t_next] with the torque held
        if kern is not None:
            assert P is not None
            if opts.max_wall_time is not None:
                check_state(t, y)
            kern["_k_rhs"](P, t, y, tau, f0)
            ctr[3] += 1
            max_evals = -1 if opts.max_rhs_evaluations is None else opts.max_rhs_evaluations
            max_evals -= plant.evaluations
            while True:
                status, t, h, g_end, h_c, mg, t_bad = kern["_k_advance"](
                    P, t, y, f0, h, h_max, t_next, tau, opts.rtol, opts.atol,
                    opts.max_speed, in_contact, max_gap_since_release, ctr, max_evals, ws,
                )
                if not in_contact:
                    max_gap_since_release = mg
                if status == _ST_DONE:
                    break
                if status == _ST_CROSS:
                    on_crossing(h_c, g_end)
                    h = max(min(h, t_next - t), 1e-9)
                    continue
                if status == _ST_UNDERFLOW:
                    raise diverged(
                        f"step size underflow at t = {t:.6g} s (h = {h:.3g} s): the system "
                        "is too stiff; reduce the wall stiffness or the gains"
                    )
                check_state(t_bad, ws[0] if t_bad != t else y)
                raise diverged(f"integration failed at t = {t_bad:.6g} s")  # pragma: no cover
            info["steps"] = int(ctr[0])
            info["rejected_steps"] = int(ctr[1])
            info["velocity_reversals"] = int(ctr[2])
            t = t_next
            kern["_k_sample_info"](P, y, sinfo)
            continue
        f0 = plant.rhs(t, y)
        retrying_kink = False
        h_resume = h
        while t < t_next - 1e-15:
            h = min(h, h_max, t_next - t)
            if t_next - t - h < 1e-14:
                h = t_next - t
            y_new, err, f_new = step_fn(plant.rhs, t, y, f0, h, opts.rtol, opts.atol)
            info["steps"] += 1
            if not np.isfinite(err):
                err = 1e10
            if err > 1.0:
                info["rejected_steps"] += 1
                h_kink = reversal_fn(y, y_new, f0, f_new, h, n) if friction else None
                if h_kink is not None and not retrying_kink:
                    # the Dahl |v| kink: end the step just past the reversal (see module doc)
                    h_resume = h - h_kink
                    h = h_kink
                    retrying_kink = True
                    info["velocity_reversals"] += 1
                    continue
                retrying_kink = False
                h *= max(0.2, 0.9 * err**-0.2)
                if h < 1e-14:
                    raise diverged(
                        f"step size underflow at t = {t:.6g} s (h = {h:.3g} s): the system "
                        "is too stiff; reduce the wall stiffness or the gains"
                    )
                check_state(t, y)
                continue
            check_state(t + h, y_new)
            crossed = False
            if plant.wall is not None:
                g_new = plant.gap(y_new[:n])
                crossed = (g_new < 0.0) if not in_contact else (g_new > 0.0)
                if not crossed and not in_contact:
                    max_gap_since_release = max(max_gap_since_release, g_new)
            if crossed:
                on_crossing(h, g_new)
                h = max(min(h, t_next - t), 1e-9)
                continue
            t = t + h
            y = y_new
            f0 = f_new
            if retrying_kink:
                # past the kink the solution is smooth again: resume the step that hit it
                h = max(h_resume, h)
            else:
                h *= min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** -0.2))
            retrying_kink = False
        # drop the float residue so the next sample lands on the grid
        t = t_next

    _close_release()
    info["wall_time_s"] = time.perf_counter() - wall_start
    info["rhs_evaluations"] = plant.evaluations + int(ctr[3])
    if in_contact and events == [] and plant.wall is not None:
        info["initial_contact"] = True
    return rec.result(plant, wall, float(control_rate), events, info, "ok")


def _velocity_reversal(
    y: FloatArray, y_new: FloatArray, f0: FloatArray, f_new: FloatArray, h: float, n: int
) -> float | None:
    """Step length just past the earliest joint-velocity reversal in a rejected step, or None.

    The reversal time of v_i is the root of the cubic Hermite interpolant of v_i built from
    (v, a) at both ends of the step; the step is then ended 1e-7 of its length past it, so the
    kink of |v| in the Dahl model falls at the very end of the step.
    """
    v0, v1 = y[n : 2 * n], y_new[n : 2 * n]
    idx = np.nonzero(np.sign(v0) * np.sign(v1) < 0)[0]
    if idx.size == 0:
        return None
    a0, a1 = f0[n : 2 * n], f_new[n : 2 * n]
    best = None
    for i in idx:
        # cubic Hermite interpolant of v_i on s in [0, 1]
        p0, p1, m0, m1 = v0[i], v1[i], h * a0[i], h * a1[i]
        coeffs = [2 * p0 + m0 - 2 * p1 + m1, -3 * p0 - 2 * m0 + 3 * p1 - m1, m0, p0]
        roots = np.roots(coeffs)
        real = [r.real for r in roots if abs(r.imag) < 1e-9 and 0.0 < r.real < 1.0]
        if real:
            s0 = min(real)
            best = s0 if best is None else min(best, s0)
    if best is None:
        return None
    return h * min(1.0, best * (1.0 + 1e-7) + 1e-12)


def _replace_gap(e: ContactEvent, gap: float) -> ContactEvent:
    return ContactEvent(
        e.kind, e.time, e.tip_velocity, e.normal_velocity, e.force, e.q, max(gap, 0.0)
    )


def _dp_step(
    f: Callable[[float, FloatArray], FloatArray],
    t: float,
    y: FloatArray,
    f0: FloatArray,
    h: float,
    rtol: float,
    atol: float,
) -> tuple[FloatArray, float, FloatArray]:
    """One Dormand-Prince 5(4) step: (y_new, scaled error norm, f(t + h, y_new))."""
    K = [f0]
    for i in range(1, 7):
        yi = y.copy()
        for j, a in enumerate(_A[i]):
            if a != 0.0:
                yi += (h * a) * K[j]
        K.append(f(t + _C[i] * h, yi))
    # the 7th stage is at y_new itself (FSAL)
    y_new = y.copy()
    for j in range(6):
        if _B[j] != 0.0:
            y_new += (h * _B[j]) * K[j]
    err_vec = np.zeros_like(y)
    for j in range(7):
        if _E[j] != 0.0:
            err_vec += (h * _E[j]) * K[j]
    scale = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
    err = float(np.sqrt(np.mean((err_vec / scale) ** 2)))
    return y_new, err, K[6]


def _locate_event(
    plant: _Plant,
    t: float,
    y: FloatArray,
    f0: FloatArray,
    h: float,
    *,
    g_prev: float,
    g_end: float,
    rtol: float,
    atol: float,
    tol: float,
    step: Callable[..., tuple[FloatArray, float, FloatArray]] | None = None,
) -> tuple[float, FloatArray, FloatArray, int]:
    """Find tau in (0, h] with g(Phi(tau)) = 0 by Illinois regula falsi.

    Returns the step tau to the event on the side of the crossing (the new contact mode), the
    state there, f there, and the number of iterations.
    """
    n = plant.n
    dp = step or _dp_step
    a, ga = 0.0, g_prev
    b, gb = h, g_end
    yb, fb = None, None
    side = 0
    iters = 0
    while b - a > tol and iters < 100:
        iters += 1
        if ga == gb:
            c = 0.5 * (a + b)
        else:
            c = b - gb * (b - a) / (gb - ga)
            if not (a < c < b):
                c = 0.5 * (a + b)
        yc, _, fc = dp(plant.rhs, t, y, f0, c, rtol, atol)
        gc = plant.gap(yc[:n])
        if gc == 0.0:
            # exactly on the wall: nudge to the crossed side on the next iteration
            a, ga = c, gc
            continue
        if (gc > 0) == (gb > 0):
            b, gb, yb, fb = c, gc, yc, fc
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            a, ga = c, gc
            if side == 1:
                gb *= 0.5
            side = 1
    if yb is None:
        yb, _, fb = dp(plant.rhs, t, y, f0, b, rtol, atol)
    assert fb is not None
    return b, yb, fb, iters


# =============================================================================================
# Compiled path: the plant, one Dormand-Prince step and the integration of one control
# interval as scalar-loop kernels that numba compiles (method "compiled"). The rigid-body
# dynamics are Featherstone's articulated-body algorithm on the chain extracted from the
# Pinocchio model (revolute and prismatic joints, Pinocchio's spatial conventions: motion
# [v; w], force [f; n]); `tests/test_fast_path.py` checks it against pin.aba and the
# reference integrator. Every function here is also valid (slow) Python.
# =============================================================================================

_DP_A = np.zeros((7, 7))
for _i, _row in enumerate(_A):
    _DP_A[_i, : len(_row)] = _row
_ST_DONE, _ST_CROSS, _ST_UNDERFLOW, _ST_NONFINITE, _ST_SPEED, _ST_BUDGET = 0, 1, 2, 3, 4, 5


def _mm(A: Any, B: Any) -> Any:
    m, k = A.shape
    out = np.zeros((m, B.shape[1]))
    for i in range(m):
        for j in range(B.shape[1]):
            acc = 0.0
            for r in range(k):
                acc += A[i, r] * B[r, j]
            out[i, j] = acc
    return out


def _mv(A: Any, x: Any) -> Any:
    m, k = A.shape
    out = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for r in range(k):
            acc += A[i, r] * x[r]
        out[i] = acc
    return out


def _mtv(A: Any, x: Any) -> Any:
    m, k = A.shape
    out = np.zeros(k)
    for i in range(k):
        acc = 0.0
        for r in range(m):
            acc += A[r, i] * x[r]
        out[i] = acc
    return out


def _dot(a: Any, b: Any) -> float:
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc



def _k_rot(ax: Any, q: float, out: Any) -> None:
    c, s = math.cos(q), math.sin(q)
    x, y_, z = ax[0], ax[1], ax[2]
    t = 1.0 - c
    out[0, 0] = c + t * x * x
    out[0, 1] = t * x * y_ - s * z
    out[0, 2] = t * x * z + s * y_
    out[1, 0] = t * x * y_ + s * z
    out[1, 1] = c + t * y_ * y_
    out[1, 2] = t * y_ * z - s * x
    out[2, 0] = t * x * z - s * y_
    out[2, 1] = t * y_ * z + s * x
    out[2, 2] = c + t * z * z


def _k_fk(P: Any, qu: Any, liR: Any, lip: Any, oR: Any, op: Any) -> None:
    """Joint placements: liM_i = (liR, lip) in the parent, oM_i = (oR, op) in the world."""
    ji, jA, jR, jP = P[0], P[1], P[11], P[12]
    n = ji.shape[0]
    rot = np.empty((3, 3))
    for i in range(n):
        Rp = jR[i]
        pp = jP[i]
        ax = jA[i]
        if ji[i, 1] == 0:
            _k_rot(ax, qu[i], rot)
            liR[i] = _mm(Rp, rot)
            lip[i] = pp
        else:
            liR[i] = Rp
            lip[i] = pp + _mv(Rp, ax * qu[i])
        par = ji[i, 0]
        if par < 0:
            oR[i] = liR[i]
            op[i] = lip[i]
        else:
            oR[i] = _mm(oR[par], liR[i])
            op[i] = _mv(oR[par], lip[i]) + op[par]


def _k_tip(P: Any, oR: Any, op: Any) -> Any:
    fj, fp = P[2][0], P[3]
    return _mv(oR[fj], fp) + op[fj]


def _k_contact_u(P: Any, qu: Any, vu: Any, oR: Any, op: Any, tau_cu: Any) -> Any:
    """Gap [m], force [N] at (qu, vu) (URDF coordinates, kinematics done); tau_cu += J^T f."""
    ji, jA, mi, mf, anc = P[0], P[1], P[2], P[4], P[5]
    n = ji.shape[0]
    tip = _k_tip(P, oR, op)
    g = 0.0
    for m in range(3):
        g += mf[3 + m] * (tip[m] - mf[6 + m])
    if g >= 0.0:
        return g, 0.0
    J = np.zeros((3, n))
    for j in range(n):
        if anc[j]:
            w = _mv(oR[j], jA[j])
            if ji[j, 1] == 0:
                r = tip - op[j]
                J[0, j] = w[1] * r[2] - w[2] * r[1]
                J[1, j] = w[2] * r[0] - w[0] * r[2]
                J[2, j] = w[0] * r[1] - w[1] * r[0]
            else:
                J[:, j] = w
    rate = 0.0
    if mf[10] > 0.0:
        for m in range(3):
            s = 0.0
            for j in range(n):
                s += J[m, j] * vu[j]
            rate += mf[3 + m] * s
    F = -mf[9] * g - mf[10] * rate
    if F <= 0.0:
        return g, 0.0
    if mi[1] != 0:
        for j in range(n):
            s = 0.0
            for m in range(3):
                s += J[m, j] * mf[3 + m]
            tau_cu[j] += F * s
    return g, F


def _k_aba(P: Any, qu: Any, vu: Any, tauu: Any, liR: Any, lip: Any, au: Any) -> None:
    """Featherstone's articulated-body algorithm (Pinocchio's conventions), kinematics done."""
    ji, jA, inert, mf = P[0], P[1], P[6], P[4]
    n = ji.shape[0]
    vel = np.zeros((n, 6))
    cb = np.zeros((n, 6))
    IA = inert.copy()
    pA = np.zeros((n, 6))
    U = np.zeros((n, 6))
    D = np.zeros(n)
    uu = np.zeros(n)
    S = np.zeros((n, 6))
    Xf = np.zeros((n, 6, 6))
    for i in range(n):
        R = liR[i]
        p = lip[i]
        ax = jA[i]
        if ji[i, 1] == 0:
            S[i, 3:6] = ax
        else:
            S[i, 0:3] = ax
        # force action of liM_i: [[R, 0], [skew(p) R, R]]
        Xf[i, 0:3, 0:3] = R
        Xf[i, 3:6, 3:6] = R
        for c in range(3):
            Xf[i, 3, c] = p[1] * R[2, c] - p[2] * R[1, c]
            Xf[i, 4, c] = p[2] * R[0, c] - p[0] * R[2, c]
            Xf[i, 5, c] = p[0] * R[1, c] - p[1] * R[0, c]
        par = ji[i, 0]
        v = np.zeros(6)
        if par >= 0:
            # motion inverse action: Xf^T applied to the parent's velocity
            v = _mtv(Xf[i], vel[par])
        sq = S[i] * vu[i]
        vi = v + sq
        vel[i] = vi
        # c = vi x_m sq
        lw, av = vi[0:3], vi[3:6]
        sl, sa = sq[0:3], sq[3:6]
        cb[i, 0] = av[1] * sl[2] - av[2] * sl[1] + lw[1] * sa[2] - lw[2] * sa[1]
        cb[i, 1] = av[2] * sl[0] - av[0] * sl[2] + lw[2] * sa[0] - lw[0] * sa[2]
        cb[i, 2] = av[0] * sl[1] - av[1] * sl[0] + lw[0] * sa[1] - lw[1] * sa[0]
        cb[i, 3] = av[1] * sa[2] - av[2] * sa[1]
        cb[i, 4] = av[2] * sa[0] - av[0] * sa[2]
        cb[i, 5] = av[0] * sa[1] - av[1] * sa[0]
        # pA = vi x_f (I vi)
        h = _mv(inert[i], vi)
        fl, fa = h[0:3], h[3:6]
        pA[i, 0] = av[1] * fl[2] - av[2] * fl[1]
        pA[i, 1] = av[2] * fl[0] - av[0] * fl[2]
        pA[i, 2] = av[0] * fl[1] - av[1] * fl[0]
        pA[i, 3] = av[1] * fa[2] - av[2] * fa[1] + lw[1] * fl[2] - lw[2] * fl[1]
        pA[i, 4] = av[2] * fa[0] - av[0] * fa[2] + lw[2] * fl[0] - lw[0] * fl[2]
        pA[i, 5] = av[0] * fa[1] - av[1] * fa[0] + lw[0] * fl[1] - lw[1] * fl[0]
    for i in range(n - 1, -1, -1):
        Ui = _mv(IA[i], S[i])
        U[i] = Ui
        Di = _dot(S[i], Ui)
        D[i] = Di
        ui = tauu[i] - _dot(S[i], pA[i])
        uu[i] = ui
        par = ji[i, 0]
        if par >= 0:
            Ia = IA[i] - np.outer(Ui, Ui) / Di
            pa = pA[i] + _mv(Ia, cb[i]) + Ui * (ui / Di)
            IA[par] += _mm(_mm(Xf[i], Ia), Xf[i].T)
            pA[par] += _mv(Xf[i], pa)
    acc = np.zeros((n, 6))
    a0 = np.zeros(6)
    a0[0:3] = -mf[0:3]
    for i in range(n):
        par = ji[i, 0]
        ap = a0 if par < 0 else acc[par]
        ai = _mtv(Xf[i], ap) + cb[i]
        qdd = (uu[i] - _dot(U[i], ai)) / D[i]
        acc[i] = ai + S[i] * qdd
        au[i] = qdd


def _k_rhs(P: Any, t: float, y: Any, tau: Any, out: Any) -> None:
    """The plant's right-hand side (same equations as `_Plant.rhs`) into ``out``."""
    ji, mi, Tm, frc, w1p, w2p = P[0], P[2], P[7], P[8], P[9], P[10]
    n = ji.shape[0]
    q = y[0:n]
    v = y[n : 2 * n]
    z = y[2 * n : 3 * n]
    tm = tau.copy()
    if mi[4] != 0:
        tm += w1p[0] * np.sin(w1p[1] * t + w1p[2]) + w1p[3]
    dz = np.zeros(n)
    if mi[3] != 0:
        tm -= frc[0] * v + z
        dz = frc[1] * v - frc[2] * np.abs(v) * z
        if mi[5] != 0:
            dz += w2p[0] * np.sin(w2p[1] * t + w2p[2]) + w2p[3]
    if mi[6] != 0:
        qu, vu, tauu = q.copy(), v.copy(), tm
    else:
        qu = _mv(Tm[0], q)
        vu = _mv(Tm[0], v)
        tauu = _mv(Tm[2], tm)
    liR = np.empty((n, 3, 3))
    lip = np.empty((n, 3))
    oR = np.empty((n, 3, 3))
    op = np.empty((n, 3))
    _k_fk(P, qu, liR, lip, oR, op)
    if mi[1] != 0:
        _k_contact_u(P, qu, vu, oR, op, tauu)
    au = np.empty(n)
    _k_aba(P, qu, vu, tauu, liR, lip, au)
    out[0:n] = v
    out[n : 2 * n] = au if mi[6] != 0 else _mv(Tm[1], au)
    out[2 * n : 3 * n] = dz


def _k_sample_info(P: Any, y: Any, out: Any) -> None:
    """[gap, force, tip_x, tip_y, tip_z] at the state y."""
    ji, mi, Tm = P[0], P[2], P[7]
    n = ji.shape[0]
    if mi[6] != 0:
        qu, vu = y[0:n].copy(), y[n : 2 * n].copy()
    else:
        qu = _mv(Tm[0], y[0:n])
        vu = _mv(Tm[0], y[n : 2 * n])
    liR = np.empty((n, 3, 3))
    lip = np.empty((n, 3))
    oR = np.empty((n, 3, 3))
    op = np.empty((n, 3))
    _k_fk(P, qu, liR, lip, oR, op)
    tc = np.zeros(n)
    g, F = _k_contact_u(P, qu, vu, oR, op, tc)
    out[0] = g if mi[1] != 0 else math.inf
    out[1] = F if mi[1] != 0 else 0.0
    out[2:5] = _k_tip(P, oR, op)


def _k_gap(P: Any, y: Any) -> float:
    info = np.empty(5)
    _k_sample_info(P, y, info)
    return float(info[0])


def _k_dp(P: Any, t: float, y: Any, f0: Any, h: float, tau: Any, rtol: float, atol: float,
          ynew: Any, fnew: Any, K: Any) -> float:
    """One Dormand-Prince 5(4) step into ynew, fnew; returns the scaled error norm."""
    N = y.shape[0]
    K[0] = f0
    yi = np.empty(N)
    for i in range(1, 7):
        for m in range(N):
            s = 0.0
            for j in range(i):
                s += _DP_A[i, j] * K[j, m]
            yi[m] = y[m] + h * s
        _k_rhs(P, t + _C[i] * h, yi, tau, K[i])
    acc = 0.0
    for m in range(N):
        s = 0.0
        e = 0.0
        for j in range(7):
            s += _B[j] * K[j, m]
            e += _E[j] * K[j, m]
        yn = y[m] + h * s
        ynew[m] = yn
        sc = atol + rtol * max(abs(y[m]), abs(yn))
        r = h * e / sc
        acc += r * r
        fnew[m] = K[6, m]
    return math.sqrt(acc / N)


def _hermite_root(p0: float, p1: float, m0: float, m1: float) -> float:
    """Smallest root in (0, 1) of the cubic Hermite p(s) with p(0)=p0, p(1)=p1 (p0 p1 < 0)."""
    c3 = 2 * p0 + m0 - 2 * p1 + m1
    c2 = -3 * p0 - 2 * m0 + 3 * p1 - m1
    lo = 0.0
    flo = p0
    hi = 1.0
    # the first sign change on a 16-point grid, then bisection to ~1e-16
    for k in range(1, 17):
        s = k / 16.0
        fs = ((c3 * s + c2) * s + m0) * s + p0
        if fs == 0.0:
            return s
        if (fs > 0.0) != (flo > 0.0):
            hi = s
            break
        lo = s
        flo = fs
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        fm = ((c3 * mid + c2) * mid + m0) * mid + p0
        if (fm > 0.0) == (flo > 0.0):
            lo = mid
            flo = fm
        else:
            hi = mid
    return hi


def _k_reversal(y: Any, ynew: Any, f0: Any, fnew: Any, h: float, n: int) -> float:
    """Step length just past the earliest velocity reversal of a step, or -1 (none)."""
    best = 2.0
    for i in range(n):
        v0 = y[n + i]
        v1 = ynew[n + i]
        if (v0 > 0.0 and v1 < 0.0) or (v0 < 0.0 and v1 > 0.0):
            s = _hermite_root(v0, v1, h * f0[n + i], h * fnew[n + i])
            if 0.0 < s < best:
                best = s
    if best > 1.0:
        return -1.0
    return h * min(1.0, best * (1.0 + 1e-7) + 1e-12)


def _k_advance(P: Any, t: float, y: Any, f0: Any, h: float, h_max: float, t_next: float,
               tau: Any, rtol: float, atol: float, max_speed: float, in_contact: bool,
               max_gap: float, ctr: Any, max_evals: int, ws: Any) -> Any:
    """Integrate from t towards t_next (same step logic as the Python loop of `simulate`).

    y and f0 are updated in place. Returns (status, t, h, g_end, h_step, max_gap, bad):
    for _ST_CROSS, y/f0 are the state at the start of the crossing step of length h_step
    whose end has gap g_end; for a failure, bad is the time of the offending state.
    ctr = [steps, rejected, reversals, evaluations].
    """
    n = y.shape[0] // 3
    has_wall = P[2][1] != 0
    has_friction = P[2][3] != 0
    ynew, fnew, K = ws[0], ws[1], ws[2]
    retrying = False
    h_resume = h
    while t < t_next - 1e-15:
        h = min(h, h_max, t_next - t)
        if t_next - t - h < 1e-14:
            h = t_next - t
        err = _k_dp(P, t, y, f0, h, tau, rtol, atol, ynew, fnew, K)
        ctr[0] += 1
        ctr[3] += 6
        if not math.isfinite(err):
            err = 1e10
        if err > 1.0:
            ctr[1] += 1
            if has_friction and not retrying:
                hk = _k_reversal(y, ynew, f0, fnew, h, n)
                if hk > 0.0:
                    h_resume = h - hk
                    h = hk
                    retrying = True
                    ctr[2] += 1
                    continue
            retrying = False
            h *= max(0.2, 0.9 * err**-0.2)
            if h < 1e-14:
                return _ST_UNDERFLOW, t, h, 0.0, h, max_gap, t
            st = _k_check(y, n, max_speed, ctr, max_evals)
            if st != _ST_DONE:
                return st, t, h, 0.0, h, max_gap, t
            continue
        st = _k_check(ynew, n, max_speed, ctr, max_evals)
        if st != _ST_DONE:
            return st, t, h, 0.0, h, max_gap, t + h
        if has_wall:
            g_new = _k_gap(P, ynew)
            crossed = (g_new > 0.0) if in_contact else (g_new < 0.0)
            if crossed:
                return _ST_CROSS, t, h, g_new, h, max_gap, t
            if not in_contact:
                max_gap = max(max_gap, g_new)
        t = t + h
        y[:] = ynew
        f0[:] = fnew
        if retrying:
            h = max(h_resume, h)
        else:
            h *= min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** -0.2))
        retrying = False
    return _ST_DONE, t, h, 0.0, h, max_gap, t


def _k_check(y: Any, n: int, max_speed: float, ctr: Any, max_evals: int) -> int:
    for m in range(y.shape[0]):
        if not math.isfinite(y[m]):
            return _ST_NONFINITE
    for m in range(n, 2 * n):
        if abs(y[m]) > max_speed:
            return _ST_SPEED
    if max_evals >= 0 and ctr[3] > max_evals:
        return _ST_BUDGET
    return _ST_DONE


_SIMPLE_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
_KERNEL_NAMES = (
    "_mm", "_mv", "_mtv", "_dot", "_k_rot", "_k_fk", "_k_tip", "_k_contact_u", "_k_aba",
    "_k_rhs", "_k_sample_info",
    "_k_gap", "_k_dp", "_hermite_root", "_k_reversal", "_k_advance", "_k_check",
)
_KERNELS: dict[str, Any] = {}


def numba_available() -> bool:
    """True if numba can be imported (the "compiled" method is then available)."""
    try:
        importlib.import_module("numba")
    except ImportError:
        return False
    return True


def _compiled() -> dict[str, Any]:
    """The numba-compiled kernels (compiled once, cached on disk by numba)."""
    if not _KERNELS:
        numba = importlib.import_module("numba")
        g = globals()
        for name in _KERNEL_NAMES:
            _KERNELS[name + "_py"] = g[name]
        for name in _KERNEL_NAMES:
            g[name] = numba.njit(cache=True, nogil=True)(g[name])
        for name in _KERNEL_NAMES:
            _KERNELS[name] = g[name]
    return _KERNELS


def _sinusoid_params(w: Signal | None, n: int) -> FloatArray | None:
    """(4, n) [amplitude, omega, phase, offset] of a `Sinusoid`, zeros for None, else None."""
    from pegasus.disturbances import Sinusoid

    if w is None:
        return np.zeros((4, n))
    if type(w) is not Sinusoid or w.n != n:
        return None
    return np.array([w.amplitude, w.omega, w.phase, w.offset], dtype=float)


def _kernel_params(plant: _Plant) -> tuple[Any, ...] | None:
    """The arrays the compiled kernels read, or None if the model or inputs are unsupported."""
    model, n = plant.model, plant.n
    ji = np.zeros((n, 2), dtype=np.int64)
    jA = np.zeros((n, 3))
    jR = np.zeros((n, 3, 3))
    jP = np.zeros((n, 3))
    inert = np.zeros((n, 6, 6))
    for j in range(1, model.njoints):
        jm = model.joints[j]
        sn = jm.shortname()
        if jm.nq != 1 or jm.nv != 1 or jm.idx_v != j - 1:
            return None
        if sn in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
            axis = np.asarray(jm.extract().axis, dtype=float)
            kind = 0 if "Revolute" in sn else 1
        elif len(sn) == 12 and sn[:11] in ("JointModelR", "JointModelP") and sn[11] in "XYZ":
            axis = np.array(_SIMPLE_AXES[sn[11]])
            kind = 0 if sn[10] == "R" else 1
        else:
            return None
        ji[j - 1] = (model.parents[j] - 1, kind)
        jA[j - 1] = axis
        jR[j - 1] = model.jointPlacements[j].rotation
        jP[j - 1] = model.jointPlacements[j].translation
        inert[j - 1] = model.inertias[j].matrix()
    frame = model.frames[plant.fid]
    fj = int(frame.parentJoint) - 1
    if fj < 0:
        return None
    anc = np.zeros(n, dtype=np.bool_)
    j = fj
    while j >= 0:
        anc[j] = True
        j = int(ji[j, 0])
    w1 = _sinusoid_params(plant.w1, n)
    w2 = _sinusoid_params(plant.w2, n)
    if w1 is None or w2 is None:
        return None
    mf = np.zeros(11)
    mf[0:3] = model.gravity.linear
    if plant.wall is not None:
        mf[3:6] = plant.wn
        mf[6:9] = plant.wp
        mf[9] = plant.k
        mf[10] = plant.c
    mi = np.array(
        [
            fj,
            plant.wall is not None,
            0,
            plant.friction is not None,
            plant.w1 is not None,
            plant.w2 is not None,
            plant.identity,
        ],
        dtype=np.int64,
    )
    Tm = np.array([plant.T, plant.T_inv, plant.T_inv_T], dtype=float)
    frc = np.zeros((3, n))
    if plant.friction is not None:
        frc[0], frc[1], frc[2] = plant.s0, plant.s1, plant.s1_fc
    fp = np.array(frame.placement.translation, dtype=float)
    return (ji, jA, mi, fp, mf, anc, inert, Tm, frc, w1, w2, jR, jP)


class _FastPlant(_Plant):
    """`_Plant` with one fused right-hand side.

    Fewer Python-level calls, no Jacobian product in model coordinates (the wall torque is
    added in URDF coordinates), closed-form sinusoidal disturbances.
    """

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        n = self.n
        self._w1p = _sinusoid_params(self.w1, n) if self.w1 is not None else None
        self._w2p = _sinusoid_params(self.w2, n) if self.w2 is not None else None
        if self.wall is not None:
            self._wn_wp = float(self.wn @ self.wp)

    def rhs(self, t: float, y: FloatArray) -> FloatArray:
        n = self.n
        self.evaluations += 1
        q = y[:n]
        v = y[n : 2 * n]
        tau = self.tau
        if self._w1p is not None:
            p = self._w1p
            tau = tau + (p[0] * np.sin(p[1] * t + p[2]) + p[3])
        elif self.w1 is not None:
            tau = tau + self.w1(t)
        if self.friction is not None:
            z = y[2 * n :]
            tau = tau - (self.s0 * v + z)
            dz = self.s1 * v - self.s1_fc * np.abs(v) * z
            if self._w2p is not None:
                p = self._w2p
                dz = dz + (p[0] * np.sin(p[1] * t + p[2]) + p[3])
            elif self.w2 is not None:
                dz = dz + self.w2(t)
        else:
            dz = np.zeros(n)
        model, data = self.model, self.data
        if self.identity:
            qu, vu, tu = q, v, tau
        else:
            qu, vu, tu = self.T @ q, self.T @ v, self.T_inv_T @ tau
        if self.wall is not None:
            pin.forwardKinematics(model, data, qu)
            tip = pin.updateFramePlacement(model, data, self.fid).translation
            g = float(self.wn @ tip) - self._wn_wp
            if g < 0.0:
                J = pin.computeFrameJacobian(model, data, qu, self.fid, _LWA)
                J = np.asarray(J).reshape(6, self.n)[:3]
                F = -self.k * g
                if self.c > 0.0:
                    F -= self.c * float(self.wn @ (J @ vu))
                if F > 0.0:
                    tu = tu + J.T @ (F * self.wn)
        a = pin.aba(model, data, qu, vu, tu)
        if not self.identity:
            a = self.T_inv @ a
        return np.concatenate((v, a, dz))


def _dp_step_fast(
    f: Callable[[float, FloatArray], FloatArray],
    t: float,
    y: FloatArray,
    f0: FloatArray,
    h: float,
    rtol: float,
    atol: float,
    K: FloatArray,
) -> tuple[FloatArray, float, FloatArray]:
    """`_dp_step` with the stages stacked in the preallocated (7, N) array K."""
    K[0] = f0
    for i in range(1, 7):
        K[i] = f(t + _C[i] * h, y + h * (_DP_A[i, :i] @ K[:i]))
    y_new = y + h * (_B[:6] @ K[:6])
    r = (h * (_E @ K)) / (atol + rtol * np.maximum(np.abs(y), np.abs(y_new)))
    return y_new, math.sqrt(float(r @ r) / r.shape[0]), K[6].copy()


def _velocity_reversal_fast(
    y: FloatArray, y_new: FloatArray, f0: FloatArray, f_new: FloatArray, h: float, n: int
) -> float | None:
    """`_velocity_reversal` with a scalar root finder instead of np.roots."""
    hk = _KERNELS.get("_k_reversal_py", _k_reversal)(y, y_new, f0, f_new, h, n)
    return None if hk <= 0.0 else float(hk)


class _CallableController(Controller):
    def __init__(self, fn: Callable[[Measurement], ArrayLike], n: int) -> None:
        self.fn = fn
        self.n = n

    def torque(self, measurement: Measurement) -> FloatArray:
        return np.asarray(self.fn(measurement), dtype=float)
