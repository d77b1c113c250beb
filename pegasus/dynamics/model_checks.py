"""Sanity checks of a Pinocchio model's values (SI): masses, inertias, placements, M(q).

The bounds are far beyond any arm and below where the dynamics overflow; a massless subtree
(a singular mass matrix) is rejected with the joint named.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pegasus.errors import (
    ModelError,
)

FloatArray = NDArray[np.float64]

# Sanity bounds of URDF values (SI): far beyond any arm, below where dynamics overflow.
_MAX_MASS = 1e6  # [kg]
_MAX_INERTIA = 1e6  # [kg m^2]
_MAX_LENGTH = 1e3  # [m], offsets of joints and centres of mass


def check_inertias(model: Any) -> None:
    """Finite, non-negative, bounded masses and positive semidefinite inertia tensors."""
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        m = float(inertia.mass)
        Ic = np.array(inertia.inertia)
        link = model.names[j]
        if not np.isfinite(m) or m < 0:
            raise ModelError(f"body of joint {link!r} has mass {m}; masses must be >= 0")
        if not np.all(np.isfinite(Ic)):
            raise ModelError(f"body of joint {link!r} has a non-finite inertia tensor")
        if not (0.0 <= m <= _MAX_MASS and np.abs(Ic).max() <= _MAX_INERTIA):
            raise ModelError(
                f"body of joint {link!r} has mass {m:.6g} kg and largest inertia entry "
                f"{np.abs(Ic).max():.6g} kg m^2; values above {_MAX_MASS:g} kg or "
                f"{_MAX_INERTIA:g} kg m^2 are not a robot arm: check the units"
            )
        eig = np.linalg.eigvalsh(0.5 * (Ic + Ic.T))
        if eig.min() < -1e-12 * max(1.0, abs(eig).max()):
            raise ModelError(
                f"body of joint {link!r} has an inertia tensor that is not positive "
                f"semidefinite (eigenvalues {eig.tolist()}); fix its <inertia> tag"
            )


def check_dynamics(model: Any, data: Any, n: int) -> None:
    """Finite placements, and a finite positive definite M at the neutral configuration.

    A joint that moves no inertia (a massless subtree) makes M singular: the forward
    dynamics would divide by zero, so it is rejected here with the joint named.
    """
    for j in range(1, model.njoints):
        pl = model.jointPlacements[j]
        if not (np.all(np.isfinite(pl.translation)) and np.all(np.isfinite(pl.rotation))):
            raise ModelError(
                f"joint {model.names[j]!r} has a non-finite placement; fix its <origin>"
            )
        lever = np.asarray(model.inertias[j].lever)
        if not np.all(np.isfinite(lever)) or np.abs(lever).max() > _MAX_LENGTH:
            raise ModelError(
                f"body of joint {model.names[j]!r} has centre of mass {lever.tolist()} m; "
                "fix its <inertial><origin>"
            )
    for f in model.frames:
        if not np.all(np.isfinite(f.placement.translation)):
            raise ModelError(f"frame {f.name!r} has a non-finite placement; fix its <origin>")
    q = pin.neutral(model)
    if not np.all(np.isfinite(q)):
        raise ModelError("the model's neutral configuration is not finite; check <limit>")
    M = np.asarray(pin.crba(model, data, q)).reshape(n, n)
    M = np.triu(M) + np.triu(M, 1).T
    if not np.all(np.isfinite(M)):
        raise ModelError("the mass matrix is not finite; check the masses and inertias")
    eig = np.linalg.eigvalsh(M)
    if not eig.min() > 1e-12 * max(float(eig.max()), 1e-300):
        weak = [model.names[j + 1] for j in range(n) if M[j, j] <= 1e-12 * eig.max()]
        which = f" (joint {', '.join(map(repr, weak))} moves no inertia)" if weak else ""
        raise ModelError(
            f"the mass matrix at the neutral configuration is singular{which}; every "
            "movable joint must carry a body with mass or inertia: add an <inertial> to "
            "its child link or make the joint fixed"
        )
