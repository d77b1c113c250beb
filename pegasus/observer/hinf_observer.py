"""Sampled-data H-infinity observer/controller of eqs (35)-(36) on the reduced design.

The filter state xi = [xi2; xi3] (position error [rad], velocity [rad/s], shape (2n,))
follows the central controller of :func:`pegasus.control.hinf.hinf_synthesis` on the
(x2, x3) design model of notes E32:

    xi' = A xi + (B1 B1^T/g^2 - B2 B2^T) P xi + Z C2^T (y - xi2),   (35), E25
    u_inf = -B2^T P xi,                                              (36), E37

with y = q_meas - q_d (E25: the innovation is y - xi2, not y - (xi2 + q_d)).

Two forms of g1 (notes E36):

* ``g1="linear"`` (default): B1 = g1(0) uses M^-1(q_d); the filter is linear time
  invariant, xi' = Ak xi + Bk y. It is discretised **exactly** for a measurement held
  over the sample (zero-order hold): with the augmented matrix
  E = expm([[Ak, Bk], [0, 0]] Ts) = [[Ad, Bd], [0, I]], one sample is
  xi_{k+1} = Ad xi_k + Bd y_k. E is computed once, in the constructor.
* ``g1="nonlinear"``: the literal (35), B1(xi) = [[0, 0], [0, M^-1(xi2 + q_d)]]
  re-evaluated from a user callable ``inverse_mass_matrix(q) -> (n, n)``. It is
  integrated over each sample by ``substeps`` classical RK4 steps with y held. P and Z
  come from the linearisation at q_d, so far from q_d this form is inconsistent: it
  biases the estimate at rho = 1 and diverges for rho >~ 30 (notes E36, runs R8-R13).
  Use it only as an ablation.

Timing: :meth:`HinfObserver.update` returns u_inf computed from the current xi (the
value the controller applies over the coming sample, ZOH) and then advances xi by one
sample with the new measurement held, which is the sampled-data rule of the notes'
section "Sampled-data".

Initial state (notes E40): ``xi0="zero"`` (default) starts the filter at xi(0) = 0, the
zero initial state for which the bound (24) is stated; ``xi0="measured"`` starts it at
xi2(0) = y(0) = q_meas(0) - q_d, xi3(0) = 0, which makes u_inf(0) = Ck xi(0) large when the
arm starts far from q_d (Table 2's start: (-36, 17, -84) rad/s^2) and drives the arm into the
wall 3-4 times faster.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from pegasus.control.hinf import HinfSynthesis
from pegasus.errors import ParameterError, ShapeError

FloatArray = NDArray[np.float64]
MassInverseFn = Callable[[FloatArray], ArrayLike]

__all__ = ["XI0_CHOICES", "HinfObserver", "zoh_discretize"]

XI0_CHOICES = ("zero", "measured")
"""Valid values of the observer's initial state choice ``xi0`` (notes E40)."""


def zoh_discretize(
    a: ArrayLike, b: ArrayLike, sample_time: float
) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation of x' = a x + b u with u held over Ts.

    Args:
        a: state matrix, shape (n, n) [1/s].
        b: input matrix, shape (n, m).
        sample_time: Ts > 0 [s].

    Returns:
        (Ad, Bd) = (expm(a Ts), int_0^Ts expm(a s) ds b), shapes (n, n) and (n, m),
        from one augmented matrix exponential.

    Raises:
        ShapeError: for inconsistent shapes.
        ParameterError: if sample_time is not a finite positive number.
    """
    a_ = np.asarray(a, dtype=float)
    b_ = np.asarray(b, dtype=float)
    if (
        a_.ndim != 2
        or a_.shape[0] != a_.shape[1]
        or b_.ndim != 2
        or b_.shape[0] != a_.shape[0]
    ):
        raise ShapeError(f"need a (n, n) and b (n, m), got {a_.shape} and {b_.shape}")
    ts = _check_sample_time(sample_time)
    n, m = b_.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a_
    aug[:n, n:] = b_
    e = sla.expm(aug * ts)
    return np.array(e[:n, :n]), np.array(e[:n, n:])


def _check_sample_time(sample_time: float) -> float:
    ts = float(sample_time)
    if not np.isfinite(ts) or ts <= 0:
        raise ParameterError(
            f"sample_time must be a finite number > 0 [s], got {sample_time}; e.g. 1e-3"
        )
    return ts


class HinfObserver:
    """Discrete-time H-infinity filter/attenuator (35)-(36) at the control rate.

    Args:
        synthesis: result of ``hinf_synthesis`` on a ``reduced_design_model`` plant
            (2n states, n measurements, n controls, 2n disturbances w = [w0; w1]).
        q_d: set point q_d [rad], shape (n,).
        sample_time: controller period Ts > 0 [s].
        g1: ``"linear"`` (B1 = g1(0), exact ZOH; default, notes E36) or
            ``"nonlinear"`` (B1 re-evaluated with M^-1(xi2 + q_d), RK4).
        inverse_mass_matrix: callable q -> M(q)^-1 of shape (n, n); required for
            ``g1="nonlinear"``, ignored otherwise.
        substeps: RK4 substeps per sample for ``g1="nonlinear"`` (>= 1).
        xi0: the filter state `reset` starts from: ``"zero"`` (xi(0) = 0, the zero
            initial state of the bound (24); default) or ``"measured"`` (xi2(0) = y(0),
            xi3(0) = 0).

    Raises:
        ShapeError: if q_d or the synthesis plant do not have the reduced-design shape.
        ParameterError: for sample_time <= 0, an unknown g1 or xi0, a missing callable or
            substeps < 1.
    """

    def __init__(
        self,
        synthesis: HinfSynthesis,
        q_d: ArrayLike,
        sample_time: float,
        g1: Literal["linear", "nonlinear"] = "linear",
        inverse_mass_matrix: MassInverseFn | None = None,
        *,
        substeps: int = 4,
        xi0: Literal["zero", "measured"] = "zero",
    ) -> None:
        if not isinstance(synthesis, HinfSynthesis):
            raise ParameterError(
                "synthesis must be a HinfSynthesis; compute it with "
                "hinf_synthesis(reduced_design_model(...))"
            )
        plant = synthesis.plant
        n = plant.n_y
        if plant.n_states != 2 * n or plant.n_u != n or plant.n_w != 2 * n:
            raise ShapeError(
                "HinfObserver needs the reduced (x2, x3) design (2n states, n outputs, "
                f"n controls, 2n disturbances); got n_states={plant.n_states}, "
                f"n_y={plant.n_y}, n_u={plant.n_u}, n_w={plant.n_w}. Build it with "
                "reduced_design_model"
            )
        qd = np.array(q_d, dtype=float)
        if qd.shape != (n,) or not np.all(np.isfinite(qd)):
            raise ShapeError(
                f"q_d must be a finite array of shape ({n},), got {qd.shape}"
            )
        self._ts = _check_sample_time(sample_time)
        if g1 not in ("linear", "nonlinear"):
            raise ParameterError(f"g1 must be 'linear' or 'nonlinear', got {g1!r}")
        if g1 == "nonlinear" and inverse_mass_matrix is None:
            raise ParameterError(
                "g1='nonlinear' needs inverse_mass_matrix=callable q -> M(q)^-1 "
                "(n, n); or use g1='linear'"
            )
        if xi0 not in XI0_CHOICES:
            raise ParameterError(f"xi0 must be 'zero' or 'measured', got {xi0!r}")
        self._xi0: Literal["zero", "measured"] = xi0
        if int(substeps) < 1:
            raise ParameterError(f"substeps must be >= 1, got {substeps}")
        self._syn = synthesis
        self._n = n
        qd.setflags(write=False)
        self._qd = qd
        self._g1: Literal["linear", "nonlinear"] = g1
        self._minv_fn = inverse_mass_matrix
        self._substeps = int(substeps)
        self._ad, self._bd = zoh_discretize(synthesis.Ak, synthesis.Bk, self._ts)
        self._ad.setflags(write=False)
        self._bd.setflags(write=False)
        self._ck = np.ascontiguousarray(synthesis.Ck, dtype=float)
        self._xi = np.zeros(2 * n)

    # -- properties ------------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of joints n."""
        return self._n

    @property
    def sample_time(self) -> float:
        """Sample period Ts [s]."""
        return self._ts

    @property
    def g1(self) -> str:
        """``"linear"`` or ``"nonlinear"``."""
        return self._g1

    @property
    def xi0(self) -> str:
        """The initial-state choice of `reset`: ``"zero"`` or ``"measured"``."""
        return self._xi0

    @property
    def q_d(self) -> FloatArray:
        """Set point q_d [rad], shape (n,) (read-only)."""
        return self._qd

    @property
    def synthesis(self) -> HinfSynthesis:
        """The underlying synthesis result."""
        return self._syn

    @property
    def discrete_matrices(self) -> tuple[FloatArray, FloatArray]:
        """(Ad, Bd) of the exact ZOH discretisation of the linear filter (read-only)."""
        return self._ad, self._bd

    @property
    def discrete_poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of Ad (inside the unit circle), shape (2n,)."""
        return np.asarray(np.linalg.eigvals(self._ad), dtype=complex)

    @property
    def state(self) -> FloatArray:
        """Copy of xi = [xi2; xi3] [rad, rad/s], shape (2n,)."""
        return self._xi.copy()

    @property
    def u_inf(self) -> FloatArray:
        """Current attenuator output -B2^T P xi (eq 36) [rad/s^2], shape (n,)."""
        return np.asarray(self._syn.Ck @ self._xi)

    # -- methods ---------------------------------------------------------------------

    def _q(self, name: str, q: ArrayLike) -> FloatArray:
        arr = np.asarray(q, dtype=float)
        if arr.shape != (self._n,):
            raise ShapeError(f"{name} must have shape ({self._n},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ShapeError(f"{name} has non-finite entries")
        return arr

    def reset(self, q_meas: ArrayLike | None = None) -> None:
        """Initialise the filter per ``xi0`` (notes E40).

        ``xi0="zero"``: xi = 0 (q_meas is only validated). ``xi0="measured"``:
        xi2(0) = y(0) = q_meas - q_d, xi3(0) = 0.

        Args:
            q_meas: first measured joint position [rad], shape (n,); None gives xi = 0.
        """
        self._xi = np.zeros(2 * self._n)
        if q_meas is None:
            return
        q = self._q("q_meas", q_meas)
        if self._xi0 == "measured":
            self._xi[: self._n] = q - self._qd

    def set_state(self, xi: ArrayLike) -> None:
        """Overwrite xi [rad, rad/s], shape (2n,)."""
        arr = np.asarray(xi, dtype=float)
        if arr.shape != (2 * self._n,) or not np.all(np.isfinite(arr)):
            raise ShapeError(f"xi must be finite with shape ({2 * self._n},)")
        self._xi = arr.copy()

    def derivative(self, xi: ArrayLike, y: ArrayLike) -> FloatArray:
        """Continuous-time right-hand side of (35) for the configured g1 form.

        Args:
            xi: filter state [rad, rad/s], shape (2n,).
            y: measurement q_meas - q_d [rad], shape (n,).

        Returns:
            xi' [rad/s, rad/s^2], shape (2n,).
        """
        x = np.asarray(xi, dtype=float)
        yv = np.asarray(y, dtype=float)
        syn = self._syn
        if self._g1 == "linear":
            return np.asarray(syn.Ak @ x + syn.Bk @ yv)
        if self._minv_fn is None:  # pragma: no cover - checked in the constructor
            raise ParameterError("g1='nonlinear' needs inverse_mass_matrix")
        n = self._n
        pl = syn.plant
        minv = np.asarray(self._minv_fn(x[:n] + self._qd), dtype=float)
        if minv.shape != (n, n):
            raise ShapeError(
                f"inverse_mass_matrix(q) must return shape ({n}, {n}), got {minv.shape}"
            )
        px = syn.P @ x
        g = syn.gamma
        # (B1 B1^T / g^2) P xi with B1 = [[0, 0], [0, Minv]]: only the x3 rows.
        b1term = np.concatenate([np.zeros(n), minv @ (minv.T @ px[n:])]) / g**2
        innov = syn.Z @ pl.C2.T @ (yv - pl.C2 @ x)
        return np.asarray(pl.A @ x + b1term - pl.B2 @ (pl.B2.T @ px) + innov)

    def update(self, q_meas: ArrayLike) -> FloatArray:
        """One controller sample.

        Args:
            q_meas: measured joint positions at this sample [rad], shape (n,).

        Returns:
            u_inf [rad/s^2], shape (n,), from the current xi (apply it over the coming
            sample); xi is then advanced by Ts with y = q_meas - q_d held.
        """
        return self._update_unchecked(self._q("q_meas", q_meas))

    def _update_unchecked(self, q_meas: FloatArray) -> FloatArray:
        """`update` for a finite float array of shape (n,) the caller has validated."""
        if self._g1 == "linear":
            # the compiled `kernels._k_attenuator`, the function the compiled law calls
            from pegasus.integration.kernels import _compiled

            n = self._n
            xi, u = self._xi.copy(), np.empty(n)
            _compiled()["_k_attenuator"](self._ck, self._ad, self._bd, self._qd,
                                         np.ascontiguousarray(q_meas), xi,
                                         np.empty(2 * n), u)
            self._xi = xi
            return u
        # the nonlinear g1 ablation (a Python variant: RK4 substeps of `derivative`)
        y = q_meas - self._qd
        u = self._syn.Ck @ self._xi
        h = self._ts / self._substeps
        x = self._xi
        for _ in range(self._substeps):
            k1 = self.derivative(x, y)
            k2 = self.derivative(x + 0.5 * h * k1, y)
            k3 = self.derivative(x + 0.5 * h * k2, y)
            k4 = self.derivative(x + h * k3, y)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        self._xi = x
        return np.asarray(u)
