"""pegasus: robot arms striking a position constraint, simulated and controlled.

A reproduction of "Position/Force control using sliding mode with an H-infinity attenuator to
reduce rebounds in a mechanical system with a position constraint", as a framework for any
URDF. See the README for the ten-line tour.
"""

from pegasus import errors, viz
from pegasus.control.base import Controller, Measurement
from pegasus.disturbances import Sinusoid, WhiteNoise, paper_torque_disturbance
from pegasus.dynamics import (
    CoordinateMap,
    DahlFriction,
    RobotModel,
    Wall,
    load_pegasus,
    pegasus_urdf_path,
)
from pegasus.scenario import Scenario, load_scenario, paper_scenario, run_scenario
from pegasus.simulator import (
    ContactEvent,
    IntegratorOptions,
    SimulationResult,
    simulate,
)

__version__ = "0.1.0"

__all__ = [
    "ContactEvent",
    "Scenario",
    "Controller",
    "CoordinateMap",
    "DahlFriction",
    "IntegratorOptions",
    "Measurement",
    "RobotModel",
    "SimulationResult",
    "Sinusoid",
    "Wall",
    "WhiteNoise",
    "__version__",
    "errors",
    "load_pegasus",
    "load_scenario",
    "paper_scenario",
    "run_scenario",
    "viz",
    "paper_torque_disturbance",
    "pegasus_urdf_path",
    "simulate",
]
