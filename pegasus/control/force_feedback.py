"""Force feedback on the paper's law: its options, and why it is stable (the 1-DOF cascade).

`ForceFeedback` validates the ``force_*`` keywords of `SlidingModeController`, and
`set_point_geometry` gives the directions the loop moves the set point along; the loop
itself is compiled (`pegasus.integration.kernels_laws._k_force_set_point`). The rest of
this module is the linear analysis of docs/force-feedback.md.

Force feedback (``SlidingModeController(force_feedback="integral")``, an extension beyond the
paper; docs/force-feedback.md) closes an integral loop on the measured normal force around
the sliding-mode position loop: the tip's set point moves into the wall by delta [m]::

    delta' = (k_I / k_model) (F_d - F),        F = k (y - y_wall),

and the law's contact feed-forward cancels the measured force, so the joint loop sees no
wall. Along one direction with the model exact (M, C, G, friction cancelled; the
H-infinity term u_inf and the switching inside the boundary layer left out) law (13) gives,
with e = y - y_d,eff, v = y', s the sliding variable (12)::

    s' = -lambda s - mu y_d,eff'          (s is moved only by the set point's speed)
    v' = -nu e - mu v - lambda s

so the tip follows its set point through::

    T(p) = ((nu + lambda mu) p + lambda nu) / ((p^2 + mu p + nu)(p + lambda)),

minimum phase with relative degree 2. With the integrator the loop gain is
g T(p) / p, g = k_I k / k_model [1/s] (k_I itself when the model's stiffness is right), and the
closed loop's characteristic polynomial::

    p^4 + (mu + lambda) p^3 + (nu + lambda mu) p^2 + (lambda nu + g (nu + lambda mu)) p
        + g lambda nu

is Hurwitz for 0 < g < g* (`continuous_gain_limit`, the Routh-Hurwitz bound, a root of a
quadratic in g). Table 2's joints 2 and 3 (mu = 9 1/s, nu = 16 1/s^2, lambda = 30 1/s, the
joints that move the Pegasus' tip along the wall normal; J(q_d)^+ n has no waist component)
give g* = 28.9 1/s. `sampled_spectral_radius` checks the same cascade with the outer
integrator sampled at Ts (forward Euler, as `_k_force_set_point`) around the inner loop
held over each sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import ParameterError

FloatArray = NDArray[np.float64]

#: default outer-loop gain k_I [1/s] (chosen on the robustness grid: docs/force-feedback.md,
#: "The gain")
DEFAULT_FORCE_INTEGRAL_GAIN = 10.0
#: default contact threshold F_on [N] of the force loop (docs/force-feedback.md, anti-windup)
DEFAULT_FORCE_CONTACT_THRESHOLD = 1.0


def _number(value: Any) -> bool:
    return (not isinstance(value, bool) and isinstance(value, int | float)
            and math.isfinite(value))


@dataclass(frozen=True)
class ForceFeedback:
    """The force loop's options of `SlidingModeController` (its ``force_*`` keywords).

    Attributes:
        mode: "none" (the paper) or "integral".
        integral_gain: k_I [1/s] >= 0 (> 0 with "integral").
        force_ref: F_d [N] >= 0 (needed with "integral").
        contact_threshold: F_on [N] > 0.
        feedforward: "measured" or "model": the contact feed-forward under force feedback.
    """

    mode: str = "none"
    integral_gain: float = DEFAULT_FORCE_INTEGRAL_GAIN
    force_ref: float | None = None
    contact_threshold: float = DEFAULT_FORCE_CONTACT_THRESHOLD
    feedforward: str = "measured"

    def __post_init__(self) -> None:
        if self.mode not in ("none", "integral"):
            raise ParameterError(
                f"force_feedback must be 'none' (the paper) or 'integral', got {self.mode!r}")
        if self.feedforward not in ("measured", "model"):
            raise ParameterError(
                f"force_feedforward must be 'measured' or 'model', got {self.feedforward!r}")
        if not (_number(self.integral_gain) and self.integral_gain >= 0):
            raise ParameterError(
                f"force_integral_gain must be a finite number >= 0 1/s, got "
                f"{self.integral_gain!r}")
        if not (_number(self.contact_threshold) and self.contact_threshold > 0):
            raise ParameterError(
                f"force_contact_threshold must be a finite number > 0 N, got "
                f"{self.contact_threshold!r}")
        if self.mode == "none":
            return
        if self.integral_gain <= 0:
            raise ParameterError(
                "force_feedback='integral' needs force_integral_gain > 0 1/s "
                f"(got {self.integral_gain!r}); use force_feedback='none' for no force loop")
        if not (_number(self.force_ref) and self.force_ref >= 0):  # type: ignore[operator]
            raise ParameterError(
                "force_feedback='integral' needs force_ref = F_d, a finite force >= 0 N, "
                f"got {self.force_ref!r}")


def set_point_geometry(robot: Any, q_d: ArrayLike, wall: Any) -> tuple[FloatArray, FloatArray]:
    """The force loop's directions d = J(q_d)^+ n [rad/m] and w = J(q_d)^T n [m/rad], (n,) each.

    q_d,eff = q_d - d delta moves the set point's tip by -n delta (to first order; the
    least-norm joint motion for a redundant arm), and w . (q - q_d,eff) is the tip's normal
    distance outside its set point. Raises `ParameterError` without a wall model.
    """
    if wall is None or not wall.stiffness > 0:
        raise ParameterError(
            "force_feedback='integral' needs the controller's wall model (wall=, with "
            "stiffness > 0): its normal is the force's direction and k_model scales the gain")
    J = robot.tip_jacobian(q_d)
    n = np.asarray(wall.n, dtype=float)
    return np.linalg.pinv(J) @ n, J.T @ n


def _check(mu: float, nu: float, lam: float) -> None:
    for name, value in (("mu", mu), ("nu", nu), ("lambda", lam)):
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"gain {name} must be a finite number > 0, got {value!r}")


def characteristic_polynomial(mu: float, nu: float, lam: float, g: float) -> FloatArray:
    """Coefficients (5,), highest power first, of the cascade's closed loop (module docstring).

    Args:
        mu: surface gain on x2 [1/s].
        nu: surface gain on x1 [1/s^2].
        lam: reaching gain lambda [1/s].
        g: the outer loop's gain k_I k / k_model [1/s] >= 0.
    """
    _check(mu, nu, lam)
    return np.array([1.0, mu + lam, nu + lam * mu, lam * nu + g * (nu + lam * mu),
                     g * lam * nu])


def cascade_poles(mu: float, nu: float, lam: float, g: float) -> FloatArray:
    """The four closed-loop poles [1/s] (complex array (4,)) of the cascade at gain g [1/s]."""
    return np.asarray(np.roots(characteristic_polynomial(mu, nu, lam, g)))


def continuous_gain_limit(mu: float, nu: float, lam: float) -> float:
    """g* [1/s]: the cascade is stable for 0 < g < g* (Routh-Hurwitz, closed form).

    For p^4 + a3 p^3 + a2 p^2 + a1 p + a0 with positive coefficients (a3 a2 > a1 holds
    with them here up to g*), the last condition a3 a2 a1 > a1^2 + a3^2 a0 is a quadratic
    in g (a1 = b + c g, a0 = d g): c^2 g^2 + (2 b c + a3^2 d - a3 a2 c) g + b^2 - a3 a2 b < 0;
    g* is its positive root.
    """
    _check(mu, nu, lam)
    a3, a2 = mu + lam, nu + lam * mu
    b, c, d = lam * nu, nu + lam * mu, lam * nu
    qa, qb, qc = c * c, 2 * b * c + a3 * a3 * d - a3 * a2 * c, b * b - a3 * a2 * b
    return float((-qb + math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa))


def sampled_spectral_radius(mu: float, nu: float, lam: float, g: float,
                            sample_time: float) -> float:
    """Spectral radius of the cascade with the outer loop sampled at Ts [s] (< 1: stable).

    The inner loop (e, v, s) is integrated exactly over each sample with the set point held
    (zero-order hold, exp of the continuous matrix), the force is sampled at the start of
    each sample and delta advanced by forward Euler, delta <- delta + Ts g (F_d - F) / k.
    """
    from scipy.linalg import expm

    _check(mu, nu, lam)
    if not (math.isfinite(sample_time) and sample_time > 0):
        raise ParameterError(f"sample_time must be > 0 s, got {sample_time!r}")
    # inner state x = (y, v, s) about the operating point (y: the tip's depth beyond it [m],
    # F - F_d = k y), driven by the set point y_d held over the sample (y_d' = 0 inside it)
    A = np.array([[0.0, 1.0, 0.0], [-nu, -mu, -lam], [0.0, 0.0, -lam]])
    B = np.array([0.0, nu, 0.0])
    Phi = expm(np.block([[A, B[:, None]], [np.zeros((1, 4))]]) * sample_time)
    Ad, Bd = Phi[:3, :3], Phi[:3, 3]
    # z = (y, v, s, y_d), y_d the set point held over [t_k, t_k+1); then
    # y_d+ = y_d - Ts g y (delta <- delta + Ts (k_I / k_model) (F_d - F)), and s jumps by
    # -mu (y_d+ - y_d) since it holds mu (y - y_d) (eq 12)
    G = np.zeros((4, 4))
    for col in range(4):
        z = np.zeros(4)
        z[col] = 1.0
        yd_next = z[3] - sample_time * g * z[0]
        x_next = Ad @ z[:3] + Bd * z[3]
        x_next[2] -= mu * (yd_next - z[3])
        G[:3, col] = x_next
        G[3, col] = yd_next
    return float(np.max(np.abs(np.linalg.eigvals(G))))
