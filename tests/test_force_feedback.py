"""Force feedback on the paper's law (an extension beyond the paper, docs/force-feedback.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import pegasus
from pegasus.cli import main
from pegasus.control.base import Controller
from pegasus.control.force_feedback import (
    cascade_poles,
    characteristic_polynomial,
    continuous_gain_limit,
    sampled_spectral_radius,
)
from pegasus.control.sliding_mode import (
    DEFAULT_FORCE_INTEGRAL_GAIN,
    SlidingModeController,
    SlidingModeGains,
)
from pegasus.errors import ParameterError, ScenarioError
from pegasus.scenario import build, paper_scenario, run_scenario
from pegasus.scenario.sections import ControllerSpec
from pegasus.simulation_options import IntegratorOptions

# Table 2's joints 2 and 3, the two that move the Pegasus' tip along the wall normal
MU, NU, LAM = 9.0, 16.0, 30.0
#: the cascade's stability limit g* [1/s] at 1 kHz, quoted in docs/force-feedback.md
SAMPLED_LIMIT_1KHZ = 27.85
#: k_true / k_model of the robustness grid's worst case (k x0.5: the wall twice as stiff)
WORST_STIFFNESS_RATIO = 2.0

# On the 1e3 N/m wall the force loop leaves only the w1 ripple: k times the tip's 1 rad/s
# position ripple, measured at 0.02-0.03 N in the last-second mean for every wall error
# (docs/force-feedback.md, the table); 0.1 N (0.4 % of F_d) is four times that and a
# quarter of the 1 % target, and ten times below the smallest error without the loop
# (0.94 N, offset -1 mm).
SOFT_WALL_FORCE_ATOL = 0.1

WALL_ERRORS = [
    ("exact", 0.0, 1.0), ("offset -5 mm", -5e-3, 1.0), ("offset -1 mm", -1e-3, 1.0),
    ("offset +1 mm", 1e-3, 1.0), ("offset +5 mm", 5e-3, 1.0), ("k x0.5", 0.0, 0.5),
    ("k x2", 0.0, 2.0),
]


def _fi(**changes: object) -> pegasus.Scenario:
    return paper_scenario().replace(**{"controller.force_feedback": "integral", **changes})


def test_routh_limit_is_where_the_cascade_poles_cross_the_imaginary_axis() -> None:
    """g* of the closed form is the gain at which the largest real part of the poles is 0."""
    g_star = continuous_gain_limit(MU, NU, LAM)
    crossing = brentq(lambda g: max(cascade_poles(MU, NU, LAM, g).real), 1.0, 200.0,
                      xtol=1e-12)
    assert g_star == pytest.approx(crossing, rel=1e-9)
    assert g_star == pytest.approx(28.886, abs=1e-3)
    # the polynomial is the loop's: at g = 0 the inner poles, -lambda and the sliding pair
    inner = np.sort(cascade_poles(MU, NU, LAM, 0.0).real)
    np.testing.assert_allclose(inner, [-LAM, -6.5616, -2.4384, 0.0], atol=1e-4)
    assert characteristic_polynomial(MU, NU, LAM, 1.0)[-1] == pytest.approx(LAM * NU)


def test_default_gain_has_the_stated_margin_at_the_control_rate() -> None:
    """k_I = 10 1/s: stable at 1 kHz with margin g*/g >= 1.39 at the worst k_true / k_model."""
    g_worst = DEFAULT_FORCE_INTEGRAL_GAIN * WORST_STIFFNESS_RATIO
    limit = brentq(lambda g: sampled_spectral_radius(MU, NU, LAM, g, 1e-3) - 1.0, 1.0, 100.0)
    assert limit == pytest.approx(SAMPLED_LIMIT_1KHZ, abs=0.01)
    assert limit / g_worst >= 1.39
    assert sampled_spectral_radius(MU, NU, LAM, g_worst, 1e-3) < 1.0
    # the sampled limit tends to the continuous one as Ts -> 0, and is lower at 250 Hz
    assert brentq(lambda g: sampled_spectral_radius(MU, NU, LAM, g, 1e-5) - 1.0, 1.0,
                  100.0) == pytest.approx(continuous_gain_limit(MU, NU, LAM), rel=2e-3)
    assert brentq(lambda g: sampled_spectral_radius(MU, NU, LAM, g, 4e-3) - 1.0, 1.0,
                  100.0) < limit


def test_above_the_limit_the_cascade_oscillates() -> None:
    """Above g* the linear cascade has a growing oscillation (complex poles, Re > 0)."""
    g = 1.3 * continuous_gain_limit(MU, NU, LAM)
    poles = cascade_poles(MU, NU, LAM, g)
    bad = poles[poles.real > 0]
    assert len(bad) == 2 and np.all(np.abs(bad.imag) > 10.0)  # about 3 Hz
    assert sampled_spectral_radius(MU, NU, LAM, g, 1e-3) > 1.0


@pytest.mark.slow
def test_integral_loop_ends_at_F_d_under_every_wall_error_of_the_table() -> None:
    """1e3 N/m, 10 s, each wall error of the robustness table: F_d to 0.1 N, no rebound.

    Without the loop the same runs end 0.94-52 N off (docs/rebound-study.md). The set
    point's shift delta is recorded, and it is what the wall error asks: minus the plane
    offset, or F_d / k - F_d / k_model for a wrong stiffness, to the 10 % that the
    linearised direction J(q_d)^+ n leaves over a 5-25 mm move.
    """
    for name, off, scale in WALL_ERRORS:
        run = run_scenario(_fi(**{"controller.model_wall_offset_m": off,
                                  "controller.model_stiffness_scale": scale}))
        m = run.metrics
        assert abs(m["force_error_N"]) <= SOFT_WALL_FORCE_ATOL, name
        assert m["rebounds"] == 0, name
        tele = run.result.telemetry
        delta = tele["force_offset_m"]
        assert delta.shape == (len(tele["t"]), 1)
        expected = -off + 25.0 / 1e3 - 25.0 / (1e3 * scale)
        if expected != 0.0:
            assert delta[-1, 0] == pytest.approx(expected, rel=0.1), name
        # the recorded force error is F_d - F at the samples
        F = run.result.contact_force[run.result.is_sample]
        np.testing.assert_allclose(tele["force_error_N"][-10:, 0], 25.0 - F[-10:], atol=1e-9)


@pytest.mark.slow
def test_torque_called_from_python_is_the_compiled_loop() -> None:
    """SlidingModeController.torque runs the same compiled law: the same run to rounding."""
    s = build(_fi(**{"controller.model_wall_offset_m": 1e-3}))
    kw = dict(q0=s.q0, duration=1.0, wall=s.wall, friction=s.friction,
              torque_disturbance=s.torque_disturbance, force_sensor=s.force_sensor)
    a = pegasus.simulate(s.robot, controller=s.controller, **kw)
    s2 = build(_fi(**{"controller.model_wall_offset_m": 1e-3}))
    b = pegasus.simulate(s2.robot, controller=s2.controller,
                         options=IntegratorOptions(compiled_controller=False), **kw)
    np.testing.assert_allclose(a.contact_force, b.contact_force, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.telemetry["force_offset_m"], b.telemetry["force_offset_m"],
                               rtol=0, atol=1e-12)
    assert s.controller.force_offset == pytest.approx(s2.controller.force_offset, abs=1e-12)


def test_integral_loop_without_a_force_sensor_is_refused() -> None:
    """No sensor, no loop: a scenario without [force_sensor] is a ScenarioError naming it, and
    `simulate` without ``force_sensor`` a ForceSensorRequired (it would read zeros and press
    into the wall without bound)."""
    import dataclasses

    from pegasus.errors import ForceSensorRequired

    with pytest.raises(ScenarioError, match=r"force_feedback = 'integral'.*\[force_sensor\]"):
        build(dataclasses.replace(_fi(), force_sensor=None))
    s = build(_fi())
    with pytest.raises(ForceSensorRequired, match="force_sensor=ForceSensorSpec"):
        pegasus.simulate(s.robot, controller=s.controller, q0=s.q0, duration=0.01,
                         wall=s.wall)


def test_reads_force_is_declared() -> None:
    """reads_force: False on the base class and for the paper's law, True with the loop."""
    assert Controller.reads_force is False
    assert build(paper_scenario()).controller.reads_force is False
    assert build(_fi()).controller.reads_force is True


def test_the_bundled_scenarios_keep_the_paper_law() -> None:
    """Default "none" in every bundled scenario; the scenario default gain is the library's."""
    from pegasus.scenario import load_scenario

    for name in ("paper", "paper-sign", "ur5", "panda"):
        assert load_scenario(name).controller.force_feedback == "none"
    assert ControllerSpec().force_integral_gain == DEFAULT_FORCE_INTEGRAL_GAIN


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"controller.force_feedback": "proportional"}, "controller.force_feedback"),
        ({"controller.force_integral_gain": -1.0}, "controller.force_integral_gain"),
        ({"controller.force_feedback": "integral", "controller.force_integral_gain": 0.0},
         "force_integral_gain > 0"),
        ({"controller.force_contact_threshold_N": 0.0}, "force_contact_threshold_N"),
        ({"controller.force_feedforward": "ideal"}, "controller.force_feedforward"),
        ({"controller.force_feedback": "integral", "controller.kind": "pd"},
         "is for the paper's law"),
    ],
)
def test_bad_scenario_values_are_scenario_errors(changes, match) -> None:
    """Each bad force-feedback key is a ScenarioError naming it."""
    with pytest.raises(ScenarioError, match=match):
        paper_scenario().replace(**changes)


def test_bad_keyword_arguments_are_parameter_errors() -> None:
    """Negative gain, unknown mode, no wall model, no F_d: ParameterError naming the fix."""
    s = build(paper_scenario())
    args = (s.robot, s.q_d, SlidingModeGains.table2())
    with pytest.raises(ParameterError, match="force_integral_gain"):
        SlidingModeController(*args, wall=s.wall, force_feedback="integral",
                              force_integral_gain=-2.0, force_ref=25.0)
    with pytest.raises(ParameterError, match="'none'"):
        SlidingModeController(*args, wall=s.wall, force_feedback="pi")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="wall model"):
        SlidingModeController(*args, force_feedback="integral", force_ref=25.0)
    with pytest.raises(ParameterError, match="force_ref"):
        SlidingModeController(*args, wall=s.wall, force_feedback="integral")
    with pytest.raises(ParameterError, match="force_contact_threshold"):
        SlidingModeController(*args, wall=s.wall, force_contact_threshold=math.nan)


def test_python_only_variant_refuses_force_feedback() -> None:
    """The printed eq-7 feed-forward runs in Python only: with force feedback, an error."""
    s = build(paper_scenario())
    ctrl = SlidingModeController(s.robot, s.q_d, SlidingModeGains.table2(), wall=s.wall,
                                 contact_feedforward="printed", force_feedback="integral",
                                 force_ref=25.0)
    with pytest.raises(ParameterError, match="only in the compiled law"):
        pegasus.simulate(s.robot, q0=s.q0, duration=0.01, wall=s.wall, controller=ctrl,
                         force_sensor=s.force_sensor)


def test_cli_bad_value_is_one_line_exit_2(capsys) -> None:
    """`--set controller.force_feedback=...` with a bad value: one stderr line, exit 2."""
    assert main(["simulate", "--set", "controller.force_feedback=pid"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "controller.force_feedback" in err
