"""(b) The paper's scenario: wall time, real-time factor, RHS evaluations, events.

Run: python benchmarks/bench_scenario.py [--method auto|compiled|reference]
     [--mode output|full] [--duration 10] [--repeat 5] [--rtol 1e-8 --atol 1e-10]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import scenario  # noqa: E402

from pegasus import IntegratorOptions  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--method", default="auto")
    ap.add_argument("--mode", default="output")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    a = ap.parse_args()
    opts = IntegratorOptions(method=a.method, rtol=a.rtol, atol=a.atol)
    scenario.run(a.mode, 0.01, options=opts)  # warm-up / JIT
    walls, cpus, res = [], [], None
    for _ in range(a.repeat):
        t, c = time.perf_counter(), time.process_time()
        res = scenario.run(a.mode, a.duration, options=opts)
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    assert res is not None
    w = statistics.median(walls)
    print(f"command: python benchmarks/bench_scenario.py --method {a.method} --mode {a.mode} "
          f"--duration {a.duration} --repeat {a.repeat} --rtol {a.rtol:g} --atol {a.atol:g}")
    print(f"method={res.info['method']} mode={a.mode} duration={a.duration} s")
    print(f"wall time median {w:.3f} s (runs {[round(x, 3) for x in walls]})")
    print(f"real-time factor {a.duration / w:.2f}x")
    # CPU time of this (single-threaded) run: less disturbed by other jobs than the wall time
    print(f"CPU time median {statistics.median(cpus):.3f} s, fastest {min(cpus):.3f} s; "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"rhs evaluations {res.info['rhs_evaluations']}  steps {res.info['steps']}  "
          f"rejected {res.info['rejected_steps']}  reversals {res.info['velocity_reversals']}")
    print(f"events {len(res.events)} (onsets {len(res.onsets)})")


if __name__ == "__main__":
    main()
