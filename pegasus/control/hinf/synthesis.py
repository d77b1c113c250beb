"""The H-infinity synthesis and its result: P_eps, Z_eps and the central controller (35)-(36).

:func:`hinf_synthesis` checks the plant (regularity, PBH), finds gamma_min, solves (33)-(34),
checks the A1/A2 stability conditions and returns a :class:`HinfSynthesis`, which also exports
the closed loop and a JSON-ready summary (:meth:`HinfSynthesis.as_dict`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.control.hinf.diagnostics import _regularity_problems, hinf_norm, pbh_report
from pegasus.control.hinf.plant import HinfPlant, _abscissa, _frozen
from pegasus.control.hinf.riccati import (
    MAX_GAMMA,
    _feasible,
    _gamma_min_cached,
    _x_riccati,
    _y_riccati,
    _z_riccati,
)
from pegasus.errors import (
    HinfInfeasible,
    ParameterError,
)

FloatArray = NDArray[np.float64]

__all__ = [
    "HinfSynthesis",
    "hinf_synthesis",
]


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
