"""The H-infinity design model: the standard plant (29) and its two builders.

:class:`HinfPlant` holds (A, B1, B2, C1, D12, C2, D21) of eq (29) with D11 = 0 and D22 = 0;
:func:`reduced_design_model` builds the well-posed 6-state (x2, x3) design of notes E32 and
:func:`paper_full_plant` the paper's literal 12-state plant (26)-(30) with f1 corrected (E28).
States, inputs and outputs are in rad, rad/s and N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import (
    OptionalDependencyMissing,
    ParameterError,
    ShapeError,
)

if TYPE_CHECKING:  # pragma: no cover
    import control

FloatArray = NDArray[np.float64]

__all__ = [
    "HinfPlant",
    "paper_full_plant",
    "reduced_design_model",
]


def _frozen(a: ArrayLike) -> FloatArray:
    arr = np.array(a, dtype=float, copy=True)
    arr.setflags(write=False)
    return arr


def _matrix(name: str, a: ArrayLike) -> FloatArray:
    arr = np.array(a, dtype=float, copy=True)
    if arr.ndim != 2:
        raise ShapeError(f"{name} must be a 2-D matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name} has non-finite entries; pass a finite matrix")
    arr.setflags(write=False)
    return arr


def _min_eig_sym(m: FloatArray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (m + m.T)).min())


def _abscissa(m: FloatArray) -> float:
    return float(np.linalg.eigvals(m).real.max())


@dataclass(frozen=True, eq=False)
class HinfPlant:
    """Standard H-infinity plant of eq (29) with D11 = 0 and D22 = 0.

    x' = A x + B1 w + B2 u,  z = C1 x + D12 u,  y = C2 x + D21 w.

    Attributes:
        A: state matrix, shape (n, n) (the paper's A1 of eq 30).
        B1: disturbance input matrix, shape (n, n_w).
        B2: control input matrix, shape (n, n_u).
        C1: controlled-output matrix, shape (n_z, n).
        D12: feedthrough u -> z, shape (n_z, n_u).
        C2: measurement matrix, shape (n_y, n).
        D21: feedthrough w -> y, shape (n_y, n_w).
        rho: the weight of eq (21) if the plant came from a builder, else None.
        state_names: optional names of the n states, used in error messages.

    Raises:
        ShapeError: if a matrix is not 2-D, not finite or has inconsistent dimensions.
    """

    A: FloatArray
    B1: FloatArray
    B2: FloatArray
    C1: FloatArray
    D12: FloatArray
    C2: FloatArray
    D21: FloatArray
    rho: float | None = None
    state_names: tuple[str, ...] | None = field(default=None)

    def __post_init__(self) -> None:
        for name in ("A", "B1", "B2", "C1", "D12", "C2", "D21"):
            object.__setattr__(self, name, _matrix(name, getattr(self, name)))
        n = self.A.shape[0]
        n_w, n_u = self.B1.shape[1], self.B2.shape[1]
        n_z, n_y = self.C1.shape[0], self.C2.shape[0]
        expected = {
            "A": (n, n),
            "B1": (n, n_w),
            "B2": (n, n_u),
            "C1": (n_z, n),
            "D12": (n_z, n_u),
            "C2": (n_y, n),
            "D21": (n_y, n_w),
        }
        for name, shape in expected.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ShapeError(
                    f"{name} has shape {got}; expected {shape} for n={n} states, "
                    f"n_w={n_w}, n_u={n_u}, n_z={n_z}, n_y={n_y}"
                )
        if min(n, n_w, n_u, n_z, n_y) == 0:
            raise ShapeError("every dimension of the plant must be >= 1")
        if self.state_names is not None:
            names = tuple(str(s) for s in self.state_names)
            if len(names) != n:
                raise ShapeError(
                    f"state_names has {len(names)} entries; give one per state ({n})"
                )
            object.__setattr__(self, "state_names", names)
        if self.rho is not None:
            object.__setattr__(self, "rho", float(self.rho))

    @property
    def n_states(self) -> int:
        """Number of states n."""
        return int(self.A.shape[0])

    @property
    def n_w(self) -> int:
        """Number of disturbance inputs."""
        return int(self.B1.shape[1])

    @property
    def n_u(self) -> int:
        """Number of control inputs."""
        return int(self.B2.shape[1])

    @property
    def n_z(self) -> int:
        """Number of controlled outputs."""
        return int(self.C1.shape[0])

    @property
    def n_y(self) -> int:
        """Number of measured outputs."""
        return int(self.C2.shape[0])

    def names(self) -> tuple[str, ...]:
        """State names (``x[i]`` if none were given)."""
        if self.state_names is not None:
            return self.state_names
        return tuple(f"x[{i}]" for i in range(self.n_states))

    def to_statespace(self) -> control.StateSpace:
        """The plant as a ``control.StateSpace`` with inputs [w; u] and outputs [z; y].

        Returns:
            ``StateSpace(A, [B1 B2], [C1; C2], [[0, D12], [D21, 0]])``.

        Raises:
            OptionalDependencyMissing: if python-control is not installed.
        """
        try:
            import control as ct
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise OptionalDependencyMissing(
                "python-control is needed for to_statespace(); install it with "
                "pip install 'pegasus[test]' or pip install control"
            ) from exc
        b = np.hstack([self.B1, self.B2])
        c = np.vstack([self.C1, self.C2])
        d = np.block(
            [
                [np.zeros((self.n_z, self.n_w)), self.D12],
                [self.D21, np.zeros((self.n_y, self.n_u))],
            ]
        )
        return ct.ss(np.array(self.A), b, c, d)


def _positive_vector(name: str, value: ArrayLike, n: int | None) -> FloatArray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1:
        raise ParameterError(f"{name} must be a 1-D array (one entry per joint)")
    if n is not None and arr.size != n:
        raise ParameterError(f"{name} has {arr.size} entries; give one per joint ({n})")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ParameterError(f"{name} must be finite and > 0, got {arr.tolist()}")
    return arr


def _check_minv(inverse_mass_matrix: ArrayLike, n: int) -> FloatArray:
    minv = np.asarray(inverse_mass_matrix, dtype=float)
    if minv.shape != (n, n):
        raise ParameterError(
            f"inverse_mass_matrix must have shape ({n}, {n}) (M(q_d)^-1), got "
            f"{minv.shape}"
        )
    if not np.all(np.isfinite(minv)):
        raise ParameterError("inverse_mass_matrix has non-finite entries")
    scale = max(1.0, float(np.abs(minv).max()))
    if not np.allclose(minv, minv.T, rtol=0.0, atol=1e-10 * scale):
        raise ParameterError(
            "inverse_mass_matrix must be symmetric; pass M(q_d)^-1, e.g. "
            "np.linalg.inv(M) symmetrised as 0.5 (Minv + Minv.T)"
        )
    minv = 0.5 * (minv + minv.T)
    if np.linalg.eigvalsh(minv).min() <= 0:
        raise ParameterError(
            "inverse_mass_matrix must be positive definite (it is M(q_d)^-1); check "
            "the mass matrix and that you passed its inverse"
        )
    return minv


def _check_rho(rho: float) -> float:
    r = float(rho)
    if not math.isfinite(r) or r <= 0:
        raise ParameterError(f"rho (weight of eq 21) must be finite and > 0, got {rho}")
    return r


def reduced_design_model(
    nu: ArrayLike, mu: ArrayLike, inverse_mass_matrix: ArrayLike, rho: float
) -> HinfPlant:
    """The well-posed (x2, x3) H-infinity design model of notes E32.

    States x = [x2; x3] (position error [rad], velocity [rad/s]), shape (2n,);
    w = [w0; w1] (measurement noise [rad], torque disturbance [N m]), shape (2n,);
    u = u_inf [rad/s^2], shape (n,); z = [u_inf; rho x2] (eq 21, E24), shape (2n,);
    y = x2 + w0 (eq 22, E25), shape (n,).

    A = [[0, I], [-diag(nu), -diag(mu)]] (eq 18 with E28), B1 = [[0, 0], [0, M^-1]],
    B2 = [0; I], C1 = [[0, 0], [rho I, 0]], D12 = [I; 0], C2 = [I, 0], D21 = [I, 0].

    Args:
        nu: surface gains nu_i > 0 [1/s^2], shape (n,).
        mu: surface gains mu_i > 0 [1/s], shape (n,).
        inverse_mass_matrix: M(q_d)^-1, symmetric positive definite, shape (n, n).
        rho: weight rho > 0 on x2 in z (eq 21).

    Returns:
        The 2n-state plant.

    Raises:
        ParameterError: for non-positive gains or rho, or a non-SPD inverse mass matrix.
    """
    nu_v = _positive_vector("nu", nu, None)
    n = nu_v.size
    mu_v = _positive_vector("mu", mu, n)
    minv = _check_minv(inverse_mass_matrix, n)
    r = _check_rho(rho)
    eye, zero = np.eye(n), np.zeros((n, n))
    a = np.block([[zero, eye], [-np.diag(nu_v), -np.diag(mu_v)]])
    b1 = np.block([[zero, zero], [zero, minv]])
    b2 = np.vstack([zero, eye])
    c1 = np.block([[zero, zero], [r * eye, zero]])
    d12 = np.vstack([eye, zero])
    c2 = np.hstack([eye, zero])
    d21 = np.hstack([eye, zero])
    names = tuple(f"x2[{i}]" for i in range(n)) + tuple(f"x3[{i}]" for i in range(n))
    return HinfPlant(a, b1, b2, c1, d12, c2, d21, rho=r, state_names=names)


def paper_full_plant(
    nu: ArrayLike,
    mu: ArrayLike,
    sigma1: ArrayLike,
    inverse_mass_matrix: ArrayLike,
    rho: float,
) -> HinfPlant:
    """The paper's literal 4n-state plant (x1, x2, x3, x4) of eqs (26)-(30).

    f1 is corrected to [x2; x3; -nu x2 - mu x3; sigma1 x3] (E28); w = [w0; w1; w2]
    (shape (3n,)), g1(0) = [[0,0,0],[0,0,0],[0,M^-1,0],[0,0,I]], g2 = [0;0;I;0],
    C1 = rho [0, I, 0, 0] stacked under zeros (z = [u_inf; rho x2]), D12 = [I; 0],
    C2 = [0, I, 0, 0], D21 = [I, 0, 0] (dimensions of E29). This plant is neither
    stabilisable (x4 - sigma1 x2 is uncontrollable at s = 0) nor detectable (x1, x4),
    so no gamma solves (31)-(32) (E31); it exists to show why.

    Args:
        nu: surface gains nu_i > 0 [1/s^2], shape (n,).
        mu: surface gains mu_i > 0 [1/s], shape (n,).
        sigma1: Dahl stiffness sigma1_i > 0 [N m/rad], shape (n,).
        inverse_mass_matrix: M(q_d)^-1, symmetric positive definite, shape (n, n).
        rho: weight rho > 0 of eq (21).

    Returns:
        The 4n-state plant.

    Raises:
        ParameterError: for invalid gains, rho or mass matrix.
    """
    nu_v = _positive_vector("nu", nu, None)
    n = nu_v.size
    mu_v = _positive_vector("mu", mu, n)
    s1 = _positive_vector("sigma1", sigma1, n)
    minv = _check_minv(inverse_mass_matrix, n)
    r = _check_rho(rho)
    eye, zero = np.eye(n), np.zeros((n, n))
    a = np.block(
        [
            [zero, eye, zero, zero],
            [zero, zero, eye, zero],
            [zero, -np.diag(nu_v), -np.diag(mu_v), zero],
            [zero, zero, np.diag(s1), zero],
        ]
    )
    b1 = np.block(
        [
            [zero, zero, zero],
            [zero, zero, zero],
            [zero, minv, zero],
            [zero, zero, eye],
        ]
    )
    b2 = np.vstack([zero, zero, eye, zero])
    c1 = np.block([[zero, zero, zero, zero], [zero, r * eye, zero, zero]])
    d12 = np.vstack([eye, zero])
    c2 = np.hstack([zero, eye, zero, zero])
    d21 = np.hstack([eye, zero, zero])
    names = tuple(f"x{k}[{i}]" for k in (1, 2, 3, 4) for i in range(n))
    return HinfPlant(a, b1, b2, c1, d12, c2, d21, rho=r, state_names=names)
