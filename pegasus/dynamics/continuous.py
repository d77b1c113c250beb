"""Continuous joints: an angle in pegasus's state, (cos, sin) in Pinocchio's configuration.

Pinocchio represents a continuous (unbounded revolute) joint by a unit complex number, two
configuration entries (cos theta, sin theta) for one velocity: nq > nv. pegasus keeps one
angle per joint in its state (q, v, z all have n = nv entries), so the friction, the laws,
the integrator and the compiled kernels treat a continuous joint as a revolute joint without
limits; `ConfigurationMap` converts at the Pinocchio calls. Other joints with nq != nv
(spherical, free-flyer, planar) are not arm joints and stay unsupported
(`unsupported_joints`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def is_continuous(joint: Any) -> bool:
    """True for a Pinocchio joint with a unit-complex configuration (nq = 2, nv = 1)."""
    return int(joint.nq) == 2 and int(joint.nv) == 1


def unsupported_joints(model: Any) -> list[str]:
    """Joints with nq != nv that are not continuous (name: type)."""
    return [
        f"{model.names[j]} ({model.joints[j].shortname()})"
        for j in range(1, model.njoints)
        if model.joints[j].nq != model.joints[j].nv and not is_continuous(model.joints[j])
    ]


class ConfigurationMap:
    """Angles of the n joints (URDF coordinates) <-> Pinocchio's configuration of nq entries.

    For a model without continuous joints both are the same vector (`to_pin` returns its
    argument).
    """

    def __init__(self, model: Any) -> None:
        self.nq, self.nv = int(model.nq), int(model.nv)
        self.trivial = self.nq == self.nv
        sq, sv, cq, cv = [], [], [], []
        for j in range(1, model.njoints):
            jm = model.joints[j]
            if is_continuous(jm):
                cq.append(jm.idx_q)
                cv.append(jm.idx_v)
            else:
                sq += list(range(jm.idx_q, jm.idx_q + jm.nq))
                sv += list(range(jm.idx_v, jm.idx_v + jm.nv))
        self.simple_q = np.array(sq, dtype=np.int64)
        self.simple_v = np.array(sv, dtype=np.int64)
        self.cont_q = np.array(cq, dtype=np.int64)
        self.cont_v = np.array(cv, dtype=np.int64)

    @property
    def continuous(self) -> list[int]:
        """Coordinate indices (into the n angles) of the continuous joints."""
        return [int(i) for i in self.cont_v]

    def to_pin(self, q: FloatArray) -> FloatArray:
        """Pinocchio's configuration, shape (nq,), of n joint angles/positions."""
        if self.trivial:
            return q
        out = np.empty(self.nq)
        out[self.simple_q] = q[self.simple_v]
        theta = q[self.cont_v]
        out[self.cont_q] = np.cos(theta)
        out[self.cont_q + 1] = np.sin(theta)
        return out

    def from_pin(self, q_pin: FloatArray) -> FloatArray:
        """The n joint angles/positions of a Pinocchio configuration, shape (nq,)."""
        q_pin = np.asarray(q_pin, dtype=float)
        if self.trivial:
            return q_pin
        out = np.empty(self.nv)
        out[self.simple_v] = q_pin[self.simple_q]
        out[self.cont_v] = [
            math.atan2(float(q_pin[i + 1]), float(q_pin[i])) for i in self.cont_q
        ]
        return out
