"""(f) H-infinity synthesis time and (g) `import pegasus` / CLI --help times (medians of 5).

Run: python benchmarks/bench_startup.py
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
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


def main() -> None:
    import pegasus
    from pegasus.control import hinf
    from pegasus.control.hinf import hinf_synthesis, reduced_design_model
    from pegasus.control.reference import pegasus_desired_configuration
    from pegasus.control.sliding_mode import SlidingModeGains

    r = pegasus.load_pegasus()
    wall = pegasus.Wall.paper(0.45, 1000.0)
    qd = pegasus_desired_configuration(25.0, wall)
    g = SlidingModeGains.table2()
    plant = reduced_design_model(g.nu, g.mu, np.linalg.inv(r.mass_matrix(qd)), 100.0)
    ts, hits = [], []
    for _ in range(5):
        hinf._GAMMA_MIN_CACHE.clear()  # a new design: the whole bisection
        t = time.perf_counter()
        hinf_synthesis(plant)
        ts.append(time.perf_counter() - t)
        t = time.perf_counter()
        hinf_synthesis(plant)  # the same design again (a sweep that leaves it alone)
        hits.append(time.perf_counter() - t)
    print("command: python benchmarks/bench_startup.py")
    print(f"(f) hinf_synthesis median {statistics.median(ts):.4f} s "
          f"(same design again, gamma_min remembered: {statistics.median(hits):.4f} s)")
    print(f"(g) import pegasus median "
          f"{_median_cmd([sys.executable, '-c', 'import pegasus']):.3f} s")
    exe = shutil.which("pegasus") or str(Path(sys.executable).with_name("pegasus"))
    for sub in ("model", "simulate"):
        print(f"(g) pegasus {sub} --help median {_median_cmd([exe, sub, '--help']):.3f} s")


if __name__ == "__main__":
    main()
