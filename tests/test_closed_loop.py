"""Acceptance on the paper's scenario (Table 2's w1, 10 s, 1 kHz): issue 3's targets.

Each run is the full 10 s paper experiment, so these are slow tests; runs are shared across
tests through a module-level cache.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from pegasus.scenario import paper_scenario, run_scenario

pytestmark = pytest.mark.slow

F_D = 25.0


@functools.cache
def _run(controller: str, mode: str, duration: float = 10.0):
    return run_scenario(paper_scenario(), controller=controller, mode=mode, duration=duration)


def test_output_feedback_smc_hinf_meets_the_targets():
    """Output feedback SMC + H-inf: final force within 1 % of 25 N, each joint within
    0.5 deg of q_d over the last second, no divergence, a single contact."""
    m = _run("smc-hinf", "output").metrics
    assert m["status"] == "ok"
    assert abs(m["final_force_N"] - F_D) <= 0.01 * F_D
    assert max(m["joint_error_rad"]) <= math.radians(0.5)
    assert m["rebounds"] == 0 and m["contacts"] == 1


def test_full_state_smc_hinf_meets_the_targets():
    """Full state (Theorem 1's premises): final force within 0.5 % of 25 N."""
    m = _run("smc-hinf", "full").metrics
    assert abs(m["final_force_N"] - F_D) <= 0.005 * F_D
    assert max(m["joint_error_rad"]) <= math.radians(0.5)
    assert m["rebounds"] == 0


@pytest.mark.parametrize("mode", ["full", "output"])
def test_hinf_term_reduces_steady_state_error(mode):
    """At rho = 100 (where the attenuator is active, E35) u_inf reduces the largest joint
    error over the last second by at least 20 % against u_inf = 0 (measured: full 0.102 ->
    0.031 deg, output 0.22 -> 0.17 deg on q3)."""
    with_hinf = max(_run("smc-hinf", mode).metrics["joint_error_rad"])
    without = max(_run("smc", mode).metrics["joint_error_rad"])
    assert with_hinf < 0.8 * without


@pytest.mark.parametrize("controller", ["computed-torque", "pd"])
def test_baselines_run_and_report_rebounds(controller):
    """The baselines run behind the same interface; their metrics are finite and recorded."""
    run = _run(controller, "output", 3.0)
    m = run.metrics
    assert m["status"] == "ok" and m["contacts"] >= 1
    assert np.isfinite(m["final_force_N"]) and m["rebounds"] >= 0
    assert run.result.metadata["controller"] == controller


def test_result_records_the_scenario_and_set_point():
    """The result's metadata holds the scenario TOML, q_d and F_d for plots and provenance."""
    r = _run("smc-hinf", "output").result
    assert "[controller]" in r.metadata["scenario_toml"]
    assert r.metadata["force_ref_N"] == F_D and len(r.metadata["q_d"]) == 3
    assert r.telemetry["s"].shape == (10001, 3) and r.telemetry["u_inf"].shape == (10001, 3)
