"""Determinism: the same scenario gives bit-identical results in this process, in a fresh
process (`pegasus simulate --save`) and in a `ProcessPoolExecutor` worker; with and without
seeded sensor noise."""

from __future__ import annotations

import functools
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from test_results import assert_results_identical

from pegasus.results import load_result, save_result
from pegasus.scenario import Scenario, paper_scenario, run_scenario

DURATION = 0.3
NOISE = {"disturbances.w0_std_rad": 1e-4, "disturbances.w0_seed": 7}


def _scenario(noisy: bool) -> Scenario:
    s = paper_scenario()
    return s.replace(**NOISE) if noisy else s


def _run_and_save(toml_text: str, path: str) -> str:
    """Worker: parse the scenario text, run it, save the result; returns the path."""
    scenario = Scenario.from_toml_text(toml_text)
    save_result(run_scenario(scenario, duration=DURATION).result, path)
    return path


@functools.cache
def _reference(noisy: bool):
    return run_scenario(_scenario(noisy), duration=DURATION).result


@pytest.fixture(params=[False, True], ids=["clean", "noisy"])
def reference(request):
    return request.param, _reference(request.param)


def test_same_process_repeats_bit_identically(reference):
    noisy, first = reference
    again = run_scenario(_scenario(noisy), duration=DURATION).result
    assert_results_identical(first, again)


def test_noise_changes_the_trajectory():
    """Guard against the noise being silently ignored (which would make 'noisy' vacuous)."""
    assert not np.array_equal(_reference(False).tau, _reference(True).tau)
    other_seed = _scenario(True).replace(**{"disturbances.w0_seed": 8})
    assert not np.array_equal(
        run_scenario(other_seed, duration=DURATION).result.tau, _reference(True).tau
    )


def test_fresh_process_cli_is_bit_identical(reference, tmp_path):
    noisy, first = reference
    toml = tmp_path / "s.toml"
    toml.write_text(_scenario(noisy).to_toml())
    out = tmp_path / "fresh.npz"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pegasus.cli",
            "simulate",
            str(toml),
            "--duration",
            str(DURATION),
            "--save",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    assert_results_identical(first, load_result(out))


def test_process_pool_worker_is_bit_identical(reference, tmp_path):
    noisy, first = reference
    text = _scenario(noisy).to_toml()
    paths = [str(tmp_path / f"w{i}.npz") for i in range(2)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        done = list(pool.map(_run_and_save, [text, text], paths, timeout=300))
    for path in done:
        assert_results_identical(first, load_result(path))
