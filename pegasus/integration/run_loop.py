"""One simulation's loop (`_Run`): control samples, integration intervals, contact events.

`pegasus.simulator.simulate` validates its inputs and builds a `_Run`; `execute` runs it
once and returns the `pegasus.simulation_result.SimulationResult`. The pieces it drives live
in this package (`plant`: the right-hand side, the oracle; `dopri`: steps, events, reversals;
`kernels`, `kernel_params`, `controller_params` and `codegen`: the compiled path;
`recorder`: the result rows).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.control.base import Controller, Measurement
from pegasus.control.compiled import Sample
from pegasus.dynamics.force_sensor import ForceSensorSpec
from pegasus.errors import (
    ShapeError,
    SimulationDiverged,
)
from pegasus.integration import compile_clock
from pegasus.integration.controller_params import _LawKernel
from pegasus.integration.dopri import (
    _dp_step,
    _locate_event,
    _velocity_reversal,
    _velocity_reversal_fast,
)
from pegasus.integration.kernels import (
    _ST_ALL_SAMPLES,
    _ST_CROSS,
    _ST_DONE,
    _ST_PAUSE,
    _ST_SLICE,
    _ST_TORQUE,
    _ST_UNDERFLOW,
    _compiled,
)
from pegasus.integration.layouts import (
    FORCE,
    N_COUNTERS,
    REJECTED_STEPS,
    RHS_EVALUATIONS,
    SAMPLE_INFO_SIZE,
    STEPS,
    VELOCITY_REVERSALS,
    RecordBlock,
    StepWorkspace,
)
from pegasus.integration.plant import Signal, _Plant
from pegasus.integration.recorder import _Recorder
from pegasus.integration.run_support import (
    compiled_loop_arrays,
    make_result,
    replace_gap,
    sample_time,
    state_problem,
)
from pegasus.integration.sensor_run import _SensorRun
from pegasus.simulation_options import IntegratorOptions
from pegasus.simulation_result import ContactEvent, SimulationResult

FloatArray = NDArray[np.float64]

logger = logging.getLogger("pegasus.simulator")


class _Run:
    """One simulation: its state, the loop over control samples and the intervals between.

    `simulate` validates the inputs and builds it; `execute` runs it once. The state is
    (t, y, f0 = dy/dt at t, h = the next step size, in_contact) plus the record, the events
    and the counters. Two integrator paths share the step logic: "reference" (the oracle)
    steps in Python (`_interval_python`), "compiled" in the numba kernels
    (`_interval_compiled`), and with the paper's law compiled too, whole runs of samples
    go through `_k_samples` (`_samples_compiled`), which returns only for what Python must do
    (locate a contact event, check the wall clock, empty a full record block).
    """

    def __init__(
        self,
        plant: _Plant,
        ctrl: Controller,
        opts: IntegratorOptions,
        method: str,
        P: tuple[Any, ...] | None,
        y0: FloatArray,
        t0: float,
        duration: float,
        control_rate: float,
        sensor_noise: Signal | None,
        force_sensor: ForceSensorSpec | None = None,
    ) -> None:
        n = plant.n
        self.plant, self.ctrl, self.opts, self.P = plant, ctrl, opts, P
        self.n, self.sensor_noise = n, sensor_noise
        self.kern: dict[str, Any] | None = _compiled() if P is not None else None
        self.control_rate = control_rate
        self.Ts = 1.0 / control_rate
        self.h_max = min(opts.max_step or self.Ts, self.Ts)
        # a last partial period is kept: its end is the last sample (`sample_time` snaps)
        self.n_samples = int(math.ceil(duration * control_rate - 1e-9))
        # the compiled loop returns every slice_steps steps so the wall-clock budget is checked
        self.slice_steps = -1 if opts.max_wall_time is None else 200
        self.t0, self.t_end = t0, t0 + duration
        self.reversal_fn = _velocity_reversal if method == "reference" else _velocity_reversal_fast

        self.y = y0
        self.t = t0
        self.h = min(self.h_max, 1e-4)
        self.tau = np.zeros(n)
        self.rec = _Recorder()
        self.events: list[ContactEvent] = []
        self.info: dict[str, Any] = {
            "steps": 0,
            "rejected_steps": 0,
            "event_iterations": 0,
            "velocity_reversals": 0,
            "control_samples": 0,
            "sample_time_s": self.Ts,
            "method": method,
        }
        g = plant.gap(y0[:n])
        self.in_contact = g < 0.0
        if plant.wall is not None:
            self.info["initial_contact"] = bool(self.in_contact)
        if self.in_contact:
            self.info["initial_penetration_m"] = -float(g)
            logger.warning("initial posture penetrates the wall by %.3g m", -g)
        self.clock: compile_clock.CompileTime | None = None
        self.compile_before = 0.0  # compile time [s] spent before wall_start (setup)
        self.max_gap_since_release = -math.inf
        self.last_release: int | None = None
        self.wall_start = time.perf_counter()

        self.ck: _LawKernel | None = None  # the controller as a compiled law (the loop's door)
        self.noise = np.zeros((1, n))  # w0 at every sample, and the record blocks (_k_samples)
        self.fs = _SensorRun(force_sensor, control_rate, self.n_samples)  # the force sensor
        self.info.update(self.fs.info())
        self.out: RecordBlock | None = None
        n_state = 3 * n
        self.ctr = np.zeros(N_COUNTERS, dtype=np.int64)  # compiled: the step counters
        self.K = np.zeros((7, n_state))
        self.sinfo = np.zeros(SAMPLE_INFO_SIZE)  # compiled: the sample info at the state
        self.ws = StepWorkspace(np.zeros(n_state), np.zeros(n_state), self.K)
        self.f0 = np.zeros(n_state)
        self.step_fn: Callable[..., tuple[FloatArray, float, FloatArray]] = _dp_step
        if self.kern is not None:
            self.kern["_k_sample_info"](P, self.y.copy(), self.sinfo)
            self.ynew_ev, self.fnew_ev = np.zeros(n_state), np.zeros(n_state)
            self.step_fn = self._step_compiled

    # ---- the run

    def execute(self) -> SimulationResult:
        """Every control sample and the interval after it; the result (or the error)."""
        k = -1
        while k < self.n_samples:
            k += 1
            if k >= 1 and self.ck is not None:
                k = self._samples_compiled(k)
                continue
            t_next = self._control_sample(k)
            if t_next is None:
                break
            if self.kern is not None:
                self._interval_compiled(t_next)
            else:
                self._interval_python(t_next)
        self._close_release()
        if self.ck is not None:
            self.ck.store()
        self._finish_info()
        return self._result("ok")

    def _control_sample(self, k: int) -> float | None:
        """Sample k: measure, compute and hold the torque, record the row.

        Returns the end of the interval that follows, or None after the last sample.
        """
        n, plant, ctrl, opts = self.n, self.plant, self.ctrl, self.opts
        t = self.t = sample_time(k, self.t0, self.Ts, self.n_samples, self.t_end)
        y = self.y
        q, v, z = y[:n], y[n : 2 * n], y[2 * n :]
        q_meas = q + self.sensor_noise(t) if self.sensor_noise is not None else q.copy()
        if self.kern is None:
            _, F_now, _ = plant.contact(q, v)
        else:
            F_now = float(self.sinfo[FORCE])
        f_meas = self.fs.read(k, F_now, plant.wn if plant.wall is not None else None)
        if k == 0:
            ctrl.reset(Measurement(t, q_meas, v.copy(), z.copy(), f_meas, self.Ts))
            if self.kern is not None and opts.compiled_controller:
                self.ck = _LawKernel.of(ctrl)
            self.info["controller"] = "compiled" if self.ck is not None else "python"
            if self.ck is not None:
                self.noise, self.out = compiled_loop_arrays(
                    self.sensor_noise, self.t0, self.Ts, self.n_samples, self.t_end, n,
                    self.ck.tele.shape[0],
                )
        if self.ck is not None:
            self.ck.step(Sample(t, q_meas, v.copy(), z.copy(), f_meas, self.Ts))
            tau_new = self.ck.u
        else:
            raw = ctrl.torque(Measurement(t, q_meas, v.copy(), z.copy(), f_meas, self.Ts))
            tau_new = np.asarray(raw, dtype=float)
            if tau_new.shape != (n,):
                raise ShapeError(
                    f"controller returned torque of shape {tau_new.shape}; expected ({n},)"
                )
        if not math.isfinite(float(tau_new.sum())) and not np.all(np.isfinite(tau_new)):
            raise self._bad_torque(tau_new)
        self.tau = tau_new.copy()
        plant.tau = self.tau
        self.info["control_samples"] += 1
        self.rec.add(plant, t, y, self.tau,
                     sample_info=self.sinfo if self.kern is not None else None,
                     measured_force=self.fs.reading)
        if self.ck is not None:
            self.ck.record_telemetry(self.rec, np.array([t]), self.ck.tele[None, :])
        else:
            self.rec.add_telemetry(t, ctrl.telemetry())
        t_next = min(self.t0 + (k + 1) * self.Ts, self.t_end)
        return None if t_next <= t + 1e-15 else t_next

    # ---- the Python step loop ("reference", the oracle)

    def _interval_python(self, t_next: float) -> None:
        """Integrate over [t, t_next] with the torque held (Dormand-Prince steps in Python)."""
        n, plant, opts, info = self.n, self.plant, self.opts, self.info
        self.f0 = plant.rhs(self.t, self.y)
        retrying_kink = False
        h_resume = self.h
        while self.t < t_next - 1e-15:
            t, y, f0 = self.t, self.y, self.f0
            h = min(self.h, self.h_max, t_next - t)
            if t_next - t - h < 1e-14:
                h = t_next - t
            self.h = h
            y_new, err, f_new = self.step_fn(plant.rhs, t, y, f0, h, opts.rtol, opts.atol)
            info["steps"] += 1
            if not np.isfinite(err):
                err = 1e10
            if err > 1.0:
                info["rejected_steps"] += 1
                h_kink = (self.reversal_fn(y, y_new, f0, f_new, h, n)
                          if plant.friction else None)
                if h_kink is not None and not retrying_kink:
                    # the Dahl |v| kink: end the step just past the reversal (see module doc)
                    h_resume = h - h_kink
                    self.h = h_kink
                    retrying_kink = True
                    info["velocity_reversals"] += 1
                    continue
                retrying_kink = False
                self.h = h * max(0.2, 0.9 * err**-0.2)
                if self.h < 1e-14:
                    raise self._diverged(
                        f"step size underflow at t = {t:.6g} s (h = {self.h:.3g} s): the system "
                        "is too stiff; reduce the wall stiffness or the gains"
                    )
                self._check_state(t, y)
                continue
            self._check_state(t + h, y_new)
            crossed = False
            if plant.wall is not None:
                g_new = plant.gap(y_new[:n])
                crossed = (g_new < 0.0) if not self.in_contact else (g_new > 0.0)
                if not crossed and not self.in_contact:
                    self.max_gap_since_release = max(self.max_gap_since_release, g_new)
            if crossed:
                self._on_crossing(h, g_new)
                self.h = max(min(self.h, t_next - self.t), 1e-9)
                continue
            self.t = t + h
            self.y = y_new
            self.f0 = f_new
            if retrying_kink:
                # past the kink the solution is smooth again: resume the step that hit it
                self.h = max(h_resume, h)
            else:
                self.h = h * min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** -0.2))
            retrying_kink = False
        # drop the float residue so the next sample lands on the grid
        self.t = t_next

    # ---- the compiled path

    def _step_compiled(
        self,
        f: Callable[[float, FloatArray], FloatArray],
        t_s: float,
        y_s: FloatArray,
        f_s: FloatArray,
        h_s: float,
        rtol: float,
        atol: float,
    ) -> tuple[FloatArray, float, FloatArray]:
        """One kernel Dormand-Prince step (event location on the compiled path)."""
        assert self.kern is not None
        self.ctr[RHS_EVALUATIONS] += 6
        err_s = self.kern["_k_dp"](self.P, t_s, y_s, f_s, h_s, self.tau, rtol, atol,
                                   self.ynew_ev, self.fnew_ev, self.K)
        return self.ynew_ev.copy(), err_s, self.fnew_ev.copy()

    def _interval_compiled(self, t_next: float) -> None:
        """The right-hand side at the sample, then the interval in the kernels.

        One kernel call (`_k_interval`) when nothing happens in the interval.
        """
        kern, opts = self.kern, self.opts
        assert kern is not None
        if opts.max_wall_time is not None:
            self._check_state(self.t, self.y)
        status, self.t, self.h, g_end, h_c, mg, t_bad = kern["_k_interval"](
            self.P, self.t, self.y, self.f0, self.h, self.h_max, t_next, self.tau,
            opts.rtol, opts.atol, opts.max_speed, self.in_contact, self.max_gap_since_release,
            self.ctr, self._max_evals_left(), self.ws, self.slice_steps, self.sinfo,
        )
        if not self.in_contact:
            self.max_gap_since_release = mg
        if status == _ST_DONE:  # the sample information is already at t_next
            self.t = t_next
            return
        self._finish_interval_compiled(t_next, (status, g_end, h_c, t_bad))

    def _max_evals_left(self) -> int:
        if self.opts.max_rhs_evaluations is None:
            return -1
        return self.opts.max_rhs_evaluations - self.plant.evaluations

    def _finish_interval_compiled(self, t_next: float, pending: tuple[Any, ...] | None) -> None:
        """Integrate (compiled) to t_next, locating crossings; leaves t = t_next, sinfo updated.

        ``pending``: a status the kernel already returned for this interval, handled first.
        """
        kern, P, opts = self.kern, self.P, self.opts
        assert kern is not None and P is not None
        while True:
            if pending is None:
                status, self.t, self.h, g_end, h_c, mg, t_bad = kern["_k_advance"](
                    P, self.t, self.y, self.f0, self.h, self.h_max, t_next, self.tau,
                    opts.rtol, opts.atol, opts.max_speed, self.in_contact,
                    self.max_gap_since_release, self.ctr, self._max_evals_left(), self.ws,
                    self.slice_steps,
                )
                if not self.in_contact:
                    self.max_gap_since_release = mg
            else:
                status, g_end, h_c, t_bad = pending
                pending = None
            if status == _ST_DONE:
                break
            if status == _ST_SLICE:
                self._check_state(self.t, self.y)  # raises when the wall-clock budget is spent
                continue
            if status == _ST_CROSS:
                self._on_crossing(h_c, g_end)
                self.h = max(min(self.h, t_next - self.t), 1e-9)
                continue
            if status == _ST_UNDERFLOW:
                raise self._diverged(
                    f"step size underflow at t = {self.t:.6g} s (h = {self.h:.3g} s): the "
                    "system is too stiff; reduce the wall stiffness or the gains"
                )
            self._check_state(t_bad, self.ws.y_new if t_bad != self.t else self.y)
            raise self._diverged(f"integration failed at t = {t_bad:.6g} s")  # pragma: no cover
        self.t = t_next
        kern["_k_sample_info"](P, self.y, self.sinfo)

    def _samples_compiled(self, k0: int) -> int:
        """Samples k0, k0 + 1, ... in compiled calls (`_k_samples`).

        Returns the last sample handled, its interval finished (n_samples at the end).
        """
        kern, ck, out, opts = self.kern, self.ck, self.out, self.opts
        assert kern is not None and ck is not None and out is not None
        k_at = k0
        while True:
            status, k_at, self.t, self.h, g_end, h_c, mg, t_bad, rows = ck.loop(
                ck.params, ck.state, ck.tele, self.P, self.y, self.f0, self.sinfo, ck.u,
                ck.qm, self.t0, self.Ts, k_at, self.n_samples, self.t_end, self.h, self.h_max,
                opts.rtol, opts.atol, opts.max_speed, self.in_contact,
                self.max_gap_since_release, self.ctr, self._max_evals_left(), self.ws,
                self.slice_steps, self.noise, self.sensor_noise is not None,
                *self.fs.loop_args(), *out,
            )
            if not self.in_contact:
                self.max_gap_since_release = mg
            self.rec.add_rows(out.t[:rows], out.y[:rows], out.tau[:rows], out.info[:rows],
                              measured_force=out.measured_force[:rows])
            ck.record_telemetry(self.rec, out.t[:rows], out.telemetry[:rows])
            self.info["control_samples"] += rows
            self.tau = ck.u.copy()
            self.plant.tau = self.tau
            if status == _ST_ALL_SAMPLES:
                return self.n_samples
            if status == _ST_TORQUE:
                raise self._bad_torque(ck.u)
            if status == _ST_PAUSE:
                self._check_state(self.t, self.y)
                continue
            # the kernel stopped inside sample k_at's interval: finish it here
            t_next = min(self.t0 + (k_at + 1) * self.Ts, self.t_end)
            self._finish_interval_compiled(t_next, (status, g_end, h_c, t_bad))
            return k_at

    # ---- contact events

    def _on_crossing(self, h_c: float, g_end: float) -> None:
        """Locate the event inside the step [t, t + h_c] and record it."""
        n, plant, opts = self.n, self.plant, self.opts
        tau_ev, y_ev, f_ev, iters = _locate_event(
            plant,
            self.t,
            self.y,
            self.f0,
            h_c,
            g_prev=plant.gap(self.y[:n]),
            g_end=g_end,
            rtol=opts.rtol,
            atol=opts.atol,
            tol=opts.event_tol,
            step=self.step_fn,
        )
        self.info["event_iterations"] += iters
        self.t = self.t + tau_ev
        self.y = y_ev
        self.f0 = f_ev
        self.in_contact = not self.in_contact
        kind = "onset" if self.in_contact else "release"
        qe, ve = self.y[:n], self.y[n : 2 * n]
        vt = plant.jacobian(qe) @ ve
        _, Fe, _ = plant.contact(qe, ve)
        if kind == "onset":
            self._close_release()
            self.last_release = None
        self.events.append(ContactEvent(kind, self.t, vt, float(plant.wn @ vt), Fe, qe.copy()))
        if kind == "release":
            self.last_release = len(self.events) - 1
            self.max_gap_since_release = 0.0
        self.rec.add(plant, self.t, self.y, self.tau, sample=False,
                     measured_force=self.fs.reading)

    def _close_release(self) -> None:
        """Give the last release its largest gap before the next onset (or the end)."""
        if self.last_release is not None:
            e = self.events[self.last_release]
            self.events[self.last_release] = replace_gap(e, self.max_gap_since_release)

    # ---- checks, failures and the result

    def _check_state(self, t_now: float, y_now: FloatArray) -> None:
        """Raise `SimulationDiverged` (with the trajectory) if the state or a budget fails."""
        problem = state_problem(
            t_now, y_now, self.n, self.opts,
            self.plant.evaluations + int(self.ctr[RHS_EVALUATIONS]), self._elapsed,
        )
        if problem is not None:
            raise self._diverged(problem)

    def _bad_torque(self, tau_bad: FloatArray) -> SimulationDiverged:
        return self._diverged(
            f"controller returned a non-finite torque {tau_bad.tolist()} at t = {self.t:.6g} s; "
            "check its gains and inputs"
        )

    def _diverged(self, msg: str) -> SimulationDiverged:
        """The error to raise, carrying the trajectory so far."""
        if self.ck is not None:
            self.ck.store()
        self._finish_info()
        self.info["diverged_at_s"] = self.t
        self._close_release()
        return SimulationDiverged(msg, self._result("diverged"))

    def _elapsed(self) -> float:
        """Wall-clock seconds of the run so far, numba's compile time left out."""
        compiling = 0.0 if self.clock is None else self.clock.seconds - self.compile_before
        return max(time.perf_counter() - self.wall_start - compiling, 0.0)

    def _finish_info(self) -> None:
        """Final run statistics (the compiled path counts its steps in ctr)."""
        info, ctr = self.info, self.ctr
        if self.kern is not None:
            info["steps"] = int(ctr[STEPS])
            info["rejected_steps"] = int(ctr[REJECTED_STEPS])
            info["velocity_reversals"] = int(ctr[VELOCITY_REVERSALS])
        info.update(self.fs.info())
        info["compile_time_s"] = 0.0 if self.clock is None else self.clock.seconds
        info["wall_time_s"] = self._elapsed()
        info["rhs_evaluations"] = self.plant.evaluations + int(ctr[RHS_EVALUATIONS])

    def _result(self, status: str) -> SimulationResult:
        return make_result(self.rec, self.plant, self.control_rate, self.events, self.info,
                           status)
