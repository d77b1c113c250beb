"""Velocity and Dahl-state estimates from sampled joint positions (notes E18, mode b).

Only q is measured. The experiment mode of notes E18 replaces x3 by a filtered
derivative of q and x4 by the Dahl model (5) driven by that estimate.

:class:`FilteredDifferentiator` is a backward difference followed by a first-order
low-pass filter with a matched pole and unit DC gain:

    v_k = a v_{k-1} + (1 - a) (q_k - q_{k-1}) / Ts,    a = exp(-omega_c Ts).

Its transfer function is V(z)/Q(z) = (1 - a)(1 - z^-1) / (Ts (1 - a z^-1)). The
half-sample lag of the backward difference is cancelled, to first order in omega Ts, by
the half-sample lead of the undelayed numerator (1 - a), so for omega << pi/Ts it
behaves like the continuous s / (1 + s/omega_c): the phase lag against the true
derivative is atan(omega/omega_c) (within 2.5e-3 rad at omega = 100 rad/s,
omega_c = 300 rad/s, Ts = 1 ms) and the gain 1/sqrt(1 + (omega/omega_c)^2).

:class:`DahlEstimator` integrates eq (5) with w2 = 0 over one sample with the velocity
estimate held. For constant v the Dahl ODE is linear in z, and its exact solution is

    z_{k+1} = z_inf + (z_k - z_inf) exp(-sigma1 |v| Ts / Fc),   z_inf = Fc sign(v),

so |z_k| <= Fc holds exactly for every k when |z_0| <= Fc (a convex combination of z_k
and z_inf), whatever the sample time.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.dynamics.friction import DahlFriction
from pegasus.errors import ParameterError, ShapeError

FloatArray = NDArray[np.float64]

__all__ = ["DahlEstimator", "FilteredDifferentiator"]


def _kernel(name: str) -> Any:
    """The compiled estimator kernel ``name`` of `pegasus.integration.kernels`."""
    from pegasus.integration.kernels import _compiled

    return _compiled()[name]


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise ParameterError(f"{name} must be a finite number > 0, got {value}")
    return v


def _vector(name: str, value: ArrayLike, n: int) -> FloatArray:
    arr = np.array(value, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name} has non-finite entries")
    return arr


class FilteredDifferentiator:
    """First-order filtered backward difference of sampled positions.

    Args:
        n: number of joints (>= 1).
        sample_time: Ts > 0 [s].
        bandwidth: filter corner omega_c > 0 [rad/s] (default 300, notes E18).

    Raises:
        ParameterError: for n < 1 or non-positive sample_time or bandwidth.
    """

    def __init__(self, n: int, sample_time: float, bandwidth: float = 300.0) -> None:
        if int(n) != n or n < 1:
            raise ParameterError(
                f"n (number of joints) must be an integer >= 1, got {n}"
            )
        self._n = int(n)
        self._ts = _positive("sample_time [s]", sample_time)
        self._bw = _positive("bandwidth [rad/s]", bandwidth)
        self._a = float(np.exp(-self._bw * self._ts))
        self._q_prev: FloatArray | None = None
        self._v = np.zeros(self._n)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self._n

    @property
    def sample_time(self) -> float:
        """Ts [s]."""
        return self._ts

    @property
    def bandwidth(self) -> float:
        """omega_c [rad/s]."""
        return self._bw

    @property
    def pole(self) -> float:
        """Discrete pole a = exp(-omega_c Ts)."""
        return self._a

    @property
    def state(self) -> FloatArray:
        """Current velocity estimate v_hat [rad/s], shape (n,) (copy)."""
        return self._v.copy()

    def frequency_response(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """Exact V/Q of the discrete filter at z = exp(j omega Ts), shape like omega."""
        w = np.asarray(omega, dtype=float)
        zinv = np.exp(-1j * w * self._ts)
        return np.asarray(
            (1 - self._a) * (1 - zinv) / (self._ts * (1 - self._a * zinv))
        )

    def reset(self, q0: ArrayLike, v0: ArrayLike | None = None) -> None:
        """Start from position q0 [rad] and velocity estimate v0 [rad/s] (default 0).

        Args:
            q0: positions at the first sample, shape (n,).
            v0: initial velocity estimate, shape (n,), or None for zero.
        """
        self._q_prev = _vector("q0", q0, self._n)
        self._v = np.zeros(self._n) if v0 is None else _vector("v0", v0, self._n)

    def update(self, q: ArrayLike) -> FloatArray:
        """Feed the sample q_k [rad], shape (n,); return v_k [rad/s], shape (n,).

        Without a prior :meth:`reset`, the first call initialises q_{k-1} = q_k and
        returns v = 0.
        """
        qk = _vector("q", q, self._n)
        if self._q_prev is None:
            self._q_prev = qk.copy()
            self._v = np.zeros(self._n)
            return self._v.copy()
        return self._update_unchecked(qk)

    def _update_unchecked(self, q: FloatArray) -> FloatArray:
        """`update` for a finite float array of shape (n,) the caller has validated.

        The compiled `pegasus.integration.kernels._k_filtered_difference`, the function the
        compiled laws call; the state arrays are replaced, never written in place.
        """
        if self._q_prev is None:
            return self.update(q)
        qprev, v, out = self._q_prev.copy(), self._v.copy(), np.empty(self._n)
        _kernel("_k_filtered_difference")(self._a, self._ts, q, qprev, v, out)
        self._q_prev, self._v = qprev, v
        return out


class DahlEstimator:
    """Dahl-state estimate x4_hat of eq (5) driven by a velocity estimate (notes E18).

    Args:
        friction: the Dahl friction parameters (sigma1, Fc per joint).
        sample_time: Ts > 0 [s].

    Raises:
        ParameterError: for non-positive sample_time or a non-DahlFriction argument.
    """

    def __init__(self, friction: DahlFriction, sample_time: float) -> None:
        if not isinstance(friction, DahlFriction):
            raise ParameterError("friction must be a pegasus DahlFriction instance")
        self._fr = friction
        self._ts = _positive("sample_time [s]", sample_time)
        self._s1 = np.asarray(friction.sigma1, dtype=float)
        self._fc = np.asarray(friction.coulomb, dtype=float)
        self._z = np.zeros(friction.n)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self._fr.n

    @property
    def sample_time(self) -> float:
        """Ts [s]."""
        return self._ts

    @property
    def state(self) -> FloatArray:
        """Current estimate z_hat [N m], shape (n,) (copy)."""
        return self._z.copy()

    def reset(self, z0: ArrayLike | None = None) -> None:
        """Set z_hat(0) [N m], shape (n,), |z0| <= Fc; None gives 0 (notes E40).

        Raises:
            ParameterError: if some |z0_i| > Fc_i (clip it to [-Fc, Fc]).
        """
        if z0 is None:
            self._z = np.zeros(self.n)
            return
        z = _vector("z0", z0, self.n)
        if np.any(np.abs(z) > self._fc):
            raise ParameterError(
                f"|z0| must be <= Fc = {self._fc.tolist()} N m, got {z.tolist()}; clip "
                "it with np.clip(z0, -Fc, Fc)"
            )
        self._z = z

    def step(self, z: ArrayLike, v: ArrayLike) -> FloatArray:
        """Exact one-sample solution of eq (5), w2 = 0, v held [rad/s], shape (n,)."""
        zz = _vector("z", z, self.n).copy()
        vv = _vector("v", v, self.n)
        _kernel("_k_dahl_estimate")(self._fc, self._s1, self._ts, vv, zz, np.empty(self.n))
        return zz

    def update(self, v_hat: ArrayLike) -> FloatArray:
        """Return z_hat for this sample [N m], shape (n,), then advance it by Ts.

        Args:
            v_hat: velocity estimate held over the coming sample [rad/s], shape (n,).
        """
        z = self._z.copy()
        self._z = self.step(z, v_hat)
        return z

    def _update_unchecked(self, v_hat: FloatArray) -> FloatArray:
        """`update` for a finite float array of shape (n,) the caller has validated.

        The compiled `pegasus.integration.kernels._k_dahl_estimate` (as `step`), the
        function the compiled laws call; ``self._z`` is replaced, never written in place, so
        the returned array is not aliased by the estimator.
        """
        z, out = self._z.copy(), np.empty(self.n)
        _kernel("_k_dahl_estimate")(self._fc, self._s1, self._ts, v_hat, z, out)
        self._z = z
        return out
