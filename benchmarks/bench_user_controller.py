"""A user's compiled PD law on the paper scenario: wall time and real-time factor.

Run: python benchmarks/bench_user_controller.py [--duration 10] [--repeat 5]

Three ways to run the same PD law (the README's "Your own controller at compiled speed"):
in the compiled sample loop (`CompiledController`, the default), the same compiled function
called from the Python loop once per sample (``IntegratorOptions(compiled_controller=False)``),
and a plain Python `Controller` doing the same arithmetic with numpy. Plus the paper's law in
the compiled loop for comparison, and the one-time cost of compiling the loop for the law.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any, NamedTuple

import numba
import numpy as np

import pegasus
from pegasus.control.base import Controller, Measurement
from pegasus.control.compiled import CompiledController
from pegasus.scenario import build


class PD(NamedTuple):
    q_d: np.ndarray
    kp: np.ndarray
    kd: np.ndarray


@numba.njit(cache=True)
def pd_law(p: Any, state: Any, sample: Any, tau: Any) -> None:
    for i in range(tau.shape[0]):
        v = (sample.q[i] - state[i]) / sample.sample_time
        tau[i] = p.kp[i] * (p.q_d[i] - sample.q[i]) - p.kd[i] * v
        state[i] = sample.q[i]


class PythonPD(Controller):
    def __init__(self, q_d: Any, kp: Any, kd: Any, q0: Any) -> None:
        self.n, self.q_d, self.kp, self.kd = 3, q_d, kp, kd
        self.q0 = np.array(q0, dtype=float)

    def reset(self, m: Measurement) -> None:
        self.prev = self.q0.copy()

    def torque(self, m: Measurement) -> np.ndarray:
        v = (m.q - self.prev) / m.sample_time
        self.prev = m.q.copy()
        return self.kp * (self.q_d - m.q) - self.kd * v


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    s = build(pegasus.paper_scenario())
    kp, kd = np.full(3, 60.0), np.full(3, 4.0)

    def run(ctrl: Any, **opts: Any) -> Any:
        return pegasus.simulate(
            s.robot, q0=s.q0, duration=a.duration, wall=s.wall, friction=s.friction,
            controller=ctrl, torque_disturbance=s.torque_disturbance,
            options=pegasus.IntegratorOptions(**opts),
        )

    t = time.perf_counter()
    run(CompiledController(pd_law, PD(s.q_d, kp, kd), n=3, state=s.q0))
    first = time.perf_counter() - t
    cases = {
        "compiled law in the compiled loop": (
            lambda: CompiledController(pd_law, PD(s.q_d, kp, kd), n=3, state=s.q0), {}),
        "compiled law called from the Python loop": (
            lambda: CompiledController(pd_law, PD(s.q_d, kp, kd), n=3, state=s.q0),
            {"compiled_controller": False}),
        "plain Python Controller (numpy)": (lambda: PythonPD(s.q_d, kp, kd, s.q0), {}),
        "the paper's law (SlidingModeController) in the compiled loop": (
            lambda: build(pegasus.paper_scenario()).controller, {}),
    }
    print(f"command: python benchmarks/bench_user_controller.py --duration {a.duration} "
          f"--repeat {a.repeat}")
    print(f"first run of the user's law in this process (compiles the loop for it): "
          f"{first:.2f} s")
    ref = None
    for name, (make, opts) in cases.items():
        run(make(), **opts)  # warm-up
        walls, res = [], None
        for _ in range(a.repeat):
            ctrl = make()
            t = time.perf_counter()
            res = run(ctrl, **opts)
            walls.append(time.perf_counter() - t)
        assert res is not None
        w = statistics.median(walls)
        n_s = res.info["control_samples"]
        print(f"{name}: wall {w:.3f} s, {a.duration / w:.0f}x real time "
              f"({res.info['controller']}), final force {res.contact_force[-1]:.3f} N, "
              f"{1e6 * w / n_s:.2f} us per sample, rhs {res.info['rhs_evaluations']}")
        if ref is None:
            ref = res
        elif "law" in name and "paper" not in name:
            d = float(np.max(np.abs(res.q - ref.q)))
            print(f"  max |q - q(compiled loop)| = {d:.1e} rad")


if __name__ == "__main__":
    main()
