"""Dormand-Prince 5(4) steps, event location and Dahl velocity reversals (pure Python).

The state is y = (q, v, z): joint positions [rad], velocities [rad/s] and the Dahl friction
state [N m] of eqs 1-5; f(t, y) is the plant's right-hand side (`pegasus.integration.plant`).
A step of length h [s] from (t, y) with f0 = f(t, y) returns the fifth-order solution, the
error of the embedded fourth-order one scaled by atol + rtol max(|y|, |y_new|) (RMS norm: a
step is accepted when it is <= 1) and f at the new state (first-same-as-last).

Why these pieces (see `pegasus.simulator` for the loop): the right-hand side is smooth
between control samples except where the tip touches or leaves the wall (eq 6: the spring
force has a kink at zero gap) and where a joint velocity changes sign (|v| in the Dahl model,
eq 5). Contact events are located on the integrator's own trajectory: `_locate_event` solves
g(Phi(t_n, y_n, tau)) = 0 for the length tau of one step from the step's start (Illinois
regula falsi), so the event state is not an interpolant. A rejected step over a velocity
reversal is cut just past the reversal (`_velocity_reversal`), so the |v| kink falls at a step
end instead of shrinking the steps around it.

``_dp_step`` and ``_velocity_reversal`` are the straightforward reference ("reference"
method, the oracle of the compiled kernels); ``_velocity_reversal_fast`` is the scalar root
finder of the compiled kernels run as Python (it takes the same steps).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from pegasus.integration import kernels
from pegasus.integration.tableau import _A, _B, _C, _E

if TYPE_CHECKING:
    from pegasus.integration.plant import _Plant

FloatArray = NDArray[np.float64]


def _dp_step(
    f: Callable[[float, FloatArray], FloatArray],
    t: float,
    y: FloatArray,
    f0: FloatArray,
    h: float,
    rtol: float,
    atol: float,
) -> tuple[FloatArray, float, FloatArray]:
    """One Dormand-Prince 5(4) step: (y_new, scaled error norm, f(t + h, y_new))."""
    K = [f0]
    for i in range(1, 7):
        yi = y.copy()
        for j, a in enumerate(_A[i]):
            if a != 0.0:
                yi += (h * a) * K[j]
        K.append(f(t + _C[i] * h, yi))
    # the 7th stage is at y_new itself (FSAL)
    y_new = y.copy()
    for j in range(6):
        if _B[j] != 0.0:
            y_new += (h * _B[j]) * K[j]
    err_vec = np.zeros_like(y)
    for j in range(7):
        if _E[j] != 0.0:
            err_vec += (h * _E[j]) * K[j]
    scale = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
    err = float(np.sqrt(np.mean((err_vec / scale) ** 2)))
    return y_new, err, K[6]


def _locate_event(
    plant: _Plant,
    t: float,
    y: FloatArray,
    f0: FloatArray,
    h: float,
    *,
    g_prev: float,
    g_end: float,
    rtol: float,
    atol: float,
    tol: float,
    step: Callable[..., tuple[FloatArray, float, FloatArray]] | None = None,
) -> tuple[float, FloatArray, FloatArray, int]:
    """Find tau in (0, h] with g(Phi(tau)) = 0 by Illinois regula falsi.

    Returns the step tau to the event on the side of the crossing (the new contact mode), the
    state there, f there, and the number of iterations.
    """
    n = plant.n
    dp = step or _dp_step
    a, ga = 0.0, g_prev
    b, gb = h, g_end
    yb, fb = None, None
    side = 0
    iters = 0
    while b - a > tol and iters < 100:
        iters += 1
        if ga == gb:
            c = 0.5 * (a + b)
        else:
            c = b - gb * (b - a) / (gb - ga)
            if not (a < c < b):
                c = 0.5 * (a + b)
        yc, _, fc = dp(plant.rhs, t, y, f0, c, rtol, atol)
        gc = plant.gap(yc[:n])
        if gc == 0.0:
            # exactly on the wall: nudge to the crossed side on the next iteration
            a, ga = c, gc
            continue
        if (gc > 0) == (gb > 0):
            b, gb, yb, fb = c, gc, yc, fc
            if side == -1:
                ga *= 0.5
            side = -1
        else:
            a, ga = c, gc
            if side == 1:
                gb *= 0.5
            side = 1
    if yb is None:
        yb, _, fb = dp(plant.rhs, t, y, f0, b, rtol, atol)
    assert fb is not None
    return b, yb, fb, iters


def _velocity_reversal(
    y: FloatArray, y_new: FloatArray, f0: FloatArray, f_new: FloatArray, h: float, n: int
) -> float | None:
    """Step length just past the earliest joint-velocity reversal in a rejected step, or None.

    The reversal time of v_i is the root of the cubic Hermite interpolant of v_i built from
    (v, a) at both ends of the step; the step is then ended 1e-7 of its length past it, so the
    kink of |v| in the Dahl model falls at the very end of the step.
    """
    v0, v1 = y[n : 2 * n], y_new[n : 2 * n]
    idx = np.nonzero(np.sign(v0) * np.sign(v1) < 0)[0]
    if idx.size == 0:
        return None
    a0, a1 = f0[n : 2 * n], f_new[n : 2 * n]
    best = None
    for i in idx:
        # cubic Hermite interpolant of v_i on s in [0, 1]
        p0, p1, m0, m1 = v0[i], v1[i], h * a0[i], h * a1[i]
        coeffs = [2 * p0 + m0 - 2 * p1 + m1, -3 * p0 - 2 * m0 + 3 * p1 - m1, m0, p0]
        roots = np.roots(coeffs)
        real = [r.real for r in roots if abs(r.imag) < 1e-9 and 0.0 < r.real < 1.0]
        if real:
            s0 = min(real)
            best = s0 if best is None else min(best, s0)
    if best is None:
        return None
    return h * min(1.0, best * (1.0 + 1e-7) + 1e-12)


def _velocity_reversal_fast(
    y: FloatArray, y_new: FloatArray, f0: FloatArray, f_new: FloatArray, h: float, n: int
) -> float | None:
    """`_velocity_reversal` with a scalar root finder instead of np.roots."""
    rev = kernels._KERNELS.get("_k_reversal_py", kernels._k_reversal)
    hk = rev(y, y_new, f0, f_new, h, n)
    return None if hk <= 0.0 else float(hk)

