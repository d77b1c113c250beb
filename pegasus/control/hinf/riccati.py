"""The Riccati equations (31)-(34) and the bisection on gamma.

Verified stabilising CARE solutions of the X (eq 31/33), Y (DGKF filter) and Z (corrected
eq 32/34, notes E33) equations, the DGKF feasibility test at a given gamma and the geometric
bisection for gamma_min, remembered per plant value (thread-safe, bounded cache).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from pegasus.control.hinf.plant import HinfPlant, _abscissa, _min_eig_sym
from pegasus.errors import (
    HinfInfeasible,
)

FloatArray = NDArray[np.float64]

#: Relative residual accepted for a Riccati solution inside the gamma bisection.
RICCATI_RTOL = 1e-7
#: Largest gamma tried when bracketing gamma_min from above.
GAMMA_MAX = 1e12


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
