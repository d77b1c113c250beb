"""The paper's own tuning rule for fewer rebounds, tested (docs/rebound-study.md, notes E23).

Prediction: with true states, an exact model (the feed-forward cancels the wall) and s = 0
from the start (E17), each joint follows the sliding dynamics (18) x'' + mu x' + nu x = 0
(u_inf = 0 for the law without H-infinity, w1 = 0). Started at rest, an overdamped pair
(mu^2 > 4 nu, Table 2: (9, 16), poles -2.44 and -6.56 1/s) gives a response
x0 (p2 e^{p1 t} - p1 e^{p2 t}) / (p2 - p1) that never changes sign: the tip goes to the
contact posture without overshoot, so it meets the wall once and never leaves it, whatever
the wall's stiffness. An underdamped pair overshoots q_d into the wall and swings back by
r^2 x0, r = exp(-pi zeta / sqrt(1 - zeta^2)); it leaves the wall again when r^2 x0 exceeds
the compression F_d / k that holds it there. Sampled-data switching breaks the first
prediction: sgn(s) held per sample is a limit cycle in s, not s = 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pegasus.scenario import paper_scenario, run_scenario
from pegasus.study.rebounds import ReboundGrid, approach_state

REST_Q = approach_state(paper_scenario(), "rest", ReboundGrid())[0]  # 2 mm before the wall


def _ideal(k: float, rate: float, switching: str = "sign", **gains: list[float]):
    """Full state, pure spring, no disturbance, smc, from rest 2 mm before the wall."""
    changes = {
        "controller.mode": "full",
        "controller.switching": switching,
        "controller.boundary_layer": [0.5 if switching == "boundary-layer" else 0.0],
        "wall.stiffness_N_m": k,
        "wall.damping_N_s_m": 0.0,
        "disturbances.w1_amplitude_N_m": [0.0],
        "simulation.control_rate_hz": rate,
        "initial.q_deg": REST_Q,
    }
    changes.update({f"controller.{g}": v for g, v in gains.items()})
    return run_scenario(paper_scenario().replace(**changes), controller="smc", duration=1.5)


@pytest.mark.parametrize("k", [1e3, 5e4])
def test_overdamped_sliding_dynamics_do_not_rebound_in_full_state(k):
    """Table 2's gains at 10 kHz (near continuous time): one contact, no rebound, and the
    shoulder error follows the overdamped response without changing sign (to 2e-4 rad, the
    quasi-sliding deviation of the sign sampled at 1e-4 s: O(Ts), test_sliding_mode)."""
    run = _ideal(k, 1e4)
    res = run.result
    assert run.metrics["contacts"] == 1 and run.metrics["rebounds"] == 0
    x = res.q[:, 1] - run.setup.q_d[1]
    mu, nu = 9.0, 16.0
    p1, p2 = (-mu + math.sqrt(mu * mu - 4 * nu)) / 2, (-mu - math.sqrt(mu * mu - 4 * nu)) / 2
    x0 = x[0]
    pred = x0 * (p2 * np.exp(p1 * res.t) - p1 * np.exp(p2 * res.t)) / (p2 - p1)
    assert np.abs(x - pred).max() < 2e-4
    assert np.all(np.sign(x0) * x > -2e-4)  # no overshoot of q_d (into the wall)


def test_underdamped_sliding_dynamics_rebound_where_the_overshoot_exceeds_the_compression():
    """mu = 2, nu = 100 (zeta = 0.1, r^2 = 0.53): from 2 mm before the wall the swing back
    is ~0.53 (2 mm + F_d/k). On k = 5e4 (F_d/k = 0.5 mm) that is 1.3 mm > 0.5 mm: it leaves
    the wall; on k = 1e3 (25 mm) it is 14 mm < 25 mm: it stays."""
    under = {"mu": [2.0], "nu": [100.0]}
    zeta = 2.0 / (2 * math.sqrt(100.0))
    r2 = math.exp(-2 * math.pi * zeta / math.sqrt(1 - zeta * zeta))
    assert r2 == pytest.approx(0.53, abs=0.01)
    stiff = _ideal(5e4, 1e4, **under)
    soft = _ideal(1e3, 1e4, **under)
    assert r2 * (2.0 + 0.5) > 0.5 and stiff.metrics["rebounds"] >= 1
    assert r2 * (2.0 + 25.0) < 25.0 and soft.metrics["rebounds"] == 0
    assert soft.metrics["contacts"] == 1


def test_sampled_sign_breaks_the_prediction_a_boundary_layer_restores_it():
    """Same ideal loop at 250 Hz on k = 3e4 N/m: the sign held per sample rebounds (its
    limit cycle in s drives the tip off a 0.83 mm compression), sat(s / 0.5) does not."""
    sign = _ideal(3e4, 250.0)
    layer = _ideal(3e4, 250.0, switching="boundary-layer")
    assert sign.metrics["rebounds"] > 0
    assert layer.metrics["rebounds"] == 0 and layer.metrics["contacts"] == 1
