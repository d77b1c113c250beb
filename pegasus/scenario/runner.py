"""Running a scenario: build it, simulate it and compute its metrics."""

from __future__ import annotations

import sys
import time
import typing
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import PegasusError, SimulationDiverged

if typing.TYPE_CHECKING:
    from pegasus.simulator import IntegratorOptions

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass
from pegasus.scenario.builder import ScenarioSetup, build
from pegasus.scenario.definition import Scenario
from pegasus.scenario.parsing import _positive, _sample_budget

FloatArray = NDArray[np.float64]

__all__ = [
    "ScenarioRun",
    "run_scenario",
]


if typing.TYPE_CHECKING:
    from pegasus.simulator import IntegratorOptions


@dataclass
class ScenarioRun:
    """The outcome of `run_scenario`: the result, its metrics and the setup."""

    setup: ScenarioSetup
    result: Any
    metrics: dict[str, Any]
    error: PegasusError | None = None


def run_scenario(
    scenario: Scenario,
    *,
    controller: str | None = None,
    mode: str | None = None,
    duration: float | None = None,
    options: IntegratorOptions | None = None,
) -> ScenarioRun:
    """Build and simulate a scenario; metrics per `pegasus.metrics.closed_loop_metrics`.

    ``options`` replaces the integrator options (default: the scenario's rtol and atol,
    the other `IntegratorOptions` defaults). A diverged run raises `SimulationDiverged`
    with the partial result attached.
    """
    from pegasus.metrics import closed_loop_metrics
    from pegasus.simulator import IntegratorOptions, simulate

    if duration is not None:
        _positive("--duration", duration)
        _sample_budget("--duration", duration, scenario.simulation.control_rate_hz)
    setup = build(scenario, controller=controller, mode=mode)
    sim = scenario.simulation
    t0 = time.perf_counter()
    run_metadata = {
        "scenario": scenario.name,
        "scenario_toml": scenario.to_toml(),
        "controller": setup.kind,
        "mode": setup.mode,
        "q_d": setup.q_d.copy(),
        "force_ref_N": setup.force_ref,
    }
    try:
        result = simulate(
            setup.robot,
            q0=setup.q0,
            v0=setup.v0,
            duration=duration or sim.duration_s,
            wall=setup.wall,
            friction=setup.friction,
            controller=setup.controller,
            control_rate=sim.control_rate_hz,
            torque_disturbance=setup.torque_disturbance,
            friction_disturbance=setup.friction_disturbance,
            sensor_noise=setup.sensor_noise,
            force_sensor=setup.force_sensor,
            options=options or IntegratorOptions(rtol=sim.rtol, atol=sim.atol),
            allow_initial_penetration=scenario.reference.allow_initial_contact,
        )
    except SimulationDiverged as exc:  # the partial run keeps what produced it (a saved file)
        if exc.result is not None:
            exc.result.metadata.update(run_metadata)
        raise
    result.info.setdefault("wall_time_s", time.perf_counter() - t0)
    result.metadata.update(run_metadata)
    metrics = closed_loop_metrics(
        result,
        setup.q_d,
        setup.force_ref,
        window=sim.metrics_window_s,
        settling_band=sim.settling_band_N,
    )
    if setup.synthesis is not None:
        metrics["gamma"] = float(setup.synthesis.gamma)
        metrics["gamma_min"] = float(setup.synthesis.gamma_min)
    else:
        metrics["gamma"] = None
        metrics["gamma_min"] = None
    metrics["controller"] = setup.kind
    metrics["mode"] = setup.mode
    return ScenarioRun(setup, result, metrics)
