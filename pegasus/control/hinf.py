"""Linear H-infinity synthesis for the attenuator u_inf of eqs (29)-(36).

The paper designs u_inf for the linearisation (29)-(30) of the sliding dynamics (18)
with the two Riccati equations (31)-(32) (and their epsilon-perturbed forms (33)-(34)),
then realises the central controller (35)-(36). This module provides:

* :class:`HinfPlant`: the standard plant (29) with D11 = 0 and D22 = 0, in the
  normalised form the paper's formulas assume (D12^T C1 = 0, D12^T D12 = I,
  B1 D21^T = 0, D21 D21^T = I; notes E29).
* :func:`reduced_design_model`: the well-posed 6-state (x2, x3) design of notes E32 (the
  recommended one) and :func:`paper_full_plant`: the paper's literal 12-state plant
  (26)-(30) with f1 corrected (E28). The latter is neither stabilisable nor detectable
  (E31), so :func:`hinf_synthesis` rejects it with an explanation.
* :func:`pbh_report`: Popov-Belevitch-Hautus tests listing the offending modes.
* :func:`hinf_synthesis`: gamma_min by bisection on the DGKF conditions, then P_eps
  (eq 33) and Z_eps (eq 34, with the transposition typos of the paper corrected, notes
  E33: B1 B1^T and C2^T C2), the A1/A2 stability checks and the central controller.
* :func:`hinf_norm`: the H-infinity norm of a stable state-space system by the
  Bruinsma-Steinbuch / Boyd-Balakrishnan Hamiltonian iteration.

All matrices are float64 numpy arrays; states, inputs and outputs are in the units of
the design model (rad, rad/s, N m, see :func:`reduced_design_model`).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import (
    HinfInfeasible,
    OptionalDependencyMissing,
    ParameterError,
    ShapeError,
)

if TYPE_CHECKING:  # pragma: no cover
    import control

FloatArray = NDArray[np.float64]

__all__ = [
    "HinfPlant",
    "HinfSynthesis",
    "PbhMode",
    "PbhReport",
    "hinf_norm",
    "hinf_synthesis",
    "paper_full_plant",
    "pbh_report",
    "reduced_design_model",
]

#: Relative residual accepted for a Riccati solution inside the gamma bisection.
RICCATI_RTOL = 1e-7
#: Largest gamma tried when bracketing gamma_min from above.
GAMMA_MAX = 1e12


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


# --------------------------------------------------------------------------------
# Plant
# --------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------
# PBH tests
# --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PbhMode:
    """One uncontrollable or undetectable mode found by a PBH rank test.

    Attributes:
        eigenvalue: the eigenvalue lambda of A (complex).
        rank: rank of [A - lambda I, B2] (or of [A - lambda I; C2]).
        directions: the left null vectors (uncontrollable) or right null vectors
            (unobservable), one per column, shape (n, k).
        states: names of the states with a significant weight (>= 1e-3 of the
            largest) in the directions.
    """

    eigenvalue: complex
    rank: int
    directions: NDArray[np.complex128]
    states: tuple[str, ...]

    def describe(self) -> str:
        """One-line human-readable description."""
        lam = self.eigenvalue
        lam_s = f"{lam.real:.6g}" if abs(lam.imag) < 1e-12 else f"{lam:.6g}"
        return f"lambda = {lam_s} (rank {self.rank}, involves {', '.join(self.states)})"


@dataclass(frozen=True, eq=False)
class PbhReport:
    """Result of :func:`pbh_report`: modes with Re(lambda) >= 0 that fail PBH.

    Attributes:
        n_states: number of states n.
        uncontrollable: modes with rank [A - lambda I, B2] < n.
        undetectable: modes with rank [A - lambda I; C2] < n.
    """

    n_states: int
    uncontrollable: tuple[PbhMode, ...]
    undetectable: tuple[PbhMode, ...]

    @property
    def stabilizable(self) -> bool:
        """True if (A, B2) is stabilisable."""
        return not self.uncontrollable

    @property
    def detectable(self) -> bool:
        """True if (C2, A) is detectable."""
        return not self.undetectable

    def summary(self) -> str:
        """Human-readable summary of the failing modes."""
        parts: list[str] = []
        if self.uncontrollable:
            parts.append(
                "uncontrollable from u (rank [A - lambda I, B2] < "
                f"{self.n_states}): "
                + "; ".join(m.describe() for m in self.uncontrollable)
            )
        if self.undetectable:
            parts.append(
                "unobservable from y (rank [A - lambda I; C2] < "
                f"{self.n_states}): "
                + "; ".join(m.describe() for m in self.undetectable)
            )
        return " | ".join(parts) if parts else "stabilisable and detectable"


def _cluster_eigenvalues(a: FloatArray, tol: float) -> list[complex]:
    out: list[complex] = []
    for lam in np.linalg.eigvals(a):
        if not any(abs(lam - c) <= tol for c in out):
            out.append(complex(lam))
    return out


def _state_list(names: Sequence[str], vecs: NDArray[np.complex128]) -> tuple[str, ...]:
    weight = np.abs(vecs).max(axis=1)
    if weight.max() == 0:
        return ()
    return tuple(names[int(i)] for i in np.nonzero(weight >= 1e-3 * weight.max())[0])


def _pbh_modes(
    a: FloatArray,
    m: FloatArray,
    names: Sequence[str],
    *,
    left: bool,
    re_min: float,
) -> tuple[PbhMode, ...]:
    """PBH test of [A - lam I, m] (left=True) or [A - lam I; m] (left=False)."""
    n = a.shape[0]
    scale = max(1.0, float(np.linalg.norm(a, 2)), float(np.linalg.norm(m, 2)))
    tol = 1e-9 * scale
    modes: list[PbhMode] = []
    for lam in _cluster_eigenvalues(a, 1e-7 * scale):
        if lam.real < re_min:
            continue
        shifted = a - lam * np.eye(n)
        mat = np.hstack([shifted, m]) if left else np.vstack([shifted, m])
        u, s, vh = np.linalg.svd(mat)
        rank = int(np.sum(s > tol * max(1.0, s[0] / scale)))
        if rank < n:
            vecs = u[:, rank:] if left else vh[rank:, :].conj().T
            modes.append(PbhMode(lam, rank, vecs, _state_list(names, vecs)))
    return tuple(modes)


def pbh_report(plant: HinfPlant, *, re_min: float | None = None) -> PbhReport:
    """PBH tests: stabilisability of (A, B2) and detectability of (C2, A).

    Args:
        plant: the plant.
        re_min: only eigenvalues with Re(lambda) >= re_min are tested; default
            -1e-8 max(1, ||A||) (the closed right half-plane, with round-off slack).

    Returns:
        A :class:`PbhReport` with the failing modes and their eigen-directions.
    """
    scale = max(1.0, float(np.linalg.norm(plant.A, 2)))
    rmin = -1e-8 * scale if re_min is None else float(re_min)
    names = plant.names()
    unc = _pbh_modes(plant.A, plant.B2, names, left=True, re_min=rmin)
    und = _pbh_modes(plant.A, plant.C2, names, left=False, re_min=rmin)
    return PbhReport(plant.n_states, unc, und)


# --------------------------------------------------------------------------------
# Riccati solutions
# --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Care:
    """A verified stabilising solution of a^T X + X a - X b r^-1 b^T X + q = 0."""

    x: FloatArray
    residual: float
    min_eig: float
    abscissa: float


def _care(
    a: FloatArray, b: FloatArray, q: FloatArray, r: FloatArray, *, check: bool = True
) -> _Care | None:
    """Solve and verify a CARE; None if no stabilising PSD solution was found."""
    try:
        x = sla.solve_continuous_are(a, b, q, r)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(x)):
        return None
    x = 0.5 * (x + x.T)
    g = b @ np.linalg.solve(r, b.T)
    res = a.T @ x + x @ a - x @ g @ x + q
    scale = (
        2 * np.linalg.norm(a, 2) * np.linalg.norm(x, 2)
        + np.linalg.norm(x, 2) ** 2 * np.linalg.norm(g, 2)
        + np.linalg.norm(q, 2)
    )
    rel = float(np.linalg.norm(res, 2) / max(scale, np.finfo(float).tiny))
    min_eig = _min_eig_sym(x)
    absc = _abscissa(a - g @ x)
    if check:
        xnorm = max(1.0, float(np.linalg.norm(x, 2)))
        if rel > RICCATI_RTOL or absc >= 0 or min_eig < -1e-9 * xnorm:
            return None
    return _Care(x, rel, min_eig, absc)


def _x_riccati(
    plant: HinfPlant, gamma: float, epsilon: float = 0.0, *, check: bool = True
) -> _Care | None:
    """Eq (31)/(33): P A + A^T P + C1^T C1 + P (B1 B1^T/g^2 - B2 B2^T) P + eps I = 0."""
    b = np.hstack([plant.B1, plant.B2])
    r = sla.block_diag(-(gamma**2) * np.eye(plant.n_w), np.eye(plant.n_u))
    q = plant.C1.T @ plant.C1 + epsilon * np.eye(plant.n_states)
    return _care(plant.A, b, q, r, check=check)


def _y_riccati(plant: HinfPlant, gamma: float, *, check: bool = True) -> _Care | None:
    """DGKF filter Riccati: A Y + Y A^T + B1 B1^T - Y (C2^T C2 - C1^T C1/g^2) Y = 0."""
    b = np.hstack([plant.C1.T, plant.C2.T])
    r = sla.block_diag(-(gamma**2) * np.eye(plant.n_z), np.eye(plant.n_y))
    return _care(plant.A.T, b, plant.B1 @ plant.B1.T, r, check=check)


def _z_riccati(
    plant: HinfPlant, gamma: float, p: FloatArray, epsilon: float = 0.0
) -> tuple[_Care | None, FloatArray]:
    """Corrected eq (32) / (34) (notes E33).

    A_t Z + Z A_t^T + B1 B1^T + Z (P B2 B2^T P/g^2 - C2^T C2) Z + eps I = 0 with
    A_t = A + B1 B1^T P/g^2. Returns the solution (or None) and A_t.
    """
    at = plant.A + plant.B1 @ plant.B1.T @ p / gamma**2
    b = np.hstack([p @ plant.B2, plant.C2.T])
    r = sla.block_diag(-(gamma**2) * np.eye(plant.n_u), np.eye(plant.n_y))
    q = plant.B1 @ plant.B1.T + epsilon * np.eye(plant.n_states)
    return _care(at.T, b, q, r), at


def _feasible(plant: HinfPlant, gamma: float) -> bool:
    """DGKF conditions at gamma: stabilising X >= 0, Y >= 0 and rho(XY) < gamma^2."""
    xs = _x_riccati(plant, gamma)
    if xs is None:
        return False
    ys = _y_riccati(plant, gamma)
    if ys is None:
        return False
    return bool(np.abs(np.linalg.eigvals(xs.x @ ys.x)).max() < gamma**2)


def _regularity_problems(plant: HinfPlant) -> list[str]:
    """Rank and normalisation conditions of the simplified DGKF formulas (E29)."""
    out: list[str] = []
    n = plant.n_states
    tol = 1e-9
    if np.linalg.matrix_rank(plant.D12) < plant.n_u:
        out.append("D12 must have full column rank (every u must be penalised in z)")
    if np.linalg.matrix_rank(plant.D21) < plant.n_y:
        out.append("D21 must have full row rank (every measurement must be noisy)")
    checks = [
        ("D12^T C1 = 0", plant.D12.T @ plant.C1),
        ("D12^T D12 = I", plant.D12.T @ plant.D12 - np.eye(plant.n_u)),
        ("B1 D21^T = 0", plant.B1 @ plant.D21.T),
        ("D21 D21^T = I", plant.D21 @ plant.D21.T - np.eye(plant.n_y)),
    ]
    for label, mat in checks:
        if np.abs(mat).max(initial=0.0) > tol:
            out.append(
                f"normalisation {label} does not hold (the formulas (31)-(36) assume "
                "it); rescale u and y or build the plant with reduced_design_model"
            )
    # With the normalisation, rank [[A - jwI, B2], [C1, D12]] = n + n_u for all w iff
    # (C1, A) has no unobservable mode on the imaginary axis; dually for (A, B1).
    names = plant.names()
    scale = max(1.0, float(np.linalg.norm(plant.A, 2)))
    for lam in _cluster_eigenvalues(plant.A, 1e-7 * scale):
        if abs(lam.real) > 1e-8 * scale:
            continue
        sh = plant.A - lam * np.eye(n)
        for left, m, label in (
            (False, plant.C1, "rank [[A - jwI, B2], [C1, D12]] < n + n_u"),
            (True, plant.B1, "rank [[A - jwI, B1], [C2, D21]] < n + n_y"),
        ):
            mat = np.hstack([sh, m]) if left else np.vstack([sh, m])
            u, s, vh = np.linalg.svd(mat)
            rank = int(np.sum(s > 1e-9 * max(1.0, s[0])))
            if rank < n:
                vecs = u[:, rank:] if left else vh[rank:, :].conj().T
                what = "not reached by w" if left else "invisible in z"
                out.append(
                    f"{label} at w = {lam.imag:.6g}: the mode lambda = {lam:.6g} is "
                    f"{what} (involves {', '.join(_state_list(names, vecs))})"
                )
    return out


# --------------------------------------------------------------------------------
# H-infinity norm
# --------------------------------------------------------------------------------


def _sigma_max(
    a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray, w: float
) -> float:
    n = a.shape[0]
    g = c @ np.linalg.solve(1j * w * np.eye(n) - a, b) + d
    return float(np.linalg.svd(g, compute_uv=False)[0])


def hinf_norm(
    a: ArrayLike,
    b: ArrayLike,
    c: ArrayLike,
    d: ArrayLike | None = None,
    *,
    rtol: float = 1e-6,
    max_iter: int = 100,
) -> float:
    """H-infinity norm of a continuous-time state-space system (A, B, C, D).

    Two-step method of Bruinsma and Steinbuch (1990), a refinement of Boyd and
    Balakrishnan (1990): a lower bound from the peak over a frequency grid (0, the
    pole magnitudes and a log sweep), then repeated tests gamma = (1 + 2 rtol) gamma_lb:
    the imaginary-axis eigenvalues j w_k of the Hamiltonian

        H(g) = [[A + B R^-1 D^T C, B R^-1 B^T], [-C^T (I + D R^-1 D^T) C,
                 -(A + B R^-1 D^T C)^T]],  R = g^2 I - D^T D,

    bound the frequency intervals where sigma_max(G(jw)) > g; the peak is searched at
    their midpoints. With no imaginary eigenvalue, gamma_lb <= ||G||_inf < gamma.

    Args:
        a: state matrix, shape (n, n); must be Hurwitz.
        b: input matrix, shape (n, m).
        c: output matrix, shape (p, n).
        d: feedthrough, shape (p, m), or None for zero.
        rtol: relative accuracy of the result.
        max_iter: maximum number of Hamiltonian iterations.

    Returns:
        ||G||_inf (float), accurate to about ``rtol`` relative; ``inf`` if A is not
        Hurwitz.

    Raises:
        ShapeError: for inconsistent shapes.
        ParameterError: for rtol outside (0, 0.1).
    """
    a_ = _matrix("a", a)
    b_ = _matrix("b", b)
    c_ = _matrix("c", c)
    n = a_.shape[0]
    if a_.shape != (n, n) or b_.shape[0] != n or c_.shape[1] != n:
        raise ShapeError(
            f"inconsistent shapes a {a_.shape}, b {b_.shape}, c {c_.shape}; expected "
            "(n, n), (n, m), (p, n)"
        )
    p, m = c_.shape[0], b_.shape[1]
    d_ = np.zeros((p, m)) if d is None else _matrix("d", d)
    if d_.shape != (p, m):
        raise ShapeError(f"d has shape {d_.shape}; expected {(p, m)}")
    if not 0 < rtol < 0.1:
        raise ParameterError(f"rtol must be in (0, 0.1), got {rtol}")
    poles = np.linalg.eigvals(a_)
    if poles.real.max() >= 0:
        return math.inf
    # Step 1: lower bound from a frequency grid.
    wmax = max(1.0, float(np.abs(poles).max()))
    wmin = max(1e-6, float(np.abs(poles).min()))
    grid = np.concatenate(
        [
            [0.0],
            np.abs(poles.imag),
            np.abs(poles),
            np.geomspace(wmin / 100, wmax * 100, 200),
        ]
    )
    vals = [_sigma_max(a_, b_, c_, d_, float(w)) for w in grid]
    g_lb = max(max(vals), float(np.linalg.svd(d_, compute_uv=False)[0]))
    if g_lb == 0.0:
        return 0.0
    # Step 2: Hamiltonian iteration.
    for _ in range(max_iter):
        g = (1 + 2 * rtol) * g_lb
        r = g**2 * np.eye(m) - d_.T @ d_
        rinv = np.linalg.inv(r)
        ae = a_ + b_ @ rinv @ d_.T @ c_
        h = np.block(
            [
                [ae, b_ @ rinv @ b_.T],
                [-c_.T @ (np.eye(p) + d_ @ rinv @ d_.T) @ c_, -ae.T],
            ]
        )
        ev = np.linalg.eigvals(h)
        hscale = max(1.0, float(np.linalg.norm(h, 1)))
        imag = np.sort(
            np.unique(
                np.round(
                    ev.imag[(np.abs(ev.real) < 1e-8 * hscale) & (ev.imag >= 0)], 12
                )
            )
        )
        if imag.size == 0:
            return float(g_lb * (1 + rtol))
        cand = [float(w) for w in imag]
        if imag.size >= 2:
            cand += [float(w) for w in 0.5 * (imag[:-1] + imag[1:])]
        new = max(_sigma_max(a_, b_, c_, d_, w) for w in cand)
        if new <= g_lb * (1 + 1e-12):
            # The crossings came from round-off; the grid bound is within tolerance.
            return float(g_lb * (1 + rtol))
        g_lb = new
    return float(g_lb * (1 + rtol))


# --------------------------------------------------------------------------------
# Synthesis
# --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class HinfSynthesis:
    """Result of :func:`hinf_synthesis`: P_eps, Z_eps and the controller (35)-(36).

    The controller is xi' = Ak xi + Bk y, u_inf = Ck xi with
    Ak = A + (B1 B1^T/g^2 - B2 B2^T) P - Z C2^T C2, Bk = Z C2^T, Ck = -B2^T P.

    Attributes:
        plant: the design plant.
        gamma: the attenuation level used.
        gamma_min: optimal level found by bisection (relative accuracy ``rtol``).
        rho: the weight of eq (21) if known, else None.
        epsilon: the perturbation of eqs (33)-(34) (0 gives (31)-(32)).
        P: solution of (31)/(33), shape (n, n).
        Z: solution of the corrected (32)/(34), shape (n, n).
        X: DGKF control Riccati solution at gamma (= P when epsilon = 0), shape (n, n).
        Y: DGKF filter Riccati solution at gamma, shape (n, n).
        Ak: controller state matrix, shape (n, n).
        Bk: controller input matrix (y -> xi'), shape (n, n_y).
        Ck: controller output matrix (xi -> u_inf), shape (n_u, n).
        controller_poles: eigenvalues of Ak, shape (n,).
        closed_loop_poles: eigenvalues of the plant + controller loop, shape (2n,).
        residual_p: relative residual of (31)/(33).
        residual_z: relative residual of (32)/(34).
        min_eig_p: smallest eigenvalue of P.
        min_eig_z: smallest eigenvalue of Z.
        abscissa_a1: max Re eig of A - (B2 B2^T - B1 B1^T/g^2) P (condition A1, < 0).
        abscissa_a2: max Re eig of A_t - Z (C2^T C2 - P B2 B2^T P/g^2) (A2, < 0).
        spectral_radius_xy: rho(X Y), < gamma^2.
    """

    plant: HinfPlant
    gamma: float
    gamma_min: float
    rho: float | None
    epsilon: float
    P: FloatArray
    Z: FloatArray
    X: FloatArray
    Y: FloatArray
    Ak: FloatArray
    Bk: FloatArray
    Ck: FloatArray
    controller_poles: NDArray[np.complex128]
    closed_loop_poles: NDArray[np.complex128]
    residual_p: float
    residual_z: float
    min_eig_p: float
    min_eig_z: float
    abscissa_a1: float
    abscissa_a2: float
    spectral_radius_xy: float

    def closed_loop(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Closed loop w -> z of the plant with the controller, states [x; xi].

        Returns:
            (Acl, Bcl, Ccl, Dcl) with shapes (2n, 2n), (2n, n_w), (n_z, 2n), (n_z, n_w).
        """
        pl = self.plant
        acl = np.block([[pl.A, pl.B2 @ self.Ck], [self.Bk @ pl.C2, self.Ak]])
        bcl = np.vstack([pl.B1, self.Bk @ pl.D21])
        ccl = np.hstack([pl.C1, pl.D12 @ self.Ck])
        return acl, bcl, ccl, np.zeros((pl.n_z, pl.n_w))

    def closed_loop_hinf_norm(self, rtol: float = 1e-6) -> float:
        """H-infinity norm of the closed loop w -> z (own routine :func:`hinf_norm`)."""
        return hinf_norm(*self.closed_loop(), rtol=rtol)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (floats, lists, [re, im] pairs for poles)."""

        def pairs(v: NDArray[np.complex128]) -> list[list[float]]:
            return [[float(z.real), float(z.imag)] for z in v]

        return {
            "gamma": self.gamma,
            "gamma_min": self.gamma_min,
            "rho": self.rho,
            "epsilon": self.epsilon,
            "min_eig_P": self.min_eig_p,
            "min_eig_Z": self.min_eig_z,
            "abscissa_A1": self.abscissa_a1,
            "abscissa_A2": self.abscissa_a2,
            "spectral_radius_XY": self.spectral_radius_xy,
            "residual_P": self.residual_p,
            "residual_Z": self.residual_z,
            "controller_poles": pairs(self.controller_poles),
            "closed_loop_poles": pairs(self.closed_loop_poles),
        }


MAX_GAMMA = 1e12  # largest attenuation level searched or accepted (gamma^2 must not overflow)


def _bisect_gamma_min(plant: HinfPlant, rtol: float) -> float:
    """Bracket then bisect (geometrically) the smallest feasible gamma."""
    g = 1.0
    if _feasible(plant, g):
        hi = g
        lo = g / 2
        while _feasible(plant, lo):
            hi = lo
            lo /= 2
            if lo < 1e-12:
                return hi
    else:
        lo = g
        hi = 2 * g
        while not _feasible(plant, hi):
            lo = hi
            hi *= 2
            if hi > GAMMA_MAX:
                raise HinfInfeasible(
                    f"no gamma up to {GAMMA_MAX:g} satisfies the DGKF conditions "
                    "although "
                    "the PBH and rank checks pass; check the scaling of the plant"
                )
    while (hi - lo) > rtol * hi:
        mid = math.sqrt(lo * hi)
        if _feasible(plant, mid):
            hi = mid
        else:
            lo = mid
    return hi


_GAMMA_MIN_CACHE: OrderedDict[tuple[Any, ...], float] = OrderedDict()
_GAMMA_MIN_CACHE_SIZE = 1024
_GAMMA_MIN_LOCK = threading.Lock()


def _gamma_min_cached(plant: HinfPlant, rtol: float) -> float:
    """`_bisect_gamma_min`, remembered per plant value (the matrices' bytes) and rtol.

    The bisection is ~90 % of a synthesis (~25 feasibility tests, each one or two Riccati
    solves, ~40 ms for the paper's design); a sweep over parameters that leave the design
    model alone (noise seeds, beta, initial states, disturbances) repeats it with equal
    inputs. The result is a float, so a hit returns exactly what the bisection would.
    """
    key = (rtol,) + tuple(
        (m.shape, m.tobytes())
        for m in (plant.A, plant.B1, plant.B2, plant.C1, plant.D12, plant.C2, plant.D21)
    )
    with _GAMMA_MIN_LOCK:  # dask workers may synthesise in threads
        hit = _GAMMA_MIN_CACHE.get(key)
        if hit is not None:
            _GAMMA_MIN_CACHE.move_to_end(key)
            return hit
    value = _bisect_gamma_min(plant, rtol)
    with _GAMMA_MIN_LOCK:
        _GAMMA_MIN_CACHE[key] = value
        while len(_GAMMA_MIN_CACHE) > _GAMMA_MIN_CACHE_SIZE:
            _GAMMA_MIN_CACHE.popitem(last=False)
    return value


def hinf_synthesis(
    plant: HinfPlant,
    gamma: float | None = None,
    *,
    gamma_factor: float = 1.2,
    epsilon: float = 0.0,
    rtol: float = 1e-9,
) -> HinfSynthesis:
    """H-infinity output-feedback synthesis of eqs (31)-(36) (DGKF, normalised plant).

    Steps: (1) PBH stabilisability of (A, B2) and detectability of (C2, A), rank and
    normalisation conditions (E29, E31); (2) gamma_min by bisection to ``rtol`` relative
    on the DGKF conditions (stabilising X >= 0 of (31), Y >= 0 of the filter Riccati,
    rho(XY) < gamma^2), every Riccati solution verified (residual, stability, PSD); the
    value is remembered per plant (by the matrices' values), so that a sweep that leaves
    the design model unchanged bisects once;
    (3) at the chosen gamma, P = P_eps of (33) and Z = Z_eps of the corrected (34)
    (E33), conditions A1 and A2, and the central controller (35)-(36) (E37).

    Args:
        plant: the normalised plant, e.g. from :func:`reduced_design_model`.
        gamma: attenuation level; None uses ``gamma_factor * gamma_min``.
        gamma_factor: factor > 1 applied to gamma_min when gamma is None.
        epsilon: perturbation eps >= 0 of (33)-(34) [units of C1^T C1 and B1 B1^T].
        rtol: relative accuracy of gamma_min, in (0, 1e-2].

    Returns:
        The :class:`HinfSynthesis`.

    Raises:
        HinfInfeasible: if the plant is not stabilisable/detectable or fails the rank
            conditions (message lists the modes and the fix), if gamma < gamma_min
            (``gamma_min`` attribute set), or if (33)-(34) have no admissible solution
            at this epsilon (reduce epsilon or raise gamma).
        ParameterError: for invalid gamma, gamma_factor, epsilon or rtol.
    """
    if not isinstance(plant, HinfPlant):
        raise ParameterError(
            "plant must be a HinfPlant; build it with reduced_design_model(...)"
        )
    if not (math.isfinite(gamma_factor) and gamma_factor > 1.0):
        raise ParameterError(f"gamma_factor must be > 1, got {gamma_factor}")
    if not (math.isfinite(epsilon) and epsilon >= 0.0):
        raise ParameterError(f"epsilon must be finite and >= 0, got {epsilon}")
    if not 0 < rtol <= 1e-2:
        raise ParameterError(f"rtol must be in (0, 1e-2], got {rtol}")
    if gamma is not None and not (math.isfinite(gamma) and 0 < gamma <= MAX_GAMMA):
        raise ParameterError(
            f"gamma must be finite, > 0 and <= {MAX_GAMMA:g} (gamma^2 must stay representable), "
            f"got {gamma}; omit it to use gamma_factor * gamma_min"
        )

    report = pbh_report(plant)
    if not (report.stabilizable and report.detectable):
        raise HinfInfeasible(
            "the H-infinity problem has no solution for any gamma: (A, B2) must be "
            "stabilisable and (C2, A) detectable, but modes are "
            f"{report.summary()}. Remove those states from the design, e.g. design on "
            "the (x2, x3) subsystem with reduced_design_model (notes E31-E32)"
        )
    problems = _regularity_problems(plant)
    if problems:
        raise HinfInfeasible(
            "the regularity conditions of the H-infinity problem fail: "
            + "; ".join(problems)
            + ". Design on the (x2, x3) subsystem with reduced_design_model (E32)"
        )

    gamma_min = _gamma_min_cached(plant, rtol)
    if gamma is None:
        g = gamma_factor * gamma_min
    else:
        g = float(gamma)
        if g < gamma_min or not _feasible(plant, g):
            raise HinfInfeasible(
                f"gamma = {g:.8g} is below gamma_min = {gamma_min:.8g} (no stabilising "
                "P, Z >= 0 of (31)-(32)); pass gamma >= gamma_min or gamma=None to use "
                f"{gamma_factor} * gamma_min",
                gamma_min=gamma_min,
            )

    xs = _x_riccati(plant, g)
    ys = _y_riccati(plant, g)
    if xs is None or ys is None:  # pragma: no cover - guarded by _feasible
        raise HinfInfeasible(
            f"the DGKF Riccati equations failed at gamma = {g:.8g}; raise gamma",
            gamma_min=gamma_min,
        )
    ps = _x_riccati(plant, g, epsilon)
    if ps is None:
        raise HinfInfeasible(
            f"eq (33) has no stabilising PSD solution at epsilon = {epsilon:g}, "
            f"gamma = {g:.8g}; reduce epsilon (epsilon = 0 gives eq 31) or raise gamma",
            gamma_min=gamma_min,
        )
    p = ps.x
    zs, at = _z_riccati(plant, g, p, epsilon)
    if zs is None:
        raise HinfInfeasible(
            f"the corrected eq (34) has no stabilising PSD solution at epsilon = "
            f"{epsilon:g}, gamma = {g:.8g}; reduce epsilon or raise gamma",
            gamma_min=gamma_min,
        )
    z = zs.x
    pl = plant
    b1b1 = pl.B1 @ pl.B1.T
    b2b2 = pl.B2 @ pl.B2.T
    c2c2 = pl.C2.T @ pl.C2
    a1 = pl.A - (b2b2 - b1b1 / g**2) @ p
    a2 = at - z @ (c2c2 - p @ b2b2 @ p / g**2)
    ak = pl.A + (b1b1 / g**2 - b2b2) @ p - z @ c2c2
    bk = z @ pl.C2.T
    ck = -pl.B2.T @ p
    acl = np.block([[pl.A, pl.B2 @ ck], [bk @ pl.C2, ak]])
    rxy = float(np.abs(np.linalg.eigvals(xs.x @ ys.x)).max())
    return HinfSynthesis(
        plant=plant,
        gamma=float(g),
        gamma_min=float(gamma_min),
        rho=plant.rho,
        epsilon=float(epsilon),
        P=_frozen(p),
        Z=_frozen(z),
        X=_frozen(xs.x),
        Y=_frozen(ys.x),
        Ak=_frozen(ak),
        Bk=_frozen(bk),
        Ck=_frozen(ck),
        controller_poles=_frozen_c(np.linalg.eigvals(ak)),
        closed_loop_poles=_frozen_c(np.linalg.eigvals(acl)),
        residual_p=ps.residual,
        residual_z=zs.residual,
        min_eig_p=ps.min_eig,
        min_eig_z=zs.min_eig,
        abscissa_a1=_abscissa(a1),
        abscissa_a2=_abscissa(a2),
        spectral_radius_xy=rxy,
    )


def _frozen_c(v: ArrayLike) -> NDArray[np.complex128]:
    arr = np.array(v, dtype=complex, copy=True)
    arr = arr[np.lexsort((arr.imag, arr.real))]
    arr.setflags(write=False)
    return arr
