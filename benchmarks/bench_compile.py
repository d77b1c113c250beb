"""Where the first compiled run's compile time goes: per numba function, in a new process.

Run: python benchmarks/bench_compile.py [--top 15]

A new process with an empty cache (a temporary PEGASUS_CACHE_DIR) runs the 10 s paper
scenario; a listener on numba's compile event records, for every function numba compiles,
its CPU time without the functions it compiles in turn (exclusive) and with them (inclusive).
CPU time (one thread compiles) rather than wall time, so that other jobs on the machine
change the figures little. Functions inlined by numba's IR inliner have no event of their
own (their cost is in their callers'); those inlined by LLVM (``forceinline``) do.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

_PROFILE = r"""
import collections, sys, time
from numba.core import event as ev
stack, excl, incl = [], collections.Counter(), collections.Counter()

class _L(ev.Listener):
    def on_start(self, e):
        d = e.data.get("dispatcher")
        name = getattr(getattr(d, "py_func", None), "__name__", None) or str(d)
        stack.append([name, time.process_time(), 0.0])

    def on_end(self, e):
        name, t0, child = stack.pop()
        dt = time.process_time() - t0
        excl[name] += dt - child
        incl[name] += dt
        if stack:
            stack[-1][2] += dt

ev.register("numba:compile", _L())
t, c = time.perf_counter(), time.process_time()
from pegasus.scenario import paper_scenario, run_scenario
run_scenario(paper_scenario())
print(f"total wall {time.perf_counter() - t:.2f} s, CPU {time.process_time() - c:.2f} s; "
      f"in numba's compile events {sum(excl.values()):.2f} s CPU")
for name, s in excl.most_common(int(sys.argv[1])):
    print(f"  {name:28s} exclusive {s:6.2f} s  inclusive {incl[name]:6.2f} s")
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--top", type=int, default=15)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, PEGASUS_CACHE_DIR=os.path.join(d, "cache"))
        out = subprocess.run([sys.executable, "-c", _PROFILE, str(a.top)], env=env, cwd=d,
                             check=True, capture_output=True, text=True).stdout
    print(f"command: python benchmarks/bench_compile.py --top {a.top}")
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(out, end="")


if __name__ == "__main__":
    main()
