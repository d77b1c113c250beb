"""The pegasus command line: outputs and one-line errors with non-zero exits."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import stderr_lines

from pegasus.cli import main


def test_model_json(capsys):
    """`pegasus model --json` prints the Pegasus summary."""
    assert main(["model", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["dof"] == 3 and s["tip_frame"] == "spring_tip" and len(s["mass_matrix"]) == 3


def test_model_text_for_a_urdf(capsys, slider_urdf):
    """`pegasus model --urdf PATH --tip-frame NAME` prints joints, masses and M."""
    assert main(["model", "--urdf", str(slider_urdf), "--tip-frame", "tip"]) == 0
    out = capsys.readouterr().out
    assert "slide" in out and "M(q=0)" in out and "2 kg" in out


@pytest.mark.parametrize(
    "argv, word",
    [
        (["model", "--urdf", "/no/such.urdf", "--tip-frame", "x"], "does not exist"),
        (["model", "--tip-frame", "nope"], "not in the model"),
        (["model", "--urdf", "x.urdf"], "--tip-frame"),
        (["model", "--bogus"], "unrecognized"),
        (["nonsense"], "invalid choice"),
    ],
)
def test_bad_arguments_give_one_line_and_nonzero_exit(argv, word):
    """Each error is one line on stderr, no traceback, exit status 2."""
    proc = subprocess.run(
        [sys.executable, "-m", "pegasus.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = stderr_lines(proc.stderr)
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in proc.stderr


def test_simulate_json_has_the_contract_keys(capsys):
    """`pegasus simulate --duration 0.3 --json -` prints the metrics JSON of issue 3."""
    assert main(["simulate", "--duration", "0.3", "--controller", "smc", "--json", "-"]) == 0
    m = json.loads(capsys.readouterr().out)
    for key in (
        "rebounds",
        "contacts",
        "first_impact_time_s",
        "peak_force_N",
        "final_force_N",
        "force_error_N",
        "joint_error_rad",
        "settling_time_s",
        "gamma",
        "gamma_min",
        "control_rate_hz",
        "wall_time_s",
        "real_time_factor",
    ):
        assert key in m, key
    assert len(m["joint_error_rad"]) == 3 and m["control_rate_hz"] == 1000.0


def test_synth_json(capsys):
    """`pegasus synth --json -` gives gamma, gamma_min, rho, nu, mu, q_d and the checks."""
    assert main(["synth", "--json", "-"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["gamma_min"] == pytest.approx(249.079, rel=1e-4)
    assert m["gamma"] == pytest.approx(1.2 * m["gamma_min"])
    assert m["rho"] == 100 and m["nu"] == [9, 16, 16] and m["mu"] == [7, 9, 9]
    assert m["abscissa_A1"] < 0 and m["abscissa_A2"] < 0 and m["min_eig_P"] > 0
    assert m["closed_loop_hinf_norm"] < m["gamma"]


@pytest.mark.parametrize(
    "argv, word",
    [
        (["simulate", "/no/such.toml"], "does not exist"),
        (["simulate", "--duration", "-1"], "--duration"),
        (["simulate", "--controller", "lqr"], "invalid choice"),
        (["synth", "/no/such.toml"], "does not exist"),
    ],
)
def test_simulate_and_synth_errors(argv, word):
    """Bad scenario paths and arguments: one line, exit 2."""
    proc = subprocess.run(
        [sys.executable, "-m", "pegasus.cli", *argv], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 2, proc.stderr
    lines = stderr_lines(proc.stderr)
    assert len(lines) == 1 and word in lines[0]


def test_bad_scenario_file_is_one_line(tmp_path):
    """An unknown key in a scenario file: one line naming it, exit 2."""
    p = tmp_path / "bad.toml"
    p.write_text("[wall]\nstifness = 3\n")
    proc = subprocess.run(
        [sys.executable, "-m", "pegasus.cli", "simulate", str(p)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2
    assert "stifness" in proc.stderr and len(stderr_lines(proc.stderr)) == 1
