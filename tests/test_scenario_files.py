"""Scenario files for one's own robot: paths, per-joint defaults, every problem at once."""

from __future__ import annotations

import numpy as np
import pytest
from test_readme import MY_ARM

from pegasus.errors import ScenarioError, ScenarioProblems
from pegasus.scenario import Scenario, build, paper_scenario
from pegasus.scenario_tools import did_you_mean, parse_overrides

ARM_SCENARIO = """
name = "my-arm"
[simulation]
duration_s = 0.2
[robot]
model = "urdf"
urdf = "robots/my_arm.urdf"
tip_frame = "tool"
[wall]
point_m = [0.0, 0.0, 0.65]    # a floor 37 mm below the neutral tool (z = 0.687 m)
normal = [0.0, 0.0, 1.0]
stiffness_N_m = 5000.0
[reference]
force_N = 10.0
"""


@pytest.fixture()
def arm_scenario(tmp_path):
    """A scenario in tmp/scen/ whose URDF is tmp/scen/robots/my_arm.urdf (a relative path)."""
    d = tmp_path / "scen"
    (d / "robots").mkdir(parents=True)
    (d / "robots" / "my_arm.urdf").write_text(MY_ARM)
    path = d / "arm.toml"
    path.write_text(ARM_SCENARIO)
    return path


def test_urdf_path_resolves_against_the_scenario_file(arm_scenario, tmp_path, monkeypatch):
    """Loaded from another working directory, the relative URDF path still finds the file."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    sc = Scenario.from_toml(arm_scenario)
    assert sc.robot.urdf == str((arm_scenario.parent / "robots" / "my_arm.urdf").resolve())
    setup = build(sc)
    assert setup.robot.n == 2


def test_per_joint_lists_default_to_the_joint_count(arm_scenario):
    """A 2-joint arm with no gains, friction or disturbances given: every list has 2 entries.

    Defaults follow Table 2's pattern, the first joint's value then the last one's
    (lambda 40, 30; phases 0, 90 deg), and the initial posture is the robot's neutral one.
    """
    setup = build(Scenario.from_toml(arm_scenario))
    gains = setup.controller.gains
    np.testing.assert_array_equal(gains.lambda_, [40.0, 30.0])
    np.testing.assert_array_equal(gains.mu, [7.0, 9.0])
    np.testing.assert_array_equal(gains.nu, [9.0, 16.0])
    np.testing.assert_array_equal(setup.friction.sigma0, [0.05, 0.02])
    np.testing.assert_allclose(setup.torque_disturbance.phase, np.radians([0.0, 90.0]))
    np.testing.assert_array_equal(setup.q0, setup.robot.neutral())


def test_the_pegasus_keeps_its_table2_lists():
    """The paper's scenario is unchanged: Table 2's three-entry gains."""
    setup = build(paper_scenario())
    np.testing.assert_array_equal(setup.controller.gains.lambda_, [40.0, 30.0, 30.0])
    np.testing.assert_allclose(setup.q0, np.radians([22.5, 45.0, 45.0]))


def test_every_length_problem_is_reported_at_once(arm_scenario):
    """Three per-joint lists of the wrong length: one ScenarioProblems naming all three."""
    sc = Scenario.from_toml(arm_scenario).replace(
        **{"controller.mu": [1.0, 2.0, 3.0, 4.0], "friction.sigma0": [1.0, 2.0, 3.0],
           "disturbances.w1_phase_deg": [0.0, 1.0, 2.0, 3.0, 4.0]}
    )
    with pytest.raises(ScenarioProblems) as err:
        build(sc)
    text = str(err.value)
    assert len(err.value.problems) == 3
    for key in ("controller.mu", "friction.sigma0", "disturbances.w1_phase_deg"):
        assert key in text
    assert "the robot has 2 joints" in text


def test_every_key_problem_is_reported_at_once_with_suggestions():
    """Misspelt section and key, bad choice, bad range: four problems in one error."""
    text = """
    [simulaton]
    duration_s = 1.0
    [controller]
    knd = "smc"
    mode = "ful"
    [wall]
    stiffness_N_m = -5.0
    """
    with pytest.raises(ScenarioProblems) as err:
        Scenario.from_toml_text(text)
    msg = str(err.value)
    assert len(err.value.problems) == 4
    assert "'simulaton' (did you mean 'simulation'?)" in msg
    assert "'knd' (did you mean 'kind'?)" in msg
    assert "'ful' is not valid (did you mean 'full'?)" in msg
    assert "wall.stiffness_N_m must be a finite number > 0" in msg


def test_one_problem_is_a_plain_scenario_error():
    """A single problem keeps the one-message ScenarioError (not the list type)."""
    with pytest.raises(ScenarioError) as err:
        Scenario.from_toml_text("[controller]\nkind = 'pid'\n")
    assert not isinstance(err.value, ScenarioProblems)
    assert "choose one of smc-hinf, smc, computed-torque, pd" in str(err.value)


def test_did_you_mean_and_overrides():
    """difflib suggestions; --set values read as TOML, else strings; bad items refused."""
    assert did_you_mean("smx", ["smc", "pd"]) == " (did you mean 'smc'?)"
    assert did_you_mean("zzz", ["smc", "pd"]) == ""
    got = parse_overrides(["controller.mu=[7, 9, 9]", "robot.model=ur5", "x.y=1e-7",
                           "a.b=true", 'n.d="two words"'])
    assert got == {"controller.mu": [7, 9, 9], "robot.model": "ur5", "x.y": 1e-7,
                   "a.b": True, "n.d": "two words"}
    with pytest.raises(ScenarioError, match="KEY=VALUE"):
        parse_overrides(["no-equals-sign"])
