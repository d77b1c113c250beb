"""The pure pieces of a run (`pegasus.integration.run_loop._Run`): no state of their own.

The sample grid (`sample_time`), the compiled loop's input and output buffers
(`compiled_loop_arrays`), the divergence and budget checks (`state_problem`), and the
assembly of the `pegasus.simulation_result.SimulationResult` (`make_result`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.dynamics.model import as_vector
from pegasus.integration.layouts import SAMPLE_INFO_SIZE, RecordBlock
from pegasus.integration.plant import Signal, _Plant
from pegasus.integration.recorder import _Recorder
from pegasus.simulation_options import IntegratorOptions
from pegasus.simulation_result import ContactEvent, SimulationResult

FloatArray = NDArray[np.float64]

BLOCK_ROWS = 4096  # control samples per `_k_samples` call at most (its output arrays)


def sample_time(k: int, t0: float, Ts: float, n_samples: int, t_end: float) -> float:
    """Time of control sample k [s]; the last one snaps to t_end (as `_k_samples` does)."""
    t_k = t0 + k * Ts
    if k == n_samples and t_end - t_k < 1e-12:
        t_k = t_end
    return t_k


def compiled_loop_arrays(
    sensor_noise: Signal | None, t0: float, Ts: float, n_samples: int, t_end: float, n: int,
    n_tele: int,
) -> tuple[FloatArray, RecordBlock]:
    """w0 at every sample time (as the Python loop evaluates it) and the record blocks."""
    if sensor_noise is None:
        noise = np.zeros((1, n))
    else:
        noise = np.zeros((n_samples + 1, n))
        for k in range(n_samples + 1):
            t_k = sample_time(k, t0, Ts, n_samples, t_end)
            noise[k] = as_vector("sensor_noise(t)", sensor_noise(t_k), n)
    rows = min(n_samples + 1, BLOCK_ROWS)
    out = RecordBlock(
        t=np.zeros(rows),
        y=np.zeros((rows, 3 * n)),
        tau=np.zeros((rows, n)),
        info=np.zeros((rows, SAMPLE_INFO_SIZE)),
        telemetry=np.zeros((rows, n_tele)),
        measured_force=np.zeros((rows, 3)),
    )
    return noise, out


def state_problem(t_now: float, y_now: FloatArray, n: int, opts: IntegratorOptions,
                  evaluations: int, elapsed: Callable[[], float]) -> str | None:
    """Why the run must stop at (t_now, y_now), or None.

    A non-finite state, a joint speed above ``opts.max_speed``, the right-hand-side budget
    (``evaluations`` so far) or the wall-clock budget (``elapsed()`` [s], called only when
    there is one) spent. The message names the fix.
    """
    if not np.all(np.isfinite(y_now)):
        return (f"state became non-finite at t = {t_now:.6g} s; reduce the gains or the wall "
                "stiffness, or raise the control rate")
    speed = float(np.max(np.abs(y_now[n : 2 * n])))
    if speed > opts.max_speed:
        return (f"joint speed {speed:.3g} exceeds max_speed = {opts.max_speed:g} at t = "
                f"{t_now:.6g} s: the closed loop is unstable; reduce the gains or the wall "
                "stiffness, or raise the control rate")
    if opts.max_rhs_evaluations is not None and evaluations > opts.max_rhs_evaluations:
        return (f"right-hand-side budget of {opts.max_rhs_evaluations} evaluations exhausted "
                f"at t = {t_now:.6g} s; the problem is too stiff for the tolerances: reduce "
                "the wall stiffness or raise max_rhs_evaluations")
    if opts.max_wall_time is not None and elapsed() > opts.max_wall_time:
        return (f"wall-clock budget of {opts.max_wall_time:g} s exhausted at t = "
                f"{t_now:.6g} s; raise max_wall_time or simplify the problem")
    return None


def replace_gap(e: ContactEvent, gap: float) -> ContactEvent:
    """The release event ``e`` with its largest gap before the next onset [m]."""
    return ContactEvent(
        e.kind, e.time, e.tip_velocity, e.normal_velocity, e.force, e.q, max(gap, 0.0)
    )


def make_result(rec: _Recorder, plant: _Plant, rate: float, events: list[ContactEvent],
                info: dict[str, Any], status: str) -> SimulationResult:
    """The run's `SimulationResult` from its record, events and statistics."""
    return SimulationResult(
        robot=plant.robot,
        wall=plant.wall,
        control_rate=rate,
        events=events,
        info=info,
        status=status,
        **rec.columns(plant.n),
    )
