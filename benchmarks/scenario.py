"""The paper's closed loop, built directly (shared by the benchmark scripts)."""

from __future__ import annotations

from typing import Any

import numpy as np

import pegasus
from pegasus.control.hinf import hinf_synthesis, reduced_design_model
from pegasus.control.reference import pegasus_desired_configuration
from pegasus.control.sliding_mode import SlidingModeController, SlidingModeGains
from pegasus.observer.hinf_observer import HinfObserver

_CACHE: dict[str, Any] = {}


def parts() -> dict[str, Any]:
    if not _CACHE:
        r = pegasus.load_pegasus()
        wall = pegasus.Wall.paper(0.45, 1000.0)
        qd = pegasus_desired_configuration(25.0, wall)
        fr = pegasus.DahlFriction((0.05, 0.05, 0.02), (10.0, 10.0, 5.0), (0.1, 0.1, 0.05))
        g = SlidingModeGains.table2()
        q0 = np.radians([22.5, 45, 45])
        syn = hinf_synthesis(
            reduced_design_model(g.nu, g.mu, np.linalg.inv(r.mass_matrix(qd)), 100.0)
        )
        _CACHE.update(robot=r, wall=wall, qd=qd, friction=fr, gains=g, q0=q0, syn=syn)
    return _CACHE


def controller(mode: str = "output") -> SlidingModeController:
    p = parts()
    return SlidingModeController(
        p["robot"], p["qd"], p["gains"], wall=p["wall"], friction=p["friction"], mode=mode,
        attenuator=HinfObserver(p["syn"], p["qd"], 1e-3),
    )


def run(mode: str = "output", duration: float = 10.0, **kw: Any) -> pegasus.SimulationResult:
    p = parts()
    return pegasus.simulate(
        p["robot"], q0=p["q0"], duration=duration, wall=p["wall"], friction=p["friction"],
        controller=controller(mode), control_rate=1000.0,
        torque_disturbance=pegasus.paper_torque_disturbance(), **kw,
    )
