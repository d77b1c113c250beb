"""(d) Accuracy against a tight-tolerance reference of the paper's scenario.

Run: python benchmarks/bench_accuracy.py [--duration 10] [--rtol 1e-8 --atol 1e-10]
Reference: the same run at rtol 1e-11, atol 1e-13. Prints the error of each contact onset
time, of the final contact force and of the final joint errors q - q_d.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import scenario  # noqa: E402

from pegasus import IntegratorOptions  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--method", default="auto")
    ap.add_argument("--mode", default="output")
    a = ap.parse_args()
    ref = scenario.run(a.mode, a.duration, options=IntegratorOptions(
        rtol=1e-11, atol=1e-13, method=a.method))
    res = scenario.run(a.mode, a.duration, options=IntegratorOptions(
        rtol=a.rtol, atol=a.atol, method=a.method))
    qd = scenario.parts()["qd"]
    print(f"command: python benchmarks/bench_accuracy.py --duration {a.duration} "
          f"--rtol {a.rtol} --atol {a.atol} --method {a.method} --mode {a.mode}")
    print(f"onsets: run {len(res.onsets)}, reference {len(ref.onsets)}")
    errs = [abs(e.time - r.time) for e, r in zip(res.onsets, ref.onsets, strict=False)]
    print(f"max onset time error {max(errs, default=float('nan')):.3e} s")
    print(f"final force error {abs(res.contact_force[-1] - ref.contact_force[-1]):.3e} N "
          f"(reference {ref.contact_force[-1]:.6f} N)")
    dq = np.abs((res.q[-1] - qd) - (ref.q[-1] - qd))
    print(f"final joint error difference {dq.max():.3e} rad")
    print(f"rhs evaluations run {res.info['rhs_evaluations']}, "
          f"reference {ref.info['rhs_evaluations']}")


if __name__ == "__main__":
    main()
