"""Record or compare a set of regression trajectories (a tool for refactors of the core).

Run: python benchmarks/regress.py record DIR     (writes DIR/<case>.npz)
     python benchmarks/regress.py compare DIR    (runs the cases again, prints the largest
                                                  difference of every column against DIR)

The cases cover the compiled paths (the paper's law in output and full-state mode, the
printed sign convention, sliding mode without H-infinity), the Python-object controllers
(computed torque, PD), other robots (UR5, Panda), raw `simulate` with contact events and no
controller, sensor noise, and a diverged run.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

import pegasus
from pegasus.errors import SimulationDiverged

COLUMNS = ("t", "q", "v", "z", "tau", "gap", "force", "tip")


def _arrays(res: Any) -> dict[str, Any]:
    out = {c: np.asarray(getattr(res, c)) for c in COLUMNS if hasattr(res, c)}
    for key, val in (res.telemetry or {}).items() if hasattr(res, "telemetry") else ():
        if key != "t":
            out["tele_" + key] = np.asarray(val)
    out["events"] = np.array([[e.time, e.force] for e in res.events]).reshape(-1, 2)
    return out


def _scn(name: str, duration: float, **changes: Any) -> Any:
    s = pegasus.load_scenario(name) if name != "paper" else pegasus.paper_scenario()
    if changes:
        s = s.replace(**changes)
    return s, duration


def cases() -> dict[str, Any]:
    """name -> a function returning a result."""

    def scenario(name: str, duration: float, controller: str | None = None,
                 mode: str | None = None, **changes: Any) -> Any:
        def run() -> Any:
            s, d = _scn(name, duration, **changes)
            return pegasus.run_scenario(s, controller=controller, mode=mode, duration=d).result
        return run

    def events() -> Any:
        robot = pegasus.load_pegasus()
        wall = pegasus.Wall.paper(x0=0.45, stiffness=1000.0)
        fr = pegasus.DahlFriction.uniform(3, sigma0=0.05, sigma1=10.0, coulomb=0.1)
        return pegasus.simulate(robot, q0=[0.0, 1.2, 1.2], duration=1.0, wall=wall,
                                friction=fr, controller=None, control_rate=1000.0)

    def diverged() -> Any:
        s = pegasus.paper_scenario().replace(**{"controller.beta": [1e7, 1e7, 1e7]})
        try:
            return pegasus.run_scenario(s, controller="smc", mode="full", duration=1.0).result
        except SimulationDiverged as exc:
            return exc.result

    return {
        "paper_output": scenario("paper", 10.0),
        "paper_full": scenario("paper", 3.0, mode="full"),
        "paper_sign": scenario("paper-sign", 2.0),
        "smc": scenario("paper", 2.0, controller="smc"),
        "computed_torque": scenario("paper", 2.0, controller="computed-torque"),
        "pd": scenario("paper", 2.0, controller="pd"),
        "ur5": scenario("ur5", 1.0),
        "panda": scenario("panda", 1.0),
        "noise": scenario("paper", 2.0, **{"disturbances.w0_std_rad": 1e-4}),
        "events": events,
        "diverged": diverged,
    }


def main() -> None:
    what, folder = sys.argv[1], Path(sys.argv[2])
    only = sys.argv[3:]
    folder.mkdir(parents=True, exist_ok=True)
    worst = 0.0
    for name, fn in cases().items():
        if only and name not in only:
            continue
        res = fn()
        arrs = _arrays(res)
        if what == "record":
            np.savez(folder / f"{name}.npz", **arrs)
            print(f"{name}: recorded {len(arrs['t'])} rows, {len(arrs['events'])} events")
            continue
        ref = np.load(folder / f"{name}.npz")
        diffs = []
        for key in ref.files:
            a, b = ref[key], arrs.get(key)
            if b is None or a.shape != b.shape:
                diffs.append(f"{key}: shape {a.shape} vs {None if b is None else b.shape}")
                worst = np.inf
                continue
            with np.errstate(invalid="ignore"):
                d = float(np.nanmax(np.abs(a - b))) if a.size else 0.0
            worst = max(worst, d)
            if d:
                diffs.append(f"{key} {d:.2e}")
        print(f"{name}: {'bit-identical' if not diffs else ', '.join(diffs)}")
    if what == "compare":
        print(f"largest difference {worst:.3e}")


if __name__ == "__main__":
    main()
