"""The Pegasus arm of the paper: Table 1's parameters and the bundled URDF.

`load_pegasus` returns a `RobotModel` in the paper's coordinates by default: q1 waist yaw about
+z, q2 elevation of link 1, q3 *absolute* elevation of link 2 (notes E5), so that

    x_r = (l1 cos q2 + l2 cos q3) cos q1,
    y_r = (l1 cos q2 + l2 cos q3) sin q1,
    z_r = l1 sin q2 + l2 sin q3.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.dynamics.coordinates import pegasus_paper_map
from pegasus.dynamics.model import STANDARD_GRAVITY, RobotModel, as_vector
from pegasus.errors import ParameterError

FloatArray = NDArray[np.float64]

TIP_FRAME = "spring_tip"


@dataclass(frozen=True)
class PegasusParameters:
    """Table 1 of the paper (SI units). Inertias per notes E8."""

    l1: float = 0.297  # length of link 1 [m]
    l2: float = 0.297  # length of link 2, tool and spring included [m]
    m1: float = 0.38  # mass of link 1 [kg]
    m2: float = 0.34  # mass of link 2 [kg]
    I1: float = 0.000243  # waist inertia about z [kg m^2]
    I2: float = 0.000068  # link 1 central inertia about the axes normal to it [kg m^2]
    I3: float = 0.000015  # link 2 central inertia about the axes normal to it [kg m^2]
    lc1: float = 0.1485  # shoulder to centre of mass of link 1 [m]
    lc2: float = 0.1485  # elbow to centre of mass of link 2 [m]
    g: float = STANDARD_GRAVITY  # [m/s^2]


TABLE1 = PegasusParameters()


def pegasus_urdf_path() -> Path:
    """Path of the bundled ``pegasus.urdf`` (shipped as package data)."""
    try:
        return Path(str(resources.files("pegasus.urdf").joinpath("pegasus.urdf")))
    except ModuleNotFoundError:  # a source checkout on sys.path, not installed
        return Path(__file__).resolve().parents[2] / "urdf" / "pegasus.urdf"


def load_pegasus(coordinates: str = "paper") -> RobotModel:
    """The Pegasus arm of Table 1 with its spring-tip frame ``spring_tip``.

    Args:
        coordinates: "paper" (absolute q3, the default) or "urdf" (relative elbow angle).
    """
    if coordinates not in ("paper", "urdf"):
        raise ParameterError(f"coordinates must be 'paper' or 'urdf', got {coordinates!r}")
    cmap = pegasus_paper_map() if coordinates == "paper" else None
    return RobotModel.from_urdf(
        pegasus_urdf_path(),
        TIP_FRAME,
        coordinates=cmap,
        name="pegasus",
        gravity=TABLE1.g,
    )


def paper_tip_position(q: ArrayLike, p: PegasusParameters = TABLE1) -> FloatArray:
    """The paper's tip position R = (x_r, y_r, z_r) [m] at paper coordinates q, shape (3,)."""
    q1, q2, q3 = as_vector("q", q, 3)
    r = p.l1 * np.cos(q2) + p.l2 * np.cos(q3)
    return np.array([r * np.cos(q1), r * np.sin(q1), p.l1 * np.sin(q2) + p.l2 * np.sin(q3)])
