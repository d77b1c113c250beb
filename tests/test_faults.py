"""Numerical faults end cleanly: a typed error naming the parameter to change, or a
`SimulationDiverged` keeping the partial trajectory, within a bounded wall-clock and
right-hand-side budget; never a hang or a NaN result.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

import pegasus
from pegasus.errors import ForceUnreachable, ParameterError, PegasusError, SimulationDiverged
from pegasus.scenario import build, paper_scenario

WALL_BUDGET_S = 30.0  # per run, passed to the integrator
RHS_BUDGET = 2_000_000
HARD_LIMIT_S = 60.0  # the test's own bound on a run's wall-clock time


def _run(changes: dict, duration: float, **opts):
    """Build the paper scenario with ``changes`` and simulate it under budgets.

    Returns (result or SimulationDiverged, elapsed seconds).
    """
    scenario = paper_scenario().replace(**changes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(scenario)
    options = pegasus.IntegratorOptions(
        max_wall_time=opts.pop("max_wall_time", WALL_BUDGET_S),
        max_rhs_evaluations=opts.pop("max_rhs_evaluations", RHS_BUDGET),
        **opts,
    )
    t0 = time.perf_counter()
    try:
        out = pegasus.simulate(
            setup.robot,
            q0=setup.q0,
            v0=setup.v0,
            duration=duration,
            wall=setup.wall,
            friction=setup.friction,
            controller=setup.controller,
            control_rate=scenario.simulation.control_rate_hz,
            torque_disturbance=setup.torque_disturbance,
            sensor_noise=setup.sensor_noise,
            options=options,
        )
    except SimulationDiverged as exc:
        out = exc
    return out, time.perf_counter() - t0


def _finite(res) -> bool:
    arrays = (res.t, res.q, res.v, res.tau, res.contact_force, res.gap, res.tip_position)
    return all(np.all(np.isfinite(a)) for a in arrays)


def _check_diverged(exc: SimulationDiverged, *words: str) -> None:
    msg = str(exc)
    assert any(w in msg for w in words), msg
    res = exc.result
    assert res is not None and res.status == "diverged" and len(res.t) >= 1
    assert _finite(res), "the partial trajectory holds non-finite values"


# xi2(0) = y(0) (notes E40) kicks the arm into the wall at 0.12 s, inside the 0.3 s runs
STIFF_EARLY = {"wall.stiffness_N_m": 1e7, "hinf.xi0": "measured"}


def test_very_stiff_wall_ends_within_budget():
    """k = 1e7 N/m: the integrator resolves the ~1 kHz contact; finite or a clear divergence."""
    out, elapsed = _run(STIFF_EARLY, duration=0.3)
    assert elapsed < HARD_LIMIT_S
    if isinstance(out, SimulationDiverged):
        _check_diverged(out, "stiffness", "budget")
    else:
        assert out.status == "ok" and _finite(out) and out.onsets


def test_very_stiff_wall_with_a_tight_budget_names_the_stiffness():
    out, elapsed = _run(STIFF_EARLY, duration=0.3, max_rhs_evaluations=8_000)
    assert elapsed < HARD_LIMIT_S
    assert isinstance(out, SimulationDiverged)
    _check_diverged(out, "wall stiffness")
    assert out.result.info["rhs_evaluations"] <= 8_000 + 1_000


def test_control_rate_below_contact_frequency_diverges_clearly():
    """20 Hz control with k = 1e4 N/m (contact ~30 Hz): unstable, says 'raise the control rate'."""
    out, elapsed = _run(
        {"simulation.control_rate_hz": 20.0, "wall.stiffness_N_m": 1e4}, duration=1.5
    )
    assert elapsed < HARD_LIMIT_S
    assert isinstance(out, SimulationDiverged), "a 20 Hz loop on a 1e4 N/m wall cannot settle"
    _check_diverged(out, "control rate")


@pytest.mark.parametrize("method", ["compiled", "reference"])
def test_huge_gains_diverge_clearly(method):
    """lambda = 1e6: diverges within milliseconds, says 'reduce the gains'."""
    if method == "compiled" and not pegasus.simulator.numba_available():
        pytest.skip("numba not installed")
    out, elapsed = _run({"controller.lambda": [1e6, 1e6, 1e6]}, duration=0.5, method=method)
    assert elapsed < HARD_LIMIT_S
    assert isinstance(out, SimulationDiverged)
    _check_diverged(out, "gains")


def test_wall_behind_the_base_is_force_unreachable():
    """x0 = -0.3 m: eq (9) has no solution; ForceUnreachable names the wall."""
    with pytest.raises(ForceUnreachable) as err:
        build(paper_scenario().replace(**{"wall.x0_m": -0.3}))
    assert "x0 = -0.3" in str(err.value)
    assert err.value.max_force is None or np.isfinite(err.value.max_force)


def test_wall_behind_the_base_message_gives_the_right_advice():
    with pytest.raises(ForceUnreachable) as err:
        build(paper_scenario().replace(**{"wall.x0_m": -0.3}))
    assert "lower the force" not in str(err.value)


def test_general_wall_behind_the_base():
    """A general plane behind the base: eq (9) refuses it by name; with q_d given, no contact."""
    behind = {"wall.point_m": [-0.3, 0.0, 0.0], "wall.normal": [1.0, 0.0, 0.0]}
    with pytest.raises(PegasusError, match="Wall.paper"):
        build(paper_scenario().replace(**behind))
    out, elapsed = _run({**behind, "reference.q_d_deg": [0.0, 53.0, 0.0]}, duration=0.3)
    assert elapsed < HARD_LIMIT_S
    assert not isinstance(out, SimulationDiverged)
    assert _finite(out) and out.events == [] and float(out.contact_force.max()) == 0.0


def _long_period_run(method: str, budget: float) -> float:
    """One 40000 s control period (rate 2.5e-5 Hz) with Dahl friction; returns elapsed [s].

    Long enough that no path finishes it inside the budget (the compiled path with the
    generated chain dynamics needs ~1.9 s and 1e7 right-hand sides for it).
    """
    robot = pegasus.load_pegasus()
    friction = pegasus.DahlFriction.uniform(3, sigma0=0.05, sigma1=10.0, coulomb=0.1)
    # warm up (numba loads its cached kernels on the first call, which counts as wall time)
    pegasus.simulate(
        robot,
        q0=[0.0, 1.2, 1.2],
        duration=0.01,
        friction=friction,
        options=pegasus.IntegratorOptions(method=method),
    )
    t0 = time.perf_counter()
    with pytest.raises(SimulationDiverged, match="wall-clock budget"):
        pegasus.simulate(
            robot,
            q0=[0.0, 1.2, 1.2],
            duration=40000.0,
            control_rate=2.5e-5,
            friction=friction,
            options=pegasus.IntegratorOptions(max_wall_time=budget, method=method),
        )
    return time.perf_counter() - t0


def test_wall_time_budget_reference_path():
    """The Python (reference) path stops at max_wall_time even inside one long period."""
    assert _long_period_run("reference", 0.2) < 0.2 + 2.0


def test_wall_time_budget_compiled_path():
    if not pegasus.simulator.numba_available():
        pytest.skip("numba not installed")
    assert _long_period_run("compiled", 0.2) < 0.2 + 2.0


def test_absurd_duration_is_a_parameter_error():
    with pytest.raises(ParameterError):
        pegasus.simulate(pegasus.load_pegasus(), q0=[0.0, 1.2, 1.2], duration=1e308)


def test_absurd_gamma_is_a_typed_error():
    from pegasus.control.hinf import hinf_synthesis, reduced_design_model

    robot = pegasus.load_pegasus()
    minv = np.linalg.inv(robot.mass_matrix([0.0, 0.93, 0.0]))
    plant = reduced_design_model([9.0, 16.0, 16.0], [7.0, 9.0, 9.0], minv, 100.0)
    with pytest.raises(PegasusError):
        hinf_synthesis(plant, 1e308)


def test_scenario_validation_guards_the_overflows():
    """The scenario layer turns both overflows above into a ScenarioError naming the key."""
    from pegasus.errors import ScenarioError

    with pytest.raises(ScenarioError, match="simulation.duration_s"):
        paper_scenario().replace(**{"simulation.duration_s": 1e308})
    with pytest.raises(ScenarioError, match="hinf.gamma"):
        paper_scenario().replace(**{"hinf.gamma": 1e308})
    with pytest.raises(ScenarioError, match="w0_seed"):
        paper_scenario().replace(**{"disturbances.w0_seed": -1})
