"""The pegasus command line: outputs and one-line errors with non-zero exits."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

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
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in proc.stderr
