"""Numba's compile time is measured, announced once, and kept out of the run's wall time."""

from __future__ import annotations

import io

import numba
import numpy as np
import pytest

import pegasus
from pegasus.integration import compile_clock
from pegasus.simulator import IntegratorOptions


def test_a_fresh_compile_is_measured_and_announced(monkeypatch):
    """A new numba function (no cache): its first call is counted and announced once."""
    monkeypatch.setattr(compile_clock, "_announced", compile_clock.threading.Event())
    err = io.StringIO()
    monkeypatch.setattr(compile_clock.sys, "stderr", err)

    @numba.njit(cache=False)
    def f(x):
        return x * 2.0 + 1.0

    with compile_clock.measure() as clock:
        assert f(1.0) == 3.0
        first = clock.seconds
        f(2.0)  # compiled: no more compile time
    assert first > 0.0 and clock.seconds == first
    assert err.getvalue().startswith("pegasus: compiling kernels once (about ")
    with compile_clock.measure() as clock2:
        f(3.0)
    assert clock2.seconds == 0.0
    assert err.getvalue().count("compiling kernels once") == 1


def test_simulate_reports_compile_time_apart_from_wall_time():
    """info has compile_time_s >= 0; wall_time_s + compile_time_s fits in the elapsed time."""
    import time

    robot = pegasus.load_pegasus()
    wall = pegasus.Wall.paper(x0=0.45, stiffness=1000.0)
    t0 = time.perf_counter()
    res = pegasus.simulate(robot, q0=np.radians([22.5, 45.0, 45.0]), duration=0.05, wall=wall)
    elapsed = time.perf_counter() - t0
    assert res.info["compile_time_s"] >= 0.0
    assert 0.0 < res.info["wall_time_s"] <= elapsed
    assert res.info["wall_time_s"] + res.info["compile_time_s"] <= elapsed + 1e-6


def test_without_numba_a_typed_error_and_the_oracle_agrees(monkeypatch):
    """numba missing (a broken install): 'auto' is a typed error naming numba and the fix
    (no silent slow path); the oracle asked for explicitly equals the compiled run to
    1e-9 rad (the paths' tested agreement)."""
    import pegasus.simulator as sim

    robot = pegasus.load_pegasus()
    wall = pegasus.Wall.paper(x0=0.45, stiffness=1000.0)
    kw = dict(q0=[0.0, 1.2, 1.2], duration=0.6, wall=wall)  # the API block's free strike
    compiled = pegasus.simulate(robot, **kw)
    assert compiled.info["method"] == "compiled"
    monkeypatch.setattr(sim, "numba_available", lambda: False)
    with pytest.raises(pegasus.errors.CompiledPathUnsupported, match="pip install numba"):
        pegasus.simulate(robot, **kw, options=IntegratorOptions())
    oracle = pegasus.simulate(robot, **kw, options=IntegratorOptions(method="reference"))
    assert oracle.info["method"] == "reference"
    assert [e.kind for e in oracle.events] == [e.kind for e in compiled.events]
    np.testing.assert_allclose(oracle.q, compiled.q, atol=1e-9)


def test_first_run_of_a_process_reports_its_compile_time(tmp_path):
    """A new process imports numba inside `simulate`: the cache load (or compilation) it
    does there is compile time, not wall time (it used to read 0 s: the clock only listened
    when numba had been imported before the run started)."""
    import os
    import subprocess
    import sys

    code = (
        "import sys, pegasus, numpy as np\n"
        "assert 'numba' not in sys.modules\n"
        "r = pegasus.simulate(pegasus.load_pegasus(), q0=np.radians([22.5, 45.0, 45.0]),\n"
        "                     duration=0.01, wall=pegasus.Wall.paper(x0=0.45, stiffness=1e3))\n"
        "print(r.info['compile_time_s'], r.info['wall_time_s'])\n"
    )
    pegasus.simulate(pegasus.load_pegasus(), q0=np.radians([22.5, 45.0, 45.0]), duration=0.01)
    # the session's kernel cache is warm: the new process loads the kernels from it
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=dict(os.environ), check=True).stdout.split()
    compile_s, wall_s = float(out[0]), float(out[1])
    # loading ~40 kernels from the disk cache takes well over 10 ms; 0.01 s of simulation
    # (10 samples) takes well under the load
    assert compile_s > 0.01
    assert wall_s < compile_s
