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
    """

    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float | None = None
    event_tol: float = 1e-12
    max_speed: float = 1e3
    max_rhs_evaluations: int | None = None
    max_wall_time: float | None = None

    def __post_init__(self) -> None:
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
    ) -> None:
        n = plant.n
        q, v, z = y[:n].copy(), y[n : 2 * n].copy(), y[2 * n :].copy()
        g, F, _ = plant.contact(q, v)
        r = self.rows
        r["t"].append(t)
        r["q"].append(q)
        r["v"].append(v)
        r["z"].append(z)
        r["tau"].append(tau.copy())
        r["F"].append(F)
        r["gap"].append(g)
        r["tip"].append(plant.tip(q))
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
            q=stack("q", n),
            v=stack("v", n),
            friction_state=stack("z", n),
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

    plant = _Plant(robot, wall, friction, torque_disturbance, friction_disturbance)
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
    f0 = None  # FSAL cache: f(t, y)

    def diverged(msg: str) -> SimulationDiverged:
        info["wall_time_s"] = time.perf_counter() - wall_start
        info["rhs_evaluations"] = plant.evaluations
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
        if opts.max_rhs_evaluations is not None and plant.evaluations > opts.max_rhs_evaluations:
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

    for k in range(n_samples + 1):
        t_k = t0 + k * Ts
        if k == n_samples and t_end - t_k < 1e-12:
            t_k = t_end
        # ---- control sample: measure, compute, hold
        t = t_k
        q, v, z = y[:n], y[n : 2 * n], y[2 * n :]
        q_meas = q + sensor_noise(t) if sensor_noise is not None else q.copy()
        _, F_now, _ = plant.contact(q, v)
        meas = Measurement(t, q_meas, v.copy(), z.copy(), F_now, Ts)
        if k == 0:
            ctrl.reset(meas)
        try:
            raw = ctrl.torque(meas)
        except SimulationDiverged:
            raise
        tau_new = np.asarray(raw, dtype=float)
        if tau_new.shape != (n,):
            raise ShapeError(
                f"controller returned torque of shape {tau_new.shape}; expected ({n},)"
            )
        if not np.all(np.isfinite(tau_new)):
            raise diverged(
                f"controller returned a non-finite torque {tau_new.tolist()} at t = {t:.6g} s; "
                "check its gains and inputs"
            )
        tau = tau_new.copy()
        plant.tau = tau
        info["control_samples"] += 1
        rec.add(plant, t, y, tau)
        rec.add_telemetry(t, ctrl.telemetry())
        t_next = min(t0 + (k + 1) * Ts, t_end)
        if t_next <= t + 1e-15:
            break
        # ---- integrate over [t, t_next] with the torque held
        f0 = plant.rhs(t, y)
        retrying_kink = False
        h_resume = h
        while t < t_next - 1e-15:
            h = min(h, h_max, t_next - t)
            if t_next - t - h < 1e-14:
                h = t_next - t
            y_new, err, f_new = _dp_step(plant.rhs, t, y, f0, h, opts.rtol, opts.atol)
            info["steps"] += 1
            if not np.isfinite(err):
                err = 1e10
            if err > 1.0:
                info["rejected_steps"] += 1
                h_kink = _velocity_reversal(y, y_new, f0, f_new, h, n) if friction else None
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
                tau_ev, y_ev, f_ev, iters = _locate_event(
                    plant,
                    t,
                    y,
                    f0,
                    h,
                    g_prev=plant.gap(y[:n]),
                    g_end=g_new,
                    rtol=opts.rtol,
                    atol=opts.atol,
                    tol=opts.event_tol,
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
    info["rhs_evaluations"] = plant.evaluations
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
) -> tuple[float, FloatArray, FloatArray, int]:
    """Find tau in (0, h] with g(Phi(tau)) = 0 by Illinois regula falsi.

    Returns the step tau to the event on the side of the crossing (the new contact mode), the
    state there, f there, and the number of iterations.
    """
    n = plant.n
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
        yc, _, fc = _dp_step(plant.rhs, t, y, f0, c, rtol, atol)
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
        yb, _, fb = _dp_step(plant.rhs, t, y, f0, b, rtol, atol)
    assert fb is not None
    return b, yb, fb, iters


class _CallableController(Controller):
    def __init__(self, fn: Callable[[Measurement], ArrayLike], n: int) -> None:
        self.fn = fn
        self.n = n

    def torque(self, measurement: Measurement) -> FloatArray:
        return np.asarray(self.fn(measurement), dtype=float)
