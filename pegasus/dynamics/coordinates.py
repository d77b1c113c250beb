"""Linear joint-coordinate maps between a model's coordinates and the URDF's.

The paper measures q3 as the *absolute* elevation of link 2, while a URDF chain measures each
joint relative to its parent (notes E5). A constant invertible map T relates the two:

    q_urdf = T q,   v_urdf = T v,   a_urdf = T a.

Power is invariant, tau . v = tau_urdf . v_urdf, so generalized forces map covariantly:

    tau_urdf = T^-T tau,   M = T^T M_urdf T,   C = T^T C_urdf T,   G = T^T G_urdf,
    J = J_urdf T   (any Jacobian with respect to q).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import ParameterError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class CoordinateMap:
    """A constant map q_urdf = T q between a model's coordinates and the URDF's.

    Attributes:
        T: the (n, n) invertible matrix, read-only.
        name: a short label ("urdf" for the identity, "paper" for the Pegasus's).
    """

    T: FloatArray
    name: str = "custom"
    T_inv: FloatArray = field(init=False, repr=False)
    is_identity: bool = field(init=False, repr=False)
    _T_inv_T: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        T = np.array(self.T, dtype=float)
        if T.ndim != 2 or T.shape[0] != T.shape[1]:
            raise ParameterError(f"coordinate map T must be square, got shape {T.shape}")
        if not np.all(np.isfinite(T)):
            raise ParameterError("coordinate map T has non-finite entries")
        cond = np.linalg.cond(T)
        if not np.isfinite(cond) or cond > 1e12:
            raise ParameterError(
                f"coordinate map T is singular (condition number {cond:.3g}); give an "
                "invertible T with q_urdf = T q"
            )
        T.setflags(write=False)
        T_inv = np.linalg.inv(T)
        T_inv.setflags(write=False)
        T_inv_T = np.ascontiguousarray(T_inv.T)
        T_inv_T.setflags(write=False)
        object.__setattr__(self, "T", T)
        object.__setattr__(self, "T_inv", T_inv)
        object.__setattr__(self, "_T_inv_T", T_inv_T)
        object.__setattr__(self, "is_identity", bool(np.array_equal(T, np.eye(len(T)))))

    @classmethod
    def identity(cls, n: int) -> CoordinateMap:
        """The URDF's own coordinates."""
        return cls(np.eye(n), name="urdf")

    @property
    def n(self) -> int:
        """Number of coordinates."""
        return int(self.T.shape[0])

    def to_urdf(self, q: FloatArray) -> FloatArray:
        """q_urdf = T q (also for velocities and accelerations)."""
        return q if self.is_identity else self.T @ q

    def from_urdf(self, q_urdf: FloatArray) -> FloatArray:
        """Q = T^-1 q_urdf (also for velocities and accelerations)."""
        return q_urdf if self.is_identity else self.T_inv @ q_urdf

    def force_to_urdf(self, tau: FloatArray) -> FloatArray:
        """tau_urdf = T^-T tau (generalized forces)."""
        if self.is_identity:
            return tau
        return self._T_inv_T @ tau

    def force_from_urdf(self, tau_urdf: FloatArray) -> FloatArray:
        """Tau = T^T tau_urdf (generalized forces)."""
        return tau_urdf if self.is_identity else self.T.T @ tau_urdf

    def matrix_from_urdf(self, A_urdf: FloatArray) -> FloatArray:
        """T^T A_urdf T for an (n, n) matrix such as M or C."""
        if self.is_identity:
            return A_urdf
        return self.T.T @ A_urdf @ self.T

    def jacobian_from_urdf(self, J_urdf: FloatArray) -> FloatArray:
        """J_urdf T for a (m, n) Jacobian with respect to the coordinates."""
        return J_urdf if self.is_identity else J_urdf @ self.T


def pegasus_paper_map() -> CoordinateMap:
    """The Pegasus map: q_urdf = (q1, q2, q3 - q2) for the paper's absolute q3 (notes E5)."""
    return CoordinateMap(
        np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 1.0]]), name="paper"
    )
