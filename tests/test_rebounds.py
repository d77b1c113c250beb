"""The rebound benchmark (`pegasus rebounds`), the observer's initial state and the switching.

Every count here is deterministic (the simulator is bit-reproducible), so the claims of the
README's rebound table are checked as exact zero / non-zero patterns on a small grid.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

import pegasus
from pegasus.cli import main
from pegasus.disturbances import Sinusoid
from pegasus.dynamics import Wall
from pegasus.errors import ParameterError, ScenarioError
from pegasus.scenario import load_scenario, paper_scenario
from pegasus.simulator import IntegratorOptions, simulate
from pegasus.study.rebounds import ReboundGrid, approach_state, run_rebounds, summary_rows
from pegasus.study.sweep import evaluate

EVENT_RTOL = 1e-6  # event location of the hybrid integrator (test_simulator's bound)


def test_rebound_count_of_a_pushed_slider_on_a_lossless_spring(slider_urdf):
    """A 2 kg slider pushed by F = 1 N from rest 10 mm before a k = 500 N/m spring.

    No friction, no damping: energy is conserved, so every contact returns the impact speed
    v = sqrt(2 F d / m) = 0.1 m/s, and the motion is periodic. Free flight to the wall takes
    sqrt(2 d m / F) = 0.2 s; a contact lasts (pi + 2 asin(F / (k A))) / w with
    w = sqrt(k / m), A = sqrt((F/k)^2 + (v/w)^2); the flight out and back 2 v m / F = 0.4 s.
    In 2 s: onsets at 0.2, 0.8375, 1.475 s, releases 0.2375 s after each: 3 contacts and
    3 rebounds (the next onset, 2.11 s, is after the end).
    """
    robot = pegasus.RobotModel.from_urdf(slider_urdf, "tip")
    m, k, F, d = 2.0, 500.0, 1.0, 0.01
    wall = Wall(point=(0.1 + d, 0, 0), normal=(-1, 0, 0), stiffness=k)
    push = Sinusoid([0.0], offset=[F])
    res = simulate(robot, q0=[0.0], duration=2.0, wall=wall, torque_disturbance=push,
                   options=IntegratorOptions(rtol=1e-10, atol=1e-12))
    v = math.sqrt(2 * F * d / m)
    w = math.sqrt(k / m)
    amp = math.hypot(F / k, v / w)
    t_contact = (math.pi + 2 * math.asin(F / (k * amp))) / w
    period = t_contact + 2 * v * m / F
    t1 = math.sqrt(2 * d * m / F)
    onsets = [e.time for e in res.events if e.kind == "onset"]
    releases = [e.time for e in res.events if e.kind == "release"]
    np.testing.assert_allclose(onsets, [t1 + j * period for j in range(3)], rtol=EVENT_RTOL)
    np.testing.assert_allclose(releases, [t1 + t_contact + j * period for j in range(3)],
                               rtol=EVENT_RTOL)
    assert res.metrics["contacts"] == 3 and res.metrics["rebounds"] == 3
    assert res.metrics["impact_velocity_m_s"] == pytest.approx(v, rel=EVENT_RTOL)


STIFF = {"wall.stiffness_N_m": 3e4}
OLD_SIGN = {"controller.switching": "sign", "controller.boundary_layer": [0.0]}


def test_xi0_measured_kicks_the_arm_into_the_wall_zero_does_not():
    """Notes E40: sign switching, k = 3e4 N/m, Table 2's start, 1 kHz, 1.5 s, output mode.

    xi2(0) = y(0) gives u_inf(0) = Ck [y(0); 0], a kick that drives the tip into the wall at
    0.26 m/s: 3 rebounds. From xi(0) = 0 the impact is at 0.045 m/s and nothing rebounds.
    """
    base = paper_scenario().replace(**STIFF, **OLD_SIGN)
    meas = evaluate(base.replace(**{"hinf.xi0": "measured"}), duration=1.5)
    zero = evaluate(base.replace(**{"hinf.xi0": "zero"}), duration=1.5)
    assert meas["rebounds"] == 3
    assert zero["rebounds"] == 0
    assert meas["impact_velocity_m_s"] > 4 * zero["impact_velocity_m_s"]
    assert meas["peak_force_N"] > 1.5 * zero["peak_force_N"]


def test_paper_defaults_are_zero_xi0_and_a_half_rad_s_boundary_layer():
    """The shipped paper scenario's open choices, and paper-sign keeps the printed ones."""
    sc = paper_scenario()
    assert (sc.hinf.xi0, sc.controller.switching, sc.controller.boundary_layer) == (
        "zero", "boundary-layer", (0.1, 0.2, 0.5))
    old = load_scenario("paper-sign")
    assert (old.hinf.xi0, old.controller.switching) == ("measured", "sign")
    assert old.replace(**{"hinf.xi0": "zero", **{"controller.switching": "boundary-layer",
                                                  "controller.boundary_layer": [0.1, 0.2, 0.5]},
                          "name": "paper", "description": sc.description}) == sc


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"hinf.xi0": "y0"}, "hinf.xi0 = 'y0' is not valid; choose one of zero, measured"),
        ({"controller.boundary_layer": [-0.1]}, "boundary_layer must be >= 0"),
        ({"controller.boundary_layer": [0.0]}, "needs controller.boundary_layer > 0"),
    ],
)
def test_bad_xi0_and_boundary_layer_are_scenario_errors(changes, match):
    with pytest.raises(ScenarioError, match=match):
        paper_scenario().replace(**changes)


def test_bad_grid_and_cli_input(tmp_path, capsys):
    with pytest.raises(ParameterError, match="valid: smc-hinf, smc, computed-torque, pd"):
        ReboundGrid(controllers=("lqr",))
    with pytest.raises(ParameterError, match="valid: start, rest, speed"):
        ReboundGrid(approaches=("fast",))
    with pytest.raises(ParameterError, match="stiffness_N_m"):
        ReboundGrid(stiffness_N_m=(-1.0,))
    assert main(["rebounds", "--out", str(tmp_path), "--rates", "1k"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--rates must be comma-separated numbers" in err


def test_approach_states_rest_and_speed_are_where_they_say():
    """rest: tip at rest 2 mm before the wall; speed: 5 mm before, at 0.1 m/s toward it."""
    sc = paper_scenario()
    grid = ReboundGrid()
    setup = pegasus.scenario.build(sc, controller="pd")
    robot, wall = setup.robot, setup.wall
    for name, gap, speed in (("rest", 0.002, 0.0), ("speed", 0.005, 0.1)):
        q_deg, v_deg = approach_state(sc, name, grid)
        q, v = np.radians(q_deg), np.radians(v_deg)
        assert wall.gap(robot.tip_position(q)) == pytest.approx(gap, abs=1e-12)
        tip_v = robot.tip_jacobian(q) @ v
        np.testing.assert_allclose(tip_v, -speed * wall.n, atol=1e-12)
    q_deg, v_deg = approach_state(sc, "start", grid)
    np.testing.assert_allclose(q_deg, sc.initial.q_deg)


# The README's rebound table (pegasus rebounds, default grid), re-derived on a small grid:
# k in {1e3, 5e4} N/m x {start, rest} x {250, 1000} Hz, output mode, 1.5 s.
SMALL = ReboundGrid(controllers=("smc-hinf", "smc", "computed-torque", "pd"), modes=("output",),
                    stiffness_N_m=(1e3, 5e4), approaches=("start", "rest"),
                    control_rates_hz=(250.0, 1000.0))


@pytest.mark.slow
def test_readme_rebound_table_rows_on_a_small_grid(tmp_path):
    """Defaults: smc-hinf, smc and computed torque never rebound, PD does (5e4 N/m).

    With the old choices (paper-sign: sign held per sample, xi2(0) = y(0)) both sliding
    laws rebound on the stiff wall, the H-infinity law also from Table 2's start, and
    computed torque still does not; on the 1e3 N/m wall nothing rebounds from Table 2's start.
    """
    new = run_rebounds(paper_scenario(), tmp_path / "new", SMALL, workers=1, figure=True,
                       progress=False)
    old = run_rebounds(load_scenario("paper-sign"), tmp_path / "old", SMALL, workers=1,
                       figure=False, progress=False)
    assert new.failed == old.failed == 0 and len(new.rows) == SMALL.runs == 32

    def reb(res, kind, approach=None, k=None):
        return [int(r["rebounds"]) for r in res.rows if r["controller.kind"] == kind
                and (approach is None or r["approach"] == approach)
                and (k is None or float(r["wall.stiffness_N_m"]) == k)]

    by = {s["controller"]: s for s in summary_rows(new.rows)}
    for kind in ("smc-hinf", "smc", "computed-torque"):
        assert by[kind]["rebounds_total"] == 0, kind
    assert sum(reb(new, "pd", k=5e4)) > 0 and sum(reb(new, "pd", k=1e3)) == 0
    assert sum(reb(old, "smc-hinf", "start", 5e4)) > 0
    assert sum(reb(old, "smc-hinf", "rest", 5e4)) > 0 and sum(reb(old, "smc", "rest", 5e4)) > 0
    assert sum(reb(old, "smc", "start")) == 0
    assert sum(reb(old, "computed-torque")) == 0
    assert sum(reb(old, "smc-hinf", "start", 1e3)) == 0
    # the joined table has every run once, with its approach
    with (tmp_path / "new" / "rebounds.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 32 and {r["approach"] for r in table} == {"start", "rest"}
    # the figure: a PNG with one row of small heatmaps per controller
    png = (tmp_path / "new" / "rebounds.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_switching_evidence_names_the_cause_of_the_sign_rebounds():
    """Rest 2 mm before a 3e4 N/m wall, 250 Hz, output mode, smc: with the sign held per
    sample the impact is slow (< 0.1 m/s) yet it rebounds; its switching term swings by its
    full amplitude on ~half the samples (a limit cycle at half the sample rate) and |s|
    exceeds the predicted band. The boundary layer swings by < 5 % and does not rebound."""
    from pegasus.scenario import run_scenario
    from pegasus.study.rebounds import switching_evidence

    q_rest = approach_state(paper_scenario(), "rest", ReboundGrid())[0]
    case = {"wall.stiffness_N_m": 3e4, "simulation.control_rate_hz": 250.0,
            "initial.q_deg": q_rest}
    sign = switching_evidence(run_scenario(load_scenario("paper-sign").replace(**case),
                                           controller="smc", duration=1.5))
    layer = switching_evidence(run_scenario(paper_scenario().replace(**case), controller="smc",
                                            duration=1.5))
    assert sign["rebounds"] > 0 and sign["impact_velocity_m_s"] < 0.1
    assert min(sign["switch_swing"][1:]) > 0.4
    assert sign["s_max_rad_s"][2] > sign["band_rad_s"][2]
    assert layer["rebounds"] == 0 and max(layer["switch_swing"]) < 0.05
    assert layer["penetration_at_F_d_mm"] == pytest.approx(25.0 / 3e4 * 1e3)
    with pytest.raises(ParameterError, match="smc or smc-hinf"):
        switching_evidence(run_scenario(paper_scenario(), controller="pd", duration=0.05))
