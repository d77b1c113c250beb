"""Dahl plus viscous joint friction, eqs (2)-(5) of the paper.

Per joint i, the friction torque opposing the motion is (eq 2)

    F_i = sigma0_i * v_i + z_i,

where z_i (the paper's F_di, called the *Dahl state* here to avoid the clash with the desired
force F_d, notes E2) follows the Dahl model with the model-error input w2 (eq 3):

    dz_i/dt = sigma1_i * v_i - sigma1_i * |v_i| * z_i / Fc_i + w2_i.

The paper's names are kept: sigma0 is the *viscous* coefficient [N m s/rad] and sigma1 the
Dahl *stiffness* [N m/rad], the reverse of LuGre's naming (notes E3). Fc is the Coulomb level
[N m]. With w2 = 0 and |z(0)| <= Fc, |z(t)| <= Fc for all t. For a prismatic joint read m for
rad and N for N m.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import ParameterError, ShapeError

FloatArray = NDArray[np.float64]


def _as_tuple(name: str, value: float | Sequence[float], n: int | None) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1:
        raise ParameterError(f"{name} must be a scalar or a 1-D sequence, got shape {arr.shape}")
    if n is not None:
        if arr.size == 1:
            arr = np.full(n, float(arr[0]))
        elif arr.size != n:
            raise ParameterError(f"{name} has {arr.size} entries; give one per joint ({n})")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {arr.tolist()}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class DahlFriction:
    """Parameters of the Dahl + viscous friction of eqs (2)-(5), one entry per joint.

    Attributes:
        sigma0: viscous coefficients sigma0_i >= 0 [N m s/rad], shape (n,).
        sigma1: Dahl stiffness sigma1_i > 0 [N m/rad], shape (n,).
        coulomb: Coulomb levels Fc_i > 0 [N m], shape (n,).
    """

    sigma0: tuple[float, ...]
    sigma1: tuple[float, ...]
    coulomb: tuple[float, ...]

    def __post_init__(self) -> None:
        s0 = _as_tuple("sigma0", self.sigma0, None)
        n = len(s0)
        s1 = _as_tuple("sigma1", self.sigma1, n)
        fc = _as_tuple("coulomb", self.coulomb, n)
        if len(s0) == 1 and len(s1) > 1:
            s0 = s0 * len(s1)
        object.__setattr__(self, "sigma0", s0)
        object.__setattr__(self, "sigma1", s1)
        object.__setattr__(self, "coulomb", fc)
        if any(x < 0 for x in s0):
            raise ParameterError(
                f"sigma0 (viscous, N m s/rad) must be >= 0, got {list(s0)}; use 0 for no "
                "viscous friction"
            )
        if any(x <= 0 for x in s1):
            raise ParameterError(
                f"sigma1 (Dahl stiffness, N m/rad) must be > 0, got {list(s1)}; pass "
                "friction=None for a frictionless joint set"
            )
        if any(x <= 0 for x in fc):
            raise ParameterError(
                f"coulomb (Fc, N m) must be > 0, got {list(fc)}; pass friction=None for "
                "a frictionless joint set"
            )

    @classmethod
    def uniform(cls, n: int, sigma0: float, sigma1: float, coulomb: float) -> DahlFriction:
        """The same parameters on each of ``n`` joints."""
        return cls((sigma0,) * n, (sigma1,) * n, (coulomb,) * n)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.sigma1)

    def _check(self, name: str, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n,):
            raise ShapeError(f"{name} must have shape ({self.n},), got {x.shape}")
        return x

    def torque(self, v: FloatArray, z: FloatArray) -> FloatArray:
        """Friction torque F = sigma0 v + z of eq (4) [N m], shape (n,); opposes motion."""
        return np.asarray(self.sigma0) * self._check("v", v) + self._check("z", z)

    def state_derivative(
        self, v: FloatArray, z: FloatArray, w2: FloatArray | None = None
    ) -> FloatArray:
        """Time derivative of the Dahl state, eq (5) [N m/s], shape (n,).

        Args:
            v: joint velocities [rad/s], shape (n,).
            z: Dahl state [N m], shape (n,).
            w2: friction-model error input [N m/s], shape (n,), or None for zero.
        """
        v = self._check("v", v)
        z = self._check("z", z)
        s1 = np.asarray(self.sigma1)
        dz = s1 * v - s1 * np.abs(v) * z / np.asarray(self.coulomb)
        if w2 is not None:
            dz = dz + self._check("w2", w2)
        return dz

    def constant_velocity_response(self, v: float, t: FloatArray, z0: float = 0.0) -> FloatArray:
        """Closed-form Dahl state at constant velocity ``v`` on every joint, shape (len(t), n).

        For constant v != 0 eq (3) is linear: z(t) = Fc sgn(v) + (z0 - Fc sgn(v)) exp(-sigma1
        |v| t / Fc). Used by the tests and the docs.
        """
        t = np.asarray(t, dtype=float)[:, None]
        s1 = np.asarray(self.sigma1)[None, :]
        fc = np.asarray(self.coulomb)[None, :]
        zinf = fc * np.sign(v)
        return np.asarray(zinf + (z0 - zinf) * np.exp(-s1 * abs(v) * t / fc))
