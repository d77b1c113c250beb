"""Gain tuning: spec validation, the objective, and a tiny seeded search."""

from __future__ import annotations

import pytest

from pegasus.study.sweep import SpecError
from pegasus.study.tune import TuneSpec, objective, tune


def _spec(tune_: dict | None = None, **tables) -> TuneSpec:
    return TuneSpec.from_dict({"tune": {"duration_s": 0.2, **(tune_ or {})}, **tables})


@pytest.mark.parametrize(
    ("tune_", "tables", "match"),
    [
        ({"budget": 4}, {}, "budget must be an integer >= 5"),
        ({}, {"bounds": {"mu": [0.0, 5.0]}}, "mu low must be > 0"),
        ({}, {"bounds": {"nu": [5.0, 5.0]}}, "empty range"),
        ({}, {"bounds": {"beta": [0.0, 0.1]}}, "reaching condition"),
        ({}, {"bounds": {"gamma": [1.0, 2.0]}}, "unknown key"),
        ({"controller": "pd"}, {}, "smc-hinf or smc"),
        ({"beta_margin": 1.0}, {}, "beta_margin"),
        ({}, {"overrides": {"wall.stiff": 1.0}}, "unknown scenario field"),
    ],
)
def test_validation(tune_, tables, match):
    with pytest.raises(SpecError, match=match):
        _spec(tune_, **tables)


def test_beta_lower_bound_is_the_reaching_condition():
    spec = _spec({"shared": False, "beta_margin": 1.5}, bounds={"beta": [0.0, 2.0]})
    b = spec.variable_bounds()
    assert len(b) == 12  # 4 gains x 3 joints
    assert [lo for lo, _ in b[9:]] == pytest.approx([0.15, 0.15, 0.15])  # 1.5 N_i, N_i = 0.1


def test_objective_is_rebounds_first():
    base = {"force_ref_N": 25.0, "peak_force_N": 25.0, "settling_time_s": 0.5, "rebounds": 0,
            "force_error_N": 0.0}
    one = objective(base | {"rebounds": 1}, 1.0)
    worst_no_rebound = objective(base | {"peak_force_N": 2500.0, "settling_time_s": None}, 1.0)
    assert one > worst_no_rebound > objective(base, 1.0)
    assert objective(None, 1.0) > one


@pytest.mark.slow
def test_tiny_budget_returns_gains_inside_the_constraints():
    spec = _spec({"budget": 5, "seed": 2, "duration_s": 0.15})
    res = tune(spec, workers=1)
    assert res.evaluations <= 5
    c = res.constraints
    assert c["ok"] and c["sliding_poles_hurwitz"] and c["reaching_beta_gt_N"]
    assert c["gamma_feasible"] and c["lyapunov_min_eig"] > 0
    bounds = spec.variable_bounds()
    for (lo, hi), g in zip(bounds, ("lambda", "mu", "nu", "beta"), strict=True):
        assert all(lo <= x <= hi for x in res.gains[g])
    assert res.objective <= max(h["J"] for h in res.history)
    assert res.baseline_gains["lambda"] == [40.0, 30.0, 30.0]  # Table 2
    # the best baseline controller under the same condition, by the same objective
    bb = res.best_baseline
    assert set(bb["all"]) == {"computed-torque", "pd"}
    assert bb["objective"] == min(bb["all"].values())
    assert bb["all"][bb["controller"]] == bb["objective"]
    assert "rebounds" in bb["metrics"]
    assert res.as_dict()["best_baseline"] == bb
    again = tune(spec, workers=1)
    assert again.gains == res.gains  # seeded
