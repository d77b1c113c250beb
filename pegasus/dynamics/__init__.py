"""Plant models: the robot over Pinocchio, coordinates, Dahl friction and the wall."""

from pegasus.dynamics.contact import Wall
from pegasus.dynamics.coordinates import CoordinateMap, pegasus_paper_map
from pegasus.dynamics.friction import DahlFriction
from pegasus.dynamics.model import STANDARD_GRAVITY, RobotModel
from pegasus.dynamics.pegasus_arm import (
    TABLE1,
    PegasusParameters,
    load_pegasus,
    paper_tip_position,
    pegasus_urdf_path,
)

__all__ = [
    "STANDARD_GRAVITY",
    "TABLE1",
    "CoordinateMap",
    "DahlFriction",
    "PegasusParameters",
    "RobotModel",
    "Wall",
    "load_pegasus",
    "paper_tip_position",
    "pegasus_paper_map",
    "pegasus_urdf_path",
]
