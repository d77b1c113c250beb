"""The wrong-wall-model study (`pegasus robustness`, pegasus.study.robustness)."""

from __future__ import annotations

import csv

import pytest

from pegasus.cli import main
from pegasus.errors import ParameterError, StudyError
from pegasus.scenario import CONTROLLERS, paper_scenario, run_scenario
from pegasus.study.robustness import (
    RobustnessGrid,
    case_label,
    run_robustness,
    summary_markdown,
    within_target,
)

# On the paper's 1e3 N/m wall the law holds q within 0.04 deg of q_d (README, "Results"),
# about 0.3 mm at the tip, so its force is the model's contact posture pressed into the
# true wall: F_d + k dx0 for a plane offset dx0, within k x 0.3 mm = 0.3 N; 0.5 N allows the
# w1 ripple of the last-second mean.
OFFSET_FORCE_ATOL = 0.5


def test_default_grid_is_the_issue_table_over_every_controller() -> None:
    """-5, -1, +1, +5 mm and x0.5, x2 on 1e3 and 1e4 N/m, every controller, output mode."""
    g = RobustnessGrid()
    assert g.controllers == CONTROLLERS and g.modes == ("output",)
    assert g.stiffness_N_m == (1e3, 1e4)
    assert [case_label(o, s) for o, s in g.cases] == [
        "exact", "offset -5 mm", "offset -1 mm", "offset +1 mm", "offset +5 mm",
        "k x0.5", "k x2",
    ]
    assert g.force_feedback == ("none", "integral")
    assert g.feedback_controllers == ("smc-hinf", "smc")
    assert g.runs == (len(CONTROLLERS) + 2) * 2 * 7  # + smc-hinf+fi, smc+fi


def test_soft_wall_offset_error_is_the_offset_spring_force_and_k_x2_breaks_it(tmp_path):
    """smc-hinf, 1e3 N/m, 10 s: error = k dx0 for a +-5 mm plane; x2 stiffness rebounds.

    Also checks the study's plumbing: a row equals a direct run of the same scenario.
    """
    grid = RobustnessGrid(controllers=("smc-hinf",), stiffness_N_m=(1e3,),
                          wall_offsets_m=(-5e-3, 5e-3), stiffness_scales=(2.0,),
                          force_feedback=("none",))
    res = run_robustness(paper_scenario(), tmp_path, grid, workers=1, progress=False)
    assert res.failed == 0 and len(res.rows) == grid.runs == 4
    by = {r["case"]: r for r in res.rows}
    assert abs(by["exact"]["force_error_N"]) <= 0.01 * 25.0  # the paper's run meets 1 %
    for off in (-5e-3, 5e-3):
        r = by[case_label(off, 1.0)]
        assert r["force_error_N"] == pytest.approx(1e3 * off, abs=OFFSET_FORCE_ATOL)
        assert r["force_error_pct"] == pytest.approx(4.0 * r["force_error_N"], rel=1e-12)
        assert r["rebounds"] == 0
    x2 = by["k x2"]  # the feed-forward cancels twice the wall's spring: driven into it
    assert x2["rebounds"] > 0 and x2["force_error_N"] > 10.0
    direct = run_scenario(paper_scenario().replace(
        **{"controller.model_wall_offset_m": 5e-3, "wall.stiffness_N_m": 1e3}))
    assert by["offset +5 mm"]["final_force_N"] == pytest.approx(
        direct.metrics["final_force_N"], rel=1e-12)
    with res.csv.open() as fh:
        table = list(csv.DictReader(fh))
    assert [t["case"] for t in table] == [r["case"] for r in res.rows]
    md = summary_markdown(res.rows)
    assert "| smc-hinf | output | 1e3 |" in md and "| 0 | 1 |" in md  # 0 of 3 within 1 %
    assert "offset +5 mm" in res.markdown.read_text()


def test_cli_runs_prints_the_table_and_refuses_to_overwrite(tmp_path, capsys) -> None:
    """One command, a table on stdout; an existing table without --overwrite is exit 2."""
    argv = ["robustness", "--out", str(tmp_path), "--controllers", "pd", "--stiffness",
            "1e3", "--offsets", "1e-3", "--scales", "0.5", "--duration", "0.3",
            "--workers", "1", "--no-progress"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "| pd | output | 1e3 |" in out and "3 runs (0 failed)" in out
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pass --resume" in err
    assert main(argv + ["--overwrite"]) == 0


@pytest.mark.slow
def test_force_feedback_rows_meet_the_target_on_the_stiff_wall(tmp_path) -> None:
    """smc-hinf+fi on 1e4 N/m, wall 1 mm nearer and k x0.5: within 1 % of F_d, no rebound.

    The same cases without force feedback end +12.2 N and +7.7 N off (the table of
    docs/rebound-study.md); 1 % (0.25 N) is the issue's target, met with 0.07-0.16 N to
    spare (measured -0.18 N and -0.09 N: the w1 ripple left in the last-second mean).
    """
    grid = RobustnessGrid(controllers=("smc-hinf", "pd"), stiffness_N_m=(1e4,),
                          wall_offsets_m=(1e-3,), stiffness_scales=(0.5,), include_exact=False,
                          force_feedback=("integral",))
    assert grid.runs == 2
    res = run_robustness(paper_scenario(), tmp_path, grid, workers=1, progress=False)
    assert res.failed == 0 and len(res.rows) == 2
    for r in res.rows:
        assert r["controller.force_feedback"] == "integral" and r["controller.kind"] == "smc-hinf"
        assert within_target(r) and r["rebounds"] == 0, r["case"]
    assert "| smc-hinf+fi | output | 1e4 |" in summary_markdown(res.rows)


@pytest.mark.parametrize(
    ("flags", "match"),
    [
        (["--controllers", "lqr"], "valid: smc-hinf, smc, computed-torque, pd"),
        (["--scales", "1"], "other than 1"),
        (["--scales", "-2"], "> 0"),
        (["--offsets", "0"], "exact model"),
        (["--offsets", "nan"], "finite"),
        (["--stiffness=-1e3"], "stiffness_N_m"),
        (["--offsets", "1mm"], "comma-separated numbers"),
        (["--duration", "0"], "duration_s must be > 0"),
        (["--modes", "half"], "valid: output, full"),
        (["--force-feedback", "pid"], "valid: none, integral"),
        (["--force-feedback", "integral", "--controllers", "pd"], "needs one of smc-hinf"),
        (["--set", "controller.force_integral_gain=-1"], "force_integral_gain"),
    ],
)
def test_bad_cli_input_is_one_line_and_exit_2(tmp_path, capsys, flags, match) -> None:
    """Each bad option is a typed error: one stderr line naming it, exit status 2."""
    assert main(["robustness", "--out", str(tmp_path / "x"), *flags]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err
    assert not (tmp_path / "x").exists()  # nothing ran, nothing written


def test_grid_errors_are_parameter_errors() -> None:
    """The grid validates itself with StudyError (a ParameterError)."""
    with pytest.raises(StudyError) as info:
        RobustnessGrid(controllers=())
    assert isinstance(info.value, ParameterError)
    with pytest.raises(StudyError, match="no wall model"):
        RobustnessGrid(wall_offsets_m=(), stiffness_scales=(), include_exact=False)
