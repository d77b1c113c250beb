"""(a, continued) The plant's dynamics inside the compiled loop: generated vs generic kernels.

Per robot (the Pegasus arm, the UR5, the Panda with its fingers locked): one evaluation of
forward kinematics + wall contact + articulated-body algorithm, called from a numba loop,
through the generated chain function (`pegasus.integration.codegen`) and through the generic
recursive kernels; pin.aba from Python for scale; the lines of generated code and the time
to generate and compile it in a fresh cache directory (numba's compile, paid once per robot).

Run: python benchmarks/bench_rhs.py [--repeat 5] [--calls 200000]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--calls", type=int, default=200000)
    a = ap.parse_args()
    os.environ["PEGASUS_CACHE_DIR"] = tempfile.mkdtemp(prefix="pegasus-bench-")
    import numba
    import pinocchio as pin

    import pegasus
    from pegasus.integration import codegen
    from pegasus.integration import kernels as K
    from pegasus.integration.kernel_params import _kernel_params
    from pegasus.integration.plant import _Plant

    k = K._compiled()
    fk, contact, aba = k["_k_fk"], k["_k_contact_u"], k["_k_aba"]
    call_chain = K._call_chain  # the intrinsic, once the kernels are compiled

    @numba.njit
    def loop_generic(P, q, v, tau, acc, calls):  # type: ignore[no-untyped-def]
        for _ in range(calls):
            q[0] += 1e-12
            fk(P, q)
            contact(P, q, v, tau)
            aba(P, q, v, tau, acc)

    @numba.njit
    def loop_generated(P, q, v, tau, acc, calls):  # type: ignore[no-untyped-def]
        addr, mode, info = P.chain_address, P.chain_mode, P.sample_info
        mode[0] = 1.0
        for _ in range(calls):
            q[0] += 1e-12
            call_chain(addr, q, v, tau, P.chain_constants, mode, acc, info)

    robots = {
        "pegasus": pegasus.load_pegasus(),
        "ur5": pegasus.RobotModel.from_example_robot_data("ur5", "tool0"),
        "panda": pegasus.RobotModel.from_example_robot_data(
            "panda", "panda_hand_tcp",
            locked_joints=("panda_finger_joint1", "panda_finger_joint2")),
    }
    print(f"command: python benchmarks/bench_rhs.py --repeat {a.repeat} --calls {a.calls}")
    print("robot    n  lines  compile_s  generic_us  generated_us  speed-up  pin.aba(Python)_us")
    for name, robot in robots.items():
        m, d, n = robot.model, robot.model.createData(), robot.n
        q = pin.neutral(m) + 0.3
        pin.framesForwardKinematics(m, d, q)
        tip = d.oMf[robot.tip_frame_id].translation
        wall = pegasus.Wall(point=(tip[0] - 0.001, 0.0, 0.0), normal=(1.0, 0.0, 0.0),
                            stiffness=3000.0, damping=2.0)  # in contact at q
        plant = _Plant(robot, wall, None, None, None)
        t0 = time.perf_counter()
        Pg = _kernel_params(plant, generated=True)
        compile_s = time.perf_counter() - t0
        Pk = _kernel_params(plant, generated=False)
        assert Pg is not None and Pk is not None
        lines = codegen.chain_source(Pg).count("\n")
        v, tau, acc = np.full(n, 0.2), np.ones(n), np.zeros(n)
        res = {}
        for label, loop, P in (("generic", loop_generic, Pk), ("generated", loop_generated, Pg)):
            loop(P, q.copy(), v, tau.copy(), acc, 10)
            ts = []
            for _ in range(a.repeat):
                qq = q.copy()
                t = time.perf_counter()
                loop(P, qq, v, tau.copy(), acc, a.calls)
                ts.append((time.perf_counter() - t) / a.calls * 1e6)
            res[label] = statistics.median(ts)
        ts = []
        for _ in range(a.repeat):
            t = time.perf_counter()
            for _ in range(2000):
                pin.aba(m, d, q, v, tau)
            ts.append((time.perf_counter() - t) / 2000 * 1e6)
        print(f"{name:8s} {n:2d} {lines:6d} {compile_s:9.2f} {res['generic']:11.3f} "
              f"{res['generated']:13.3f} {res['generic'] / res['generated']:8.1f}x "
              f"{statistics.median(ts):10.2f}")


if __name__ == "__main__":
    main()
