"""(f) H-infinity synthesis time and (g) `import pegasus` / CLI --help times (medians of 5).

Run: python benchmarks/bench_startup.py [--cold]

--cold also times the 10 s paper run in new processes (one each, not medians): right after an
install (a copy of the package with no numba or chain caches: numba compiles everything),
then with those caches (imports and cache loads included), then the Pinocchio-based oracle
("reference", the Python path the tests compare against).
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _median_cmd(cmd: list[str], repeat: int = 5) -> float:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=False, capture_output=True)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


_COLD_RUN = (
    "import time, sys; t = time.perf_counter(); c = time.process_time(); import pegasus; "
    "from pegasus.scenario import paper_scenario, run_scenario; "
    "run_scenario(paper_scenario(), options=pegasus.IntegratorOptions(method=sys.argv[1])); "
    "print(time.perf_counter() - t, time.process_time() - c)"
)


def _cold() -> None:
    import pegasus

    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        shutil.copytree(Path(pegasus.__file__).parent, root / "pegasus",
                        ignore=shutil.ignore_patterns("__pycache__"))
        urdf = Path(pegasus.__file__).parents[1] / "urdf"  # a checkout keeps it beside
        if urdf.is_dir():
            shutil.copytree(urdf, root / "urdf")
        env = dict(os.environ, PYTHONPATH=str(root), PEGASUS_CACHE_DIR=str(root / "cache"))

        def once(method: str) -> str:
            out = subprocess.run([sys.executable, "-c", _COLD_RUN, method], env=env, cwd=root,
                                 check=True, capture_output=True, text=True).stdout
            wall, cpu = (float(x) for x in out.strip().splitlines()[-1].split())
            return f"{wall:.2f} s (CPU {cpu:.2f} s)"

        # the CPU time (one thread compiles) varies less than the wall time on a busy machine
        print(f"(g) 10 s paper run in a new process: first after install {once('auto')}, "
              f"with the caches {once('auto')}, the oracle ('reference') {once('reference')}; "
              f"load average {os.getloadavg()[0]:.2f}")


def main() -> None:
    import pegasus
    from pegasus.control.hinf import hinf_synthesis, reduced_design_model
    from pegasus.control.hinf import riccati as hinf_riccati
    from pegasus.control.reference import pegasus_desired_configuration
    from pegasus.control.sliding_mode import SlidingModeGains

    r = pegasus.load_pegasus()
    wall = pegasus.Wall.paper(0.45, 1000.0)
    qd = pegasus_desired_configuration(25.0, wall)
    g = SlidingModeGains.table2()
    plant = reduced_design_model(g.nu, g.mu, np.linalg.inv(r.mass_matrix(qd)), 100.0)
    ts, hits = [], []
    for _ in range(5):
        hinf_riccati._GAMMA_MIN_CACHE.clear()  # a new design: the whole bisection
        t = time.perf_counter()
        hinf_synthesis(plant)
        ts.append(time.perf_counter() - t)
        t = time.perf_counter()
        hinf_synthesis(plant)  # the same design again (a sweep that leaves it alone)
        hits.append(time.perf_counter() - t)
    cold = " --cold" if "--cold" in sys.argv else ""
    print(f"command: python benchmarks/bench_startup.py{cold}")
    print(f"(f) hinf_synthesis median {statistics.median(ts):.4f} s "
          f"(same design again, gamma_min remembered: {statistics.median(hits):.4f} s)")
    print(f"(g) import pegasus median "
          f"{_median_cmd([sys.executable, '-c', 'import pegasus']):.3f} s")
    exe = shutil.which("pegasus") or str(Path(sys.executable).with_name("pegasus"))
    # a checkout without the console script (pegasus not installed): the same entry point
    cli = [exe] if Path(exe).exists() else [sys.executable, "-m", "pegasus.cli"]
    for sub in ("model", "simulate"):
        print(f"(g) {' '.join(Path(c).name for c in cli)} {sub} --help median "
              f"{_median_cmd([*cli, sub, '--help']):.3f} s")
    if "--cold" in sys.argv[1:]:
        _cold()


if __name__ == "__main__":
    main()
