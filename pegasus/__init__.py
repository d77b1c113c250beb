"""pegasus: robot arms striking a position constraint, simulated and controlled.

A reproduction of "Position/Force control using sliding mode with an H-infinity attenuator to
reduce rebounds in a mechanical system with a position constraint", as a framework for any
URDF. See the README for the ten-line tour.
"""

from pegasus._blas import limit_blas_threads

limit_blas_threads()

from pegasus import errors, viz  # noqa: E402
from pegasus._version import __version__  # noqa: E402
from pegasus.control.base import Controller, Measurement  # noqa: E402
from pegasus.disturbances import Sinusoid, WhiteNoise, paper_torque_disturbance  # noqa: E402
from pegasus.dynamics import (  # noqa: E402
    CoordinateMap,
    DahlFriction,
    RobotModel,
    Wall,
    load_pegasus,
    pegasus_urdf_path,
)
from pegasus.dynamics.force_sensor import ForceSensorSpec  # noqa: E402
from pegasus.results import load_result  # noqa: E402
from pegasus.scenario import Scenario, load_scenario, paper_scenario, run_scenario  # noqa: E402
from pegasus.simulator import (  # noqa: E402
    ContactEvent,
    IntegratorOptions,
    SimulationResult,
    simulate,
)

__all__ = [
    "ContactEvent",
    "Scenario",
    "Controller",
    "CoordinateMap",
    "DahlFriction",
    "ForceSensorSpec",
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
    "load_result",
    "load_scenario",
    "paper_scenario",
    "run_scenario",
    "viz",
    "paper_torque_disturbance",
    "pegasus_urdf_path",
    "simulate",
]
