"""(e) Sweep throughput with 1 and 2 local workers (medians of 5, interleaved).

A seeded random sweep of the paper scenario (output feedback, 1 kHz) over the wall stiffness
and the initial joint-2 velocity; each run is a full `run_scenario` (build with H-infinity
synthesis, simulate, metrics) written as a CSV row. workers=1 runs in this process;
workers=2 is a process pool (its start-up, including numba's cache load in each worker, is
part of the measured time, as a user pays it).

Run: python benchmarks/bench_sweep.py [--runs 64] [--duration 2.0] [--repeat 5] [--cli]

--cli also times the command line end to end (`pegasus sweep SPEC --workers N`, a new process
each time, so both worker counts pay the interpreter, imports and the numba cache load).

It also reports the CPU time of this process and of each worker process (Linux: from
/proc, read before the pool shuts down): the work of a sweep, which on a loaded machine
tells more than the wall times (a 2-worker sweep on 2 busy cores cannot run 2x faster).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pegasus.control.hinf import riccati as hinf_riccati
from pegasus.study.sweep import SweepSpec, run_sweep
from pegasus.study.sweep import runner as sweep_runner

_WORKER_CPU: list[float] = []  # CPU seconds of each worker of the last pool, before shutdown


def _proc_cpu(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (Linux /proc; NaN elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _counting_executor(*args: object, **kwargs: object) -> object:
    """`make_executor` whose handle records its workers' CPU time when it closes."""
    handle = _make_executor(*args, **kwargs)
    close = handle.close

    def counted(cancel: bool = False) -> None:
        procs = getattr(handle.executor, "_processes", None) or {}
        _WORKER_CPU[:] = [_proc_cpu(pid) for pid in procs]
        close(cancel)

    handle.close = counted  # type: ignore[method-assign]
    return handle


_make_executor = sweep_runner.make_executor
sweep_runner.make_executor = _counting_executor  # type: ignore[assignment]

SPEC_TOML = """[sweep]
base = "paper"
duration_s = {duration}
kind = "random"
samples = {runs}
seed = 0

[parameters]
"wall.stiffness_N_m" = {{low = 1e3, high = 1e4, log = true}}
"initial.v_deg_s" = [[0.0, 0.0, 0.0], [0.0, 45.0, 0.0]]
"""


def spec_file(runs: int, duration: float, tmp: Path) -> Path:
    p = tmp / f"spec-{runs}-{duration}.toml"
    p.write_text(SPEC_TOML.format(runs=runs, duration=duration))
    return p


def spec(runs: int, duration: float) -> SweepSpec:
    with tempfile.TemporaryDirectory() as d:
        return SweepSpec.from_toml(spec_file(runs, duration, Path(d)))


def once_cli(spec_path: Path, workers: int, tmp: Path) -> float:
    out = tmp / f"cli-{workers}-{time.monotonic_ns()}.csv"
    cmd = [sys.executable, "-m", "pegasus.cli", "sweep", str(spec_path), "--out", str(out),
           "--workers", str(workers)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def once(sp: SweepSpec, workers: int, tmp: Path) -> float:
    out = tmp / f"sweep-{workers}-{time.monotonic_ns()}.csv"
    # forget the designs of the previous repeat (the same seeded spec): each sweep pays its
    # syntheses, as a new sweep in a new process would
    hinf_riccati._GAMMA_MIN_CACHE.clear()
    _WORKER_CPU.clear()
    t0, c0 = time.perf_counter(), time.process_time()
    res = run_sweep(sp, out, workers=workers, progress=False, parquet=False)
    wall = time.perf_counter() - t0
    CPU[workers].append((time.process_time() - c0, sum(_WORKER_CPU)))
    if res.failed:
        raise SystemExit(f"{res.failed} runs failed: {[r.get('error') for r in res.rows]}")
    return wall


CPU: dict[int, list[tuple[float, float]]] = {1: [], 2: []}  # (this process, workers) [s]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cli", action="store_true", help="also time `pegasus sweep` end to end")
    a = ap.parse_args()
    sp = spec(a.runs, a.duration)
    times: dict[int, list[float]] = {1: [], 2: []}
    cli: dict[int, list[float]] = {1: [], 2: []}
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        once(spec(2, 0.05), 1, tmp)  # numba cache load and imports, outside the timing
        for _ in range(a.repeat):
            for w in (1, 2):
                times[w].append(once(sp, w, tmp))
                if a.cli:
                    cli[w].append(once_cli(spec_file(a.runs, a.duration, tmp), w, tmp))
    print(f"command: python benchmarks/bench_sweep.py --runs {a.runs} --duration "
          f"{a.duration} --repeat {a.repeat}" + (" --cli" if a.cli else ""))
    print(f"cores: {os.cpu_count()}, load average before: {load:.2f}")
    for label, tab in (("run_sweep in this process", times), ("pegasus sweep (CLI)", cli)):
        if not tab[1]:
            continue
        med = {w: statistics.median(ts) for w, ts in tab.items()}
        print(f"{label}:")
        for w, ts in tab.items():
            print(f"  workers={w}: median {med[w]:.2f} s for {a.runs} runs of {a.duration:g} s "
                  f"({a.runs / med[w]:.2f} runs/s; runs {[round(t, 2) for t in ts]})")
        print(f"  speed-up 2 workers / 1 worker: {med[1] / med[2]:.2f}x")
        if label.startswith("run_sweep"):
            for w, cs in CPU.items():
                own = statistics.median(c[0] for c in cs)
                work = statistics.median(c[1] for c in cs)
                print(f"  CPU, workers={w}: this process {own:.2f} s, workers {work:.2f} s "
                      f"(total {own + work:.2f} s)")


if __name__ == "__main__":
    main()
