"""Cartesian stiffness and damping of the task-space baselines, and their sampled limit.

The impedance, admittance (inner loop) and parallel force/position laws push the tip with
f = K (x_r - x) + D (xdot_r - xdot) [N], K and D symmetric 3 x 3 matrices [N/m], [N s/m]
in world axes. Two ways to give them:

* raw: K = k_n n n^T + k_t (I - n n^T) along the wall normal n and tangentially (or
  isotropic), D likewise (`CartesianGains.split`);
* by a bandwidth omega [rad/s] and a damping ratio zeta [-] on the arm's apparent mass
  Lambda(q_d) = (J M^-1 J^T)^-1 [kg] at the set point (`design`): K = omega^2 Lambda and
  D = 2 zeta Lambda^1/2 (Lambda^-1/2 K Lambda^-1/2)^1/2 Lambda^1/2 (the double
  diagonalisation of Albu-Schaeffer et al., 2003), which is D = 2 zeta omega Lambda for that K:
  every direction of the tip is then the same second-order system s^2 + 2 zeta omega s +
  omega^2 however light or heavy the arm is along it. A raw K with a ratio gets the same D
  formula. The scenario builder then drops the normal-tangential coupling of K and D
  (`decouple`), so a force along the wall normal deflects the tip along the normal only.

The sampled limit. The law is computed once per sample and held (zero-order hold) for Ts.
Over one sample the tip obeys xddot = Lambda^-1 f, so with the damping alone
(f = -D xdot_k held, xdot_k the sampled velocity)

    xdot_{k+1} = (I - Ts Lambda^-1 D) xdot_k,

stable iff every eigenvalue of Ts Lambda^-1 D lies in (0, 2): along a direction of apparent
mass Lambda_i, D < 2 Lambda_i / Ts. With a stiffness K too (full state), the sampled
double integrator x_{k+1} = x_k + Ts xdot_k + Ts^2/2 a_k, xdot_{k+1} = xdot_k + Ts a_k,
Lambda a_k = -K x_k - D xdot_k has the characteristic polynomial
z^2 - (2 - a/2 - b) z + 1 + a/2 - b with a = Ts^2 K / Lambda, b = Ts D / Lambda; Jury's
test gives a > 0, a/2 < b and b < 2: the damping bound b < 2 does not depend on K. With the
filtered difference of q of output feedback, v_k = p v_{k-1} + (1 - p) (x_k - x_{k-1}) / Ts
and x_k - x_{k-1} = Ts (xdot_k + xdot_{k-1}) / 2 under a held force, so
(z - 1)(z - p) + b (1 - p)(z + 1) / 2 = 0: Jury's test again gives b < 2, for any filter
pole p in [0, 1). `sampled_damping_number` returns max eig(Ts Lambda^-1 D); the scenario
builder refuses a damping that puts it at or above `SAMPLED_DAMPING_LIMIT` = 2 at the
initial posture or at q_d (`tests/test_task_space_baselines.py` checks both sides of the
bound on a slider). The Pegasus' tip is light (J M^-1 J^T has eigenvalues up to 22 1/kg at
Table 2's start): a damping of 60 N s/m breaks the bound at 250 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import ParameterError

FloatArray = NDArray[np.float64]

#: the bound on max eig(Ts Lambda^-1 D) of a sampled Cartesian damping (module docstring)
SAMPLED_DAMPING_LIMIT = 2.0

__all__ = ["SAMPLED_DAMPING_LIMIT", "CartesianGains", "apparent_mass", "damping_for_ratio",
           "decouple", "design", "inverse_apparent_mass", "sampled_damping_number"]


def _frozen(a: ArrayLike, name: str) -> FloatArray:
    m = np.array(a, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(m)):
        raise ParameterError(f"{name} must be finite, got {m.tolist()}")
    m = 0.5 * (m + m.T)
    if np.min(np.linalg.eigvalsh(m)) < -1e-9 * max(1.0, float(np.max(np.abs(m)))):
        raise ParameterError(f"{name} must be positive semi-definite, got {m.tolist()}")
    m.setflags(write=False)
    return m


@dataclass(frozen=True)
class CartesianGains:
    """The tip's stiffness K [N/m] and damping D [N s/m], symmetric 3 x 3, world axes.

    Raises:
        ParameterError: a non-finite or indefinite matrix.
    """

    stiffness: FloatArray
    damping: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", _frozen(self.stiffness, "Cartesian stiffness"))
        object.__setattr__(self, "damping", _frozen(self.damping, "Cartesian damping"))

    @classmethod
    def split(cls, normal: ArrayLike, stiffness_normal: float, stiffness_tangent: float,
              damping_normal: float, damping_tangent: float) -> CartesianGains:
        """K = k_n n n^T + k_t (I - n n^T), D likewise (n: the unit wall normal)."""
        n = np.asarray(normal, dtype=float).reshape(3)
        n = n / np.linalg.norm(n)
        nn = np.outer(n, n)
        tt = np.eye(3) - nn
        return cls(stiffness_normal * nn + stiffness_tangent * tt,
                   damping_normal * nn + damping_tangent * tt)

    @classmethod
    def isotropic(cls, stiffness: float, damping: float) -> CartesianGains:
        """K = k I, D = d I."""
        return cls(stiffness * np.eye(3), damping * np.eye(3))


def inverse_apparent_mass(robot: Any, q: ArrayLike) -> FloatArray:
    """Lambda^-1 = J M^-1 J^T [1/kg], (3, 3), at q [rad] (J the tip Jacobian, world axes)."""
    J = np.asarray(robot.tip_jacobian(np.asarray(q, dtype=float)), dtype=float)
    Minv = np.linalg.inv(np.asarray(robot.mass_matrix(np.asarray(q, dtype=float))))
    return np.array(J @ Minv @ J.T)


def apparent_mass(robot: Any, q: ArrayLike) -> FloatArray:
    """Lambda = (J M^-1 J^T)^-1 [kg], (3, 3), at q; a `ParameterError` at a singular q."""
    inv = inverse_apparent_mass(robot, q)
    ev = np.linalg.eigvalsh(inv)
    if ev[0] <= 1e-9 * ev[-1]:
        raise ParameterError(
            f"the tip Jacobian is singular at q = {np.degrees(q).round(2).tolist()} deg (J M^-1 "
            "J^T has eigenvalues " + ", ".join(f"{e:.3g}" for e in ev) + " 1/kg): the "
            "apparent mass is unbounded there; give the stiffness and damping in N/m and "
            "N s/m instead of a bandwidth and ratio")
    return np.array(np.linalg.inv(inv))


def _sqrtm(a: FloatArray) -> FloatArray:
    w, v = np.linalg.eigh(0.5 * (a + a.T))
    return np.array((v * np.sqrt(np.clip(w, 0.0, None))) @ v.T)


def damping_for_ratio(mass: FloatArray, stiffness: FloatArray, ratio: float) -> FloatArray:
    """D = 2 zeta Lambda^1/2 (Lambda^-1/2 K Lambda^-1/2)^1/2 Lambda^1/2 [N s/m], (3, 3).

    Args:
        mass: Lambda [kg], (3, 3), symmetric positive definite.
        stiffness: K [N/m], (3, 3), symmetric positive semi-definite.
        ratio: zeta [-] >= 0.
    """
    s = _sqrtm(mass)
    s_inv = np.linalg.inv(s)
    return np.array(2.0 * ratio * s @ _sqrtm(s_inv @ stiffness @ s_inv) @ s)


def decouple(matrix: ArrayLike, normal: ArrayLike) -> FloatArray:
    """P_n A P_n + P_t A P_t: ``matrix`` (3, 3) without its normal-tangential coupling.

    P_n = n n^T, P_t = I - n n^T (n the unit wall normal). A stiffness built on the apparent
    mass couples the normal and tangential directions; in contact the normal spring carries
    a force (the admittance's inner loop carries all of F_d), and the coupling would turn it
    into a tangential error (44 mm on the Pegasus at the 25 N of the paper run). The
    compression of a positive semi-definite matrix is positive semi-definite.
    """
    n = np.asarray(normal, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    pn = np.outer(n, n)
    pt = np.eye(3) - pn
    a = np.asarray(matrix, dtype=float)
    return np.array(pn @ a @ pn + pt @ a @ pt)


def design(robot: Any, q_d: ArrayLike, bandwidth: float, ratio: float,
           normal: ArrayLike | None = None) -> CartesianGains:
    """K = omega^2 Lambda(q_d), D = 2 zeta omega Lambda(q_d) (module docstring).

    Args:
        robot: the controller's model.
        q_d: the set point [rad], (n,).
        bandwidth: omega [rad/s] > 0.
        ratio: zeta [-] >= 0.
        normal: the wall normal (3,): if given, K and D are `decouple`d along it.
    """
    lam = apparent_mass(robot, q_d)
    K, D = bandwidth**2 * lam, 2.0 * ratio * bandwidth * lam
    if normal is not None:
        K, D = decouple(K, normal), decouple(D, normal)
    return CartesianGains(K, D)


def sampled_damping_number(robot: Any, q: ArrayLike, damping: ArrayLike,
                           sample_time: float) -> float:
    """Max eig(Ts Lambda^-1(q) D) [-]: the sampled damping is stable only below 2.

    Args:
        robot: the controller's model.
        q: the posture [rad], (n,).
        damping: D [N s/m], (3, 3).
        sample_time: Ts [s].
    """
    prod = inverse_apparent_mass(robot, q) @ np.asarray(damping, dtype=float)
    return float(sample_time * np.max(np.real(np.linalg.eigvals(prod))))


def resolve(law: str, normal: FloatArray, gains: CartesianGains | None,
            scalars: dict[str, float | None]) -> CartesianGains:
    """``gains``, or the split gains of the scalar keyword arguments, exactly one of them.

    Args:
        law: the law's name for the messages ("impedance", ...).
        normal: the unit wall normal (3,).
        gains: matrices, or None.
        scalars: stiffness_normal, stiffness_tangent, damping_normal, damping_tangent [N/m,
            N s/m] (each None when ``gains`` is given); "stiffness" and "damping" alone for
            an isotropic law.
    """
    given = {k: v for k, v in scalars.items() if v is not None}
    if gains is not None:
        if given:
            raise ParameterError(
                f"{law}: give either gains= or {', '.join(sorted(given))}, not both")
        return gains
    missing = sorted(set(scalars) - set(given))
    if missing:
        raise ParameterError(f"{law}: {', '.join(missing)} missing (or give gains=)")
    for key, value in given.items():
        v = float(value)
        if not np.isfinite(v) or v < 0:
            raise ParameterError(f"{law} {key} must be a finite number >= 0, got {value!r}")
    if "stiffness" in given:
        return CartesianGains.isotropic(float(given["stiffness"]),
                                        float(given["damping"]))
    return CartesianGains.split(normal, *(float(given[k]) for k in (
        "stiffness_normal", "stiffness_tangent", "damping_normal", "damping_tangent")))


def model_wall_terms(law: str, approach_speed: float, model_wall: Any) -> tuple[FloatArray, float]:
    """The model wall's point [m] (3,) and stiffness [N/m] for a bounded-speed approach.

    Zeros when ``approach_speed`` is 0 (the law does not read them); a `ParameterError` if
    the approach needs a wall model and none is given.
    """
    if approach_speed == 0.0:
        return np.zeros(3), 0.0
    if model_wall is None:
        raise ParameterError(
            f"{law}: approach_speed > 0 needs model_wall= (the controller's wall model: the "
            "force feed-forward is its force at the moving reference)")
    return np.array(model_wall.p, dtype=float).reshape(3), float(model_wall.stiffness)
