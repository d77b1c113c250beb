"""Diagnostics of an H-infinity design: PBH tests, DGKF regularity and the H-infinity norm.

:func:`pbh_report` lists the uncontrollable / undetectable modes (Popov-Belevitch-Hautus),
``_regularity_problems`` the rank and normalisation conditions the formulas (31)-(36) assume
(notes E29), and :func:`hinf_norm` the H-infinity norm of a stable state-space system by the
Bruinsma-Steinbuch / Boyd-Balakrishnan Hamiltonian iteration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control.hinf.plant import HinfPlant, _matrix
from pegasus.errors import (
    ParameterError,
    ShapeError,
)

FloatArray = NDArray[np.float64]

__all__ = [
    "PbhMode",
    "PbhReport",
    "hinf_norm",
    "pbh_report",
]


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
