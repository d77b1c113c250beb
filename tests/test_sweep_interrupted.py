"""A sweep killed with SIGKILL half way and resumed equals an uninterrupted sweep, row for row
(issue 8, item 5)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SPEC = """
[sweep]
base = "paper"
duration_s = 5.0
kind = "grid"
controller = "smc"

[parameters]
"controller.beta" = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
"""


def _rows(path: Path) -> list[str]:
    return path.read_text().splitlines()


def _sweep(spec: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "pegasus.cli", "sweep", str(spec), "--out", str(out),
         "--workers", "1", "--no-progress", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


@pytest.mark.slow
def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    """Kill the sweep process (SIGKILL) once some rows are on disk, resume it, and compare
    with a sweep that ran through: identical tables (rows are flushed as runs finish and the
    final table is sorted by run index; timing columns are excluded by the sweep itself)."""
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    full = tmp_path / "full.csv"
    proc = _sweep(spec, full)
    assert proc.wait(timeout=600) == 0, proc.stderr.read() if proc.stderr else ""

    cut = tmp_path / "cut.csv"
    proc = _sweep(spec, cut)
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        if cut.exists() and len(_rows(cut)) >= 3:  # header + at least 2 finished runs
            break
        if proc.poll() is not None:
            pytest.fail("the sweep finished before it could be interrupted; make it longer")
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    done_before = len(_rows(cut)) - 1
    assert 2 <= done_before < 6

    proc = _sweep(spec, cut, "--resume")
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert f"{done_before} resumed" in out
    assert _rows(cut) == _rows(full)
