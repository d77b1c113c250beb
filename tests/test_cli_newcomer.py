"""The command line as a newcomer meets it: exit codes, suggestions, help, --set, tables."""

from __future__ import annotations

import contextlib
import io
import json

import pytest
from conftest import stderr_lines

from pegasus.cli import main


def _run(argv, capsys):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue(), capsys.readouterr().err


def test_compare_exits_nonzero_when_a_row_fails(capsys):
    """gamma = 1 is below gamma_min (249): the smc-hinf row fails, pd runs; exit 2, one line."""
    code, out, err = _run(["compare", "--controllers", "smc-hinf,pd", "--modes", "full",
                           "--duration", "0.2", "--set", "hinf.gamma=1.0"], capsys)
    assert code == 2
    assert "| smc-hinf | full | failed:" in out and "| pd | full |" in out
    lines = stderr_lines(err)
    assert len(lines) == 1
    assert lines[0].startswith("pegasus: error: 1 of 2 runs failed: smc-hinf (full):")


def test_misspelt_names_get_a_suggestion(capsys):
    """A controller, a scenario and a key, each with its nearest valid name."""
    code, _, err = _run(["compare", "--controllers", "smc,pdd"], capsys)
    assert code == 2 and "unknown 'pdd' (did you mean 'pd'?)" in err
    code, _, err = _run(["simulate", "papr"], capsys)
    assert code == 2 and "(did you mean 'paper'?)" in err
    code, _, err = _run(["simulate", "--set", "simulation.duraton_s=1"], capsys)
    assert code == 2 and "(did you mean 'duration_s'?)" in err
    code, _, err = _run(["synth", "--set", "controler.mu=3"], capsys)
    assert code == 2 and "(did you mean 'controller'?)" in err


def test_simulate_help_lists_scenarios_and_controllers(capsys):
    """--help names the bundled scenarios and the valid controllers."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(out.getvalue().split())
    assert "bundled scenario: panda, paper, paper-sign, ur5" in text
    assert "smc-hinf, smc, computed-torque, pd" in text
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        main(["compare", "--help"])
    assert "smc-hinf, smc, computed-torque, pd" in " ".join(out.getvalue().split())


def test_set_overrides_a_field_on_simulate_and_synth(capsys):
    """--set simulation.duration_s=0.3 shortens the run; --set hinf.rho=1 changes the design."""
    code, out, _ = _run(["simulate", "--json", "-", "--set", "simulation.duration_s=0.3",
                         "--set", "controller.kind=pd"], capsys)
    m = json.loads(out)
    assert code == 0 and m["duration_s"] == 0.3 and m["controller"] == "pd"
    assert m["compile_time_s"] >= 0.0 and m["initial_contact"] is False
    code, out, _ = _run(["synth", "--json", "-", "--set", "hinf.rho=1"], capsys)
    assert code == 0 and json.loads(out)["rho"] == 1.0


def test_set_on_sweep(tmp_path, capsys):
    """sweep --set changes the base scenario of every run (here its duration)."""
    spec = tmp_path / "spec.toml"
    spec.write_text('[sweep]\nbase = "paper"\n[parameters]\n"wall.stiffness_N_m" = [1000.0]\n')
    out_csv = tmp_path / "r.csv"
    code, out, _ = _run(["sweep", str(spec), "--out", str(out_csv), "--workers", "1",
                         "--no-progress", "--set", "simulation.duration_s=0.2"], capsys)
    assert code == 0 and "1 runs" in out
    from pegasus.study.sweep import read_table

    (row,) = read_table(out_csv)
    assert float(row["duration_s"]) == 0.2


def test_model_table_is_aligned_for_long_names(tmp_path, capsys):
    """A 33-character joint name keeps every column aligned (types, right-aligned limits)."""
    from test_readme import MY_ARM

    p = tmp_path / "long.urdf"
    p.write_text(MY_ARM.replace('"shoulder"', '"a_very_long_shoulder_joint_name_x"'))
    code, out, _ = _run(["model", "--urdf", str(p), "--tip-frame", "tool"], capsys)
    assert code == 0
    lines = [ln for ln in out.splitlines() if ln.startswith("joints") or "JointModel" in ln]
    assert len(lines) == 3
    header = lines[0]
    col_type = header.index("type")
    col_upper = header.index("upper [rad]") + len("upper [rad]")
    for ln in lines[1:]:
        assert ln[col_type:].startswith("JointModel"), ln
        assert len(ln) == col_upper, ln  # right-aligned numbers end under the header


def test_warnings_are_one_line(tmp_path, capsys):
    """A ModelWarning on the command line is one 'pegasus: warning:' line on stderr."""
    from test_urdf_check import _bad_arm

    p = tmp_path / "bad.urdf"
    # the bad arm's inverted limits are an error on load; its three other problems warn
    p.write_text(_bad_arm().replace('lower="2.5" upper="-2.5"', 'lower="-2.5" upper="2.5"'))
    code, _, err = _run(["model", "--urdf", str(p), "--tip-frame", "tool"], capsys)
    assert code == 0
    lines = stderr_lines(err)
    assert len(lines) == 3 and all(ln.startswith("pegasus: warning: URDF") for ln in lines)
    p.write_text(_bad_arm())
    code, _, err = _run(["model", "--urdf", str(p), "--tip-frame", "tool"], capsys)
    lines = stderr_lines(err)
    assert code == 2 and len(lines) == 1 and "inverted limits" in lines[0]
