"""The compiled path: plant and integrator as scalar-loop kernels that numba compiles.

What: the plant's right-hand side of eqs 1-6 (`pegasus.integration.plant` for the
equations), one Dormand-Prince 5(4) step (`pegasus.integration.dopri`) and the integration of
one control interval with its accept/reject, velocity-reversal and wall-crossing logic
(`_k_advance`, the same step logic as the Python loop of `pegasus.simulator.simulate`), for
method "compiled". The rigid-body dynamics are Featherstone's articulated-body algorithm on
the chain extracted from the Pinocchio model (revolute and prismatic joints, Pinocchio's
spatial conventions: motion [v; w], force [f; n]). Units as everywhere: SI, rad, world axes.

Why: a Python-level right-hand side costs ~100 us (Pinocchio calls and small numpy arrays,
~17 calls per control sample); here the whole control interval is one call.

How: every function here is also valid (slow) Python; `_compiled()` imports numba on first
use (never at ``import pegasus``), replaces these module globals by their ``numba.njit(
cache=True)`` versions (cached on disk next to this module) and keeps the Python ones under
``name + "_py"`` in `_KERNELS`. The kernels read the plant's parameters from the tuple P that
`pegasus.integration.kernel_params._kernel_params` packs (its docstring gives the layout).
`tests/test_fast_path.py` checks them against pin.aba and the reference integrator.
"""

from __future__ import annotations

import importlib
import math
from typing import Any

import numpy as np

from pegasus.integration.tableau import _B, _C, _DP_A, _E

_ST_DONE, _ST_CROSS, _ST_UNDERFLOW, _ST_NONFINITE, _ST_SPEED, _ST_BUDGET = 0, 1, 2, 3, 4, 5
_ST_SLICE = 6  # max_steps accepted/rejected steps done: return so Python can check the clock


def _mm(A: Any, B: Any) -> Any:
    m, k = A.shape
    out = np.zeros((m, B.shape[1]))
    for i in range(m):
        for j in range(B.shape[1]):
            acc = 0.0
            for r in range(k):
                acc += A[i, r] * B[r, j]
            out[i, j] = acc
    return out


def _mv(A: Any, x: Any) -> Any:
    m, k = A.shape
    out = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for r in range(k):
            acc += A[i, r] * x[r]
        out[i] = acc
    return out


def _mtv(A: Any, x: Any) -> Any:
    m, k = A.shape
    out = np.zeros(k)
    for i in range(k):
        acc = 0.0
        for r in range(m):
            acc += A[r, i] * x[r]
        out[i] = acc
    return out


def _dot(a: Any, b: Any) -> float:
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


def _k_rot(ax: Any, q: float, out: Any) -> None:
    c, s = math.cos(q), math.sin(q)
    x, y_, z = ax[0], ax[1], ax[2]
    t = 1.0 - c
    out[0, 0] = c + t * x * x
    out[0, 1] = t * x * y_ - s * z
    out[0, 2] = t * x * z + s * y_
    out[1, 0] = t * x * y_ + s * z
    out[1, 1] = c + t * y_ * y_
    out[1, 2] = t * y_ * z - s * x
    out[2, 0] = t * x * z - s * y_
    out[2, 1] = t * y_ * z + s * x
    out[2, 2] = c + t * z * z


def _k_fk(P: Any, qu: Any, liR: Any, lip: Any, oR: Any, op: Any) -> None:
    """Joint placements: liM_i = (liR, lip) in the parent, oM_i = (oR, op) in the world."""
    ji, jA, jR, jP = P[0], P[1], P[11], P[12]
    n = ji.shape[0]
    rot = np.empty((3, 3))
    for i in range(n):
        Rp = jR[i]
        pp = jP[i]
        ax = jA[i]
        if ji[i, 1] == 0:
            _k_rot(ax, qu[i], rot)
            liR[i] = _mm(Rp, rot)
            lip[i] = pp
        else:
            liR[i] = Rp
            lip[i] = pp + _mv(Rp, ax * qu[i])
        par = ji[i, 0]
        if par < 0:
            oR[i] = liR[i]
            op[i] = lip[i]
        else:
            oR[i] = _mm(oR[par], liR[i])
            op[i] = _mv(oR[par], lip[i]) + op[par]


def _k_tip(P: Any, oR: Any, op: Any) -> Any:
    fj, fp = P[2][0], P[3]
    return _mv(oR[fj], fp) + op[fj]


def _k_contact_u(P: Any, qu: Any, vu: Any, oR: Any, op: Any, tau_cu: Any) -> Any:
    """Gap [m], force [N] at (qu, vu) (URDF coordinates, kinematics done); tau_cu += J^T f."""
    ji, jA, mi, mf, anc = P[0], P[1], P[2], P[4], P[5]
    n = ji.shape[0]
    tip = _k_tip(P, oR, op)
    g = 0.0
    for m in range(3):
        g += mf[3 + m] * (tip[m] - mf[6 + m])
    if g >= 0.0:
        return g, 0.0
    J = np.zeros((3, n))
    for j in range(n):
        if anc[j]:
            w = _mv(oR[j], jA[j])
            if ji[j, 1] == 0:
                r = tip - op[j]
                J[0, j] = w[1] * r[2] - w[2] * r[1]
                J[1, j] = w[2] * r[0] - w[0] * r[2]
                J[2, j] = w[0] * r[1] - w[1] * r[0]
            else:
                J[:, j] = w
    rate = 0.0
    if mf[10] > 0.0:
        for m in range(3):
            s = 0.0
            for j in range(n):
                s += J[m, j] * vu[j]
            rate += mf[3 + m] * s
    F = -mf[9] * g - mf[10] * rate
    if F <= 0.0:
        return g, 0.0
    if mi[1] != 0:
        for j in range(n):
            s = 0.0
            for m in range(3):
                s += J[m, j] * mf[3 + m]
            tau_cu[j] += F * s
    return g, F


def _k_aba(P: Any, qu: Any, vu: Any, tauu: Any, liR: Any, lip: Any, au: Any) -> None:
    """Featherstone's articulated-body algorithm (Pinocchio's conventions), kinematics done."""
    ji, jA, inert, mf = P[0], P[1], P[6], P[4]
    n = ji.shape[0]
    vel = np.zeros((n, 6))
    cb = np.zeros((n, 6))
    IA = inert.copy()
    pA = np.zeros((n, 6))
    U = np.zeros((n, 6))
    D = np.zeros(n)
    uu = np.zeros(n)
    S = np.zeros((n, 6))
    Xf = np.zeros((n, 6, 6))
    for i in range(n):
        R = liR[i]
        p = lip[i]
        ax = jA[i]
        if ji[i, 1] == 0:
            S[i, 3:6] = ax
        else:
            S[i, 0:3] = ax
        # force action of liM_i: [[R, 0], [skew(p) R, R]]
        Xf[i, 0:3, 0:3] = R
        Xf[i, 3:6, 3:6] = R
        for c in range(3):
            Xf[i, 3, c] = p[1] * R[2, c] - p[2] * R[1, c]
            Xf[i, 4, c] = p[2] * R[0, c] - p[0] * R[2, c]
            Xf[i, 5, c] = p[0] * R[1, c] - p[1] * R[0, c]
        par = ji[i, 0]
        v = np.zeros(6)
        if par >= 0:
            # motion inverse action: Xf^T applied to the parent's velocity
            v = _mtv(Xf[i], vel[par])
        sq = S[i] * vu[i]
        vi = v + sq
        vel[i] = vi
        # c = vi x_m sq
        lw, av = vi[0:3], vi[3:6]
        sl, sa = sq[0:3], sq[3:6]
        cb[i, 0] = av[1] * sl[2] - av[2] * sl[1] + lw[1] * sa[2] - lw[2] * sa[1]
        cb[i, 1] = av[2] * sl[0] - av[0] * sl[2] + lw[2] * sa[0] - lw[0] * sa[2]
        cb[i, 2] = av[0] * sl[1] - av[1] * sl[0] + lw[0] * sa[1] - lw[1] * sa[0]
        cb[i, 3] = av[1] * sa[2] - av[2] * sa[1]
        cb[i, 4] = av[2] * sa[0] - av[0] * sa[2]
        cb[i, 5] = av[0] * sa[1] - av[1] * sa[0]
        # pA = vi x_f (I vi)
        h = _mv(inert[i], vi)
        fl, fa = h[0:3], h[3:6]
        pA[i, 0] = av[1] * fl[2] - av[2] * fl[1]
        pA[i, 1] = av[2] * fl[0] - av[0] * fl[2]
        pA[i, 2] = av[0] * fl[1] - av[1] * fl[0]
        pA[i, 3] = av[1] * fa[2] - av[2] * fa[1] + lw[1] * fl[2] - lw[2] * fl[1]
        pA[i, 4] = av[2] * fa[0] - av[0] * fa[2] + lw[2] * fl[0] - lw[0] * fl[2]
        pA[i, 5] = av[0] * fa[1] - av[1] * fa[0] + lw[0] * fl[1] - lw[1] * fl[0]
    for i in range(n - 1, -1, -1):
        Ui = _mv(IA[i], S[i])
        U[i] = Ui
        Di = _dot(S[i], Ui)
        D[i] = Di
        ui = tauu[i] - _dot(S[i], pA[i])
        uu[i] = ui
        par = ji[i, 0]
        if par >= 0:
            Ia = IA[i] - np.outer(Ui, Ui) / Di
            pa = pA[i] + _mv(Ia, cb[i]) + Ui * (ui / Di)
            IA[par] += _mm(_mm(Xf[i], Ia), Xf[i].T)
            pA[par] += _mv(Xf[i], pa)
    acc = np.zeros((n, 6))
    a0 = np.zeros(6)
    a0[0:3] = -mf[0:3]
    for i in range(n):
        par = ji[i, 0]
        ap = a0 if par < 0 else acc[par]
        ai = _mtv(Xf[i], ap) + cb[i]
        qdd = (uu[i] - _dot(U[i], ai)) / D[i]
        acc[i] = ai + S[i] * qdd
        au[i] = qdd


def _k_rhs(P: Any, t: float, y: Any, tau: Any, out: Any) -> None:
    """The plant's right-hand side (same equations as `_Plant.rhs`) into ``out``."""
    ji, mi, Tm, frc, w1p, w2p = P[0], P[2], P[7], P[8], P[9], P[10]
    n = ji.shape[0]
    q = y[0:n]
    v = y[n : 2 * n]
    z = y[2 * n : 3 * n]
    tm = tau.copy()
    if mi[4] != 0:
        tm += w1p[0] * np.sin(w1p[1] * t + w1p[2]) + w1p[3]
    dz = np.zeros(n)
    if mi[3] != 0:
        tm -= frc[0] * v + z
        dz = frc[1] * v - frc[2] * np.abs(v) * z
        if mi[5] != 0:
            dz += w2p[0] * np.sin(w2p[1] * t + w2p[2]) + w2p[3]
    if mi[6] != 0:
        qu, vu, tauu = q.copy(), v.copy(), tm
    else:
        qu = _mv(Tm[0], q)
        vu = _mv(Tm[0], v)
        tauu = _mv(Tm[2], tm)
    liR = np.empty((n, 3, 3))
    lip = np.empty((n, 3))
    oR = np.empty((n, 3, 3))
    op = np.empty((n, 3))
    _k_fk(P, qu, liR, lip, oR, op)
    if mi[1] != 0:
        _k_contact_u(P, qu, vu, oR, op, tauu)
    au = np.empty(n)
    _k_aba(P, qu, vu, tauu, liR, lip, au)
    out[0:n] = v
    out[n : 2 * n] = au if mi[6] != 0 else _mv(Tm[1], au)
    out[2 * n : 3 * n] = dz


def _k_sample_info(P: Any, y: Any, out: Any) -> None:
    """[gap, force, tip_x, tip_y, tip_z] at the state y."""
    ji, mi, Tm = P[0], P[2], P[7]
    n = ji.shape[0]
    if mi[6] != 0:
        qu, vu = y[0:n].copy(), y[n : 2 * n].copy()
    else:
        qu = _mv(Tm[0], y[0:n])
        vu = _mv(Tm[0], y[n : 2 * n])
    liR = np.empty((n, 3, 3))
    lip = np.empty((n, 3))
    oR = np.empty((n, 3, 3))
    op = np.empty((n, 3))
    _k_fk(P, qu, liR, lip, oR, op)
    tc = np.zeros(n)
    g, F = _k_contact_u(P, qu, vu, oR, op, tc)
    out[0] = g if mi[1] != 0 else math.inf
    out[1] = F if mi[1] != 0 else 0.0
    out[2:5] = _k_tip(P, oR, op)


def _k_gap(P: Any, y: Any) -> float:
    info = np.empty(5)
    _k_sample_info(P, y, info)
    return float(info[0])


def _k_dp(P: Any, t: float, y: Any, f0: Any, h: float, tau: Any, rtol: float, atol: float,
          ynew: Any, fnew: Any, K: Any) -> float:
    """One Dormand-Prince 5(4) step into ynew, fnew; returns the scaled error norm."""
    N = y.shape[0]
    K[0] = f0
    yi = np.empty(N)
    for i in range(1, 7):
        for m in range(N):
            s = 0.0
            for j in range(i):
                s += _DP_A[i, j] * K[j, m]
            yi[m] = y[m] + h * s
        _k_rhs(P, t + _C[i] * h, yi, tau, K[i])
    acc = 0.0
    for m in range(N):
        s = 0.0
        e = 0.0
        for j in range(7):
            s += _B[j] * K[j, m]
            e += _E[j] * K[j, m]
        yn = y[m] + h * s
        ynew[m] = yn
        sc = atol + rtol * max(abs(y[m]), abs(yn))
        r = h * e / sc
        acc += r * r
        fnew[m] = K[6, m]
    return math.sqrt(acc / N)


def _hermite_root(p0: float, p1: float, m0: float, m1: float) -> float:
    """Smallest root in (0, 1) of the cubic Hermite p(s) with p(0)=p0, p(1)=p1 (p0 p1 < 0)."""
    c3 = 2 * p0 + m0 - 2 * p1 + m1
    c2 = -3 * p0 - 2 * m0 + 3 * p1 - m1
    lo = 0.0
    flo = p0
    hi = 1.0
    # the first sign change on a 16-point grid, then bisection to ~1e-16
    for k in range(1, 17):
        s = k / 16.0
        fs = ((c3 * s + c2) * s + m0) * s + p0
        if fs == 0.0:
            return s
        if (fs > 0.0) != (flo > 0.0):
            hi = s
            break
        lo = s
        flo = fs
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        fm = ((c3 * mid + c2) * mid + m0) * mid + p0
        if (fm > 0.0) == (flo > 0.0):
            lo = mid
            flo = fm
        else:
            hi = mid
    return hi


def _k_reversal(y: Any, ynew: Any, f0: Any, fnew: Any, h: float, n: int) -> float:
    """Step length just past the earliest velocity reversal of a step, or -1 (none)."""
    best = 2.0
    for i in range(n):
        v0 = y[n + i]
        v1 = ynew[n + i]
        if (v0 > 0.0 and v1 < 0.0) or (v0 < 0.0 and v1 > 0.0):
            s = _hermite_root(v0, v1, h * f0[n + i], h * fnew[n + i])
            if 0.0 < s < best:
                best = s
    if best > 1.0:
        return -1.0
    return h * min(1.0, best * (1.0 + 1e-7) + 1e-12)


def _k_advance(P: Any, t: float, y: Any, f0: Any, h: float, h_max: float, t_next: float,
               tau: Any, rtol: float, atol: float, max_speed: float, in_contact: bool,
               max_gap: float, ctr: Any, max_evals: int, ws: Any, max_steps: int) -> Any:
    """Integrate from t towards t_next (same step logic as the Python loop of `simulate`).

    After ``max_steps`` steps (if >= 0) it returns _ST_SLICE with the state so far, so that
    the caller can check its wall-clock budget (numba code cannot read the clock).

    y and f0 are updated in place. Returns (status, t, h, g_end, h_step, max_gap, bad):
    for _ST_CROSS, y/f0 are the state at the start of the crossing step of length h_step
    whose end has gap g_end; for a failure, bad is the time of the offending state.
    ctr = [steps, rejected, reversals, evaluations].
    """
    n = y.shape[0] // 3
    has_wall = P[2][1] != 0
    has_friction = P[2][3] != 0
    ynew, fnew, K = ws[0], ws[1], ws[2]
    retrying = False
    h_resume = h
    steps = 0
    while t < t_next - 1e-15:
        if max_steps >= 0 and steps >= max_steps and not retrying:
            return _ST_SLICE, t, h, 0.0, h, max_gap, t
        steps += 1
        h = min(h, h_max, t_next - t)
        if t_next - t - h < 1e-14:
            h = t_next - t
        err = _k_dp(P, t, y, f0, h, tau, rtol, atol, ynew, fnew, K)
        ctr[0] += 1
        ctr[3] += 6
        if not math.isfinite(err):
            err = 1e10
        if err > 1.0:
            ctr[1] += 1
            if has_friction and not retrying:
                hk = _k_reversal(y, ynew, f0, fnew, h, n)
                if hk > 0.0:
                    h_resume = h - hk
                    h = hk
                    retrying = True
                    ctr[2] += 1
                    continue
            retrying = False
            h *= max(0.2, 0.9 * err**-0.2)
            if h < 1e-14:
                return _ST_UNDERFLOW, t, h, 0.0, h, max_gap, t
            st = _k_check(y, n, max_speed, ctr, max_evals)
            if st != _ST_DONE:
                return st, t, h, 0.0, h, max_gap, t
            continue
        st = _k_check(ynew, n, max_speed, ctr, max_evals)
        if st != _ST_DONE:
            return st, t, h, 0.0, h, max_gap, t + h
        if has_wall:
            g_new = _k_gap(P, ynew)
            crossed = (g_new > 0.0) if in_contact else (g_new < 0.0)
            if crossed:
                return _ST_CROSS, t, h, g_new, h, max_gap, t
            if not in_contact:
                max_gap = max(max_gap, g_new)
        t = t + h
        y[:] = ynew
        f0[:] = fnew
        if retrying:
            h = max(h_resume, h)
        else:
            h *= min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** -0.2))
        retrying = False
    return _ST_DONE, t, h, 0.0, h, max_gap, t


def _k_check(y: Any, n: int, max_speed: float, ctr: Any, max_evals: int) -> int:
    for m in range(y.shape[0]):
        if not math.isfinite(y[m]):
            return _ST_NONFINITE
    for m in range(n, 2 * n):
        if abs(y[m]) > max_speed:
            return _ST_SPEED
    if max_evals >= 0 and ctr[3] > max_evals:
        return _ST_BUDGET
    return _ST_DONE


_KERNEL_NAMES = (
    "_mm", "_mv", "_mtv", "_dot", "_k_rot", "_k_fk", "_k_tip", "_k_contact_u", "_k_aba",
    "_k_rhs", "_k_sample_info",
    "_k_gap", "_k_dp", "_hermite_root", "_k_reversal", "_k_advance", "_k_check",
)
_KERNELS: dict[str, Any] = {}


def numba_available() -> bool:
    """True if numba can be imported (the "compiled" method is then available)."""
    try:
        importlib.import_module("numba")
    except ImportError:
        return False
    return True


def _compiled() -> dict[str, Any]:
    """The numba-compiled kernels (compiled once, cached on disk by numba)."""
    if not _KERNELS:
        numba = importlib.import_module("numba")
        g = globals()
        for name in _KERNEL_NAMES:
            _KERNELS[name + "_py"] = g[name]
        for name in _KERNEL_NAMES:
            g[name] = numba.njit(cache=True, nogil=True)(g[name])
        for name in _KERNEL_NAMES:
            _KERNELS[name] = g[name]
    return _KERNELS

