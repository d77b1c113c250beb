"""The residual of force feedback where it misses 1 %: a stiffness overestimated 2x on 1e4 N/m.

Runs the paper's law with `controller.force_feedback = "integral"` for 30 s on a 1e4 N/m wall
whose stiffness the controller believes twice as high, and prints the contact force's mean,
minimum and maximum over consecutive 3 s windows (README "A wrong wall model").

    python benchmarks/force_feedback_residual.py [--duration 30]
"""

from __future__ import annotations

import argparse

import numpy as np

from pegasus.scenario import paper_scenario, run_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="simulated time [s]")
    args = ap.parse_args()
    scenario = paper_scenario().replace(**{
        "wall.stiffness_N_m": 1e4, "controller.force_feedback": "integral",
        "controller.model_stiffness_scale": 2.0, "simulation.duration_s": args.duration,
    })
    run = run_scenario(scenario)
    F, t = run.result.contact_force, run.result.t
    for a in np.arange(0.0, args.duration, 3.0):
        sel = (t >= a) & (t < a + 3.0)
        print(f"{a:5.1f}-{a + 3.0:5.1f} s: mean {F[sel].mean():6.2f} N, min {F[sel].min():6.2f} "
              f"N, max {F[sel].max():6.2f} N")
    print(f"rebounds {run.metrics['rebounds']}, final force error (last "
          f"{scenario.simulation.metrics_window_s:g} s) {run.metrics['force_error_N']:+.3f} N")


if __name__ == "__main__":
    main()
