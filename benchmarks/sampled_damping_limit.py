"""The sampled Cartesian damping limit on the Pegasus, against simulation.

`pegasus.control.cartesian_gains` derives that a damping D held over Ts is stable only if
max eig(Ts J M^-1 J^T D) < 2, i.e. an isotropic D < D* = 2 / (Ts lambda_max). This runs the
impedance law (K = 200 N/m, isotropic D) on the Pegasus at 250 Hz from rest 2 mm before the
1e3 N/m wall (the rebound benchmark's `rest` start), 1.5 s, with D at 0.90, 0.97, 1.03 and
1.10 D*(q_d), in full state and output feedback, and prints whether each run stays bounded.

    python benchmarks/sampled_damping_limit.py
"""

from __future__ import annotations

import numpy as np

import pegasus
from pegasus.control import cartesian_gains as cg
from pegasus.control.impedance import ImpedanceController
from pegasus.errors import SimulationDiverged
from pegasus.scenario import build, load_scenario, scenario_path
from pegasus.study.rebounds import ReboundGrid, approach_state

RATE = 250.0


def main() -> None:
    """Print D*, then one line per (mode, D / D*)."""
    base = load_scenario(scenario_path("paper"))
    q_deg, _ = approach_state(base, "rest", ReboundGrid())
    s = build(base.replace(**{"initial.q_deg": q_deg, "simulation.control_rate_hz": RATE}),
              controller="pd")
    ts = 1.0 / RATE
    lam = np.linalg.eigvalsh(cg.inverse_apparent_mass(s.robot, s.q_d))[-1]
    lam0 = np.linalg.eigvalsh(cg.inverse_apparent_mass(s.robot, s.q0))[-1]
    print(f"lambda_max(J M^-1 J^T) = {lam:.3f} 1/kg at q_d, {lam0:.3f} at the start: "
          f"D* = {2 / (ts * lam):.2f} N s/m (q_d), {2 / (ts * lam0):.2f} (start)")
    for mode in ("full", "output"):
        for factor in (0.90, 0.97, 1.03, 1.10):
            d = factor * 2 / (ts * lam)
            ctrl = ImpedanceController(s.robot, s.q_d, s.wall.n, stiffness_normal=200.0,
                                       stiffness_tangent=200.0, damping_normal=d,
                                       damping_tangent=d, force_ref=25.0, mode=mode)
            try:
                r = pegasus.simulate(s.robot, q0=s.q0, duration=1.5, wall=s.wall,
                                     friction=s.friction, controller=ctrl, control_rate=RATE,
                                     torque_disturbance=s.torque_disturbance)
            except SimulationDiverged as exc:
                print(f"{mode:6s} D = {factor:.2f} D* = {d:5.2f} N s/m: diverged ({exc})")
                continue
            vmax = float(np.abs(r.v[r.t > 1.0]).max())
            print(f"{mode:6s} D = {factor:.2f} D* = {d:5.2f} N s/m: bounded, max |v| over "
                  f"the last 0.5 s {vmax:.2e} rad/s, final force {r.contact_force[-1]:.2f} N")


if __name__ == "__main__":
    main()
