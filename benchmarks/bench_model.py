"""(a) Cost of each model function against the raw Pinocchio call (median of 5 x 2000 calls).

Run: python benchmarks/bench_model.py
"""

from __future__ import annotations

import statistics
import timeit

import numpy as np
import pinocchio as pin

import pegasus


def main() -> None:
    r = pegasus.load_pegasus()
    m, d = r.model, r.model.createData()
    q, v, tau = np.array([0.3, 0.6, 0.4]), np.ones(3), np.ones(3)
    qu = r.to_urdf_coordinates(q)
    fid = r.tip_frame_id
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    cases = [
        ("mass_matrix", lambda: r.mass_matrix(q), lambda: pin.crba(m, d, qu)),
        ("nonlinear_effects", lambda: r.nonlinear_effects(q, v),
         lambda: pin.nonLinearEffects(m, d, qu, v)),
        ("gravity_torque", lambda: r.gravity_torque(q),
         lambda: pin.computeGeneralizedGravity(m, d, qu)),
        ("forward_dynamics", lambda: r.forward_dynamics(q, v, tau),
         lambda: pin.aba(m, d, qu, v, tau)),
        ("tip_position", lambda: r.tip_position(q),
         lambda: (pin.forwardKinematics(m, d, qu), pin.updateFramePlacement(m, d, fid))),
        ("tip_jacobian", lambda: r.tip_jacobian(q),
         lambda: pin.computeFrameJacobian(m, d, qu, fid, lwa)),
    ]
    print("command: python benchmarks/bench_model.py")
    print(f"{'function':20s} {'pegasus us':>11s} {'pinocchio us':>13s} {'ratio':>6s}")
    for name, f, raw in cases:
        a = statistics.median(timeit.repeat(f, number=2000, repeat=5)) / 2000 * 1e6
        b = statistics.median(timeit.repeat(raw, number=2000, repeat=5)) / 2000 * 1e6
        print(f"{name:20s} {a:11.2f} {b:13.2f} {a / b:6.1f}")


if __name__ == "__main__":
    main()
