"""Scenario files: strict parsing, degrees at the edge, round trip, building."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pegasus.errors import ForceUnreachable, InitialContact, ScenarioError
from pegasus.scenario import Scenario, build, paper_scenario, paper_scenario_path


def test_paper_scenario_holds_tables_1_and_2():
    """The shipped file has Table 2's gains, initial posture and force, and the choices."""
    s = paper_scenario()
    assert s.controller.lambda_ == (40, 30, 30) and s.controller.mu == (7, 9, 9)
    assert s.controller.nu == (9, 16, 16) and s.controller.beta == (1, 1, 1)
    assert s.initial.q_deg == (22.5, 45.0, 45.0) and s.reference.force_N == 25.0
    assert s.wall.x0_m == 0.45 and s.wall.stiffness_N_m == 1000.0
    assert s.hinf.rho == 100.0 and s.controller.mode == "output"
    assert paper_scenario_path().name == "paper.toml"


def test_degrees_are_converted_at_the_edge():
    """initial.q_deg and the phases are degrees in the file, radians in the setup."""
    setup = build(paper_scenario(), controller="smc")
    np.testing.assert_allclose(setup.q0, [math.pi / 8, math.pi / 4, math.pi / 4], atol=1e-15)
    np.testing.assert_allclose(setup.torque_disturbance.phase, [0, math.pi / 2, math.pi / 2])
    assert math.degrees(setup.q_d[1]) == pytest.approx(53.178, abs=5e-4)


def test_round_trip_through_toml():
    """to_toml -> from_toml_text gives the same scenario."""
    s = paper_scenario()
    assert Scenario.from_toml_text(s.to_toml()) == s


def test_replace_by_dotted_path():
    """replace() takes file names and units and validates them."""
    s = paper_scenario().replace(**{"controller.lambda": [1, 2, 3], "wall.x0_m": 0.5})
    assert s.controller.lambda_ == (1.0, 2.0, 3.0) and s.wall.x0_m == 0.5
    with pytest.raises(ScenarioError, match="unknown key 'lamda'"):
        paper_scenario().replace(**{"controller.lamda": 1})


@pytest.mark.parametrize(
    "text, words",
    [
        ("[controler]\nkind = 'pd'", ["controler", "controller"]),
        ("[controller]\nkinds = 'pd'", ["kinds", "valid keys", "kind"]),
        ("[wall]\nstiffness_N_m = 'stiff'", ["stiffness_N_m", "number"]),
        ("[wall]\nstiffness_N_m = nan", ["stiffness_N_m", "finite"]),
        ("[wall]\nstiffness_N_m = -1.0", ["stiffness_N_m", "> 0"]),
        ("[simulation]\ncontrol_rate_hz = 0", ["control_rate_hz"]),
        ("[controller]\nkind = 'lqr'", ["controller.kind", "smc-hinf"]),
        ("[friction]\nenabled = 1", ["enabled", "true or false"]),
        ("[hinf]\ngamma_factor = 0.5", ["gamma_factor"]),
        ("wall = 3", ["[wall]", "table"]),
        ("[initial]\nq_deg = [1, 'a', 3]", ["q_deg", "number"]),
        ("x = [", ["TOML"]),
    ],
)
def test_bad_scenarios_name_the_key(text, words):
    """Unknown keys, wrong types, NaN, out-of-range values: ScenarioError naming the key."""
    with pytest.raises(ScenarioError) as info:
        Scenario.from_toml_text(text)
    for w in words:
        assert w in str(info.value)


def test_unreachable_force_and_initial_contact_are_reported():
    """Building a scenario with an unreachable force or an initial contact fails clearly."""
    with pytest.raises(ForceUnreachable, match="largest force"):
        build(paper_scenario().replace(**{"reference.force_N": 200.0}))
    with pytest.raises(InitialContact):
        build(paper_scenario().replace(**{"initial.q_deg": [22.5, 0.0, 45.0]}))


def test_joint_count_mismatch():
    """A per-joint list of the wrong length names the key."""
    with pytest.raises(ScenarioError, match="controller.mu"):
        build(paper_scenario().replace(**{"controller.mu": [1.0, 2.0]}))


def test_missing_file():
    """A missing scenario file is a ScenarioError."""
    with pytest.raises(ScenarioError, match="does not exist"):
        Scenario.from_toml("/no/such/scenario.toml")


@pytest.mark.slow
def test_controller_wall_model_errors_shift_the_force():
    """A controller that believes k is 10 % higher presses F_d / (1.1 k) deep: the real force
    is F_d / 1.1 = 22.7 N (within 0.5 N after 3 s); a wall believed 2 mm deeper adds
    k * 2 mm = 2 N."""
    from pegasus.scenario import run_scenario

    base = paper_scenario().replace(**{"controller.mode": "full"})
    stiff = base.replace(**{"controller.model_stiffness_scale": 1.1})
    deep = base.replace(**{"controller.model_wall_offset_m": 0.002})
    f_stiff = run_scenario(stiff, duration=3.0).metrics["final_force_N"]
    f_deep = run_scenario(deep, duration=3.0).metrics["final_force_N"]
    assert f_stiff == pytest.approx(25.0 / 1.1, abs=0.5)
    assert f_deep == pytest.approx(27.0, abs=0.5)
