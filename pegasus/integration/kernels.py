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
cache=True, _nrt=False)`` versions (cached on disk in ``$PEGASUS_CACHE_DIR/numba``, see
`pegasus.integration._numba_cache`; no reference
counting, since nothing here allocates) and keeps the Python ones under ``name + "_py"`` in
`_KERNELS`. The kernels read the plant's parameters from the tuple P that
`pegasus.integration.kernel_params._kernel_params` packs (its docstring gives the layout).
When P carries a generated chain function (`pegasus.integration.codegen`, P.generated), the
right-hand side and the sample information call it by address (`_call_chain`) for the
kinematics, the wall and the articulated-body algorithm; the recursive kernels below are the
generic path and the controller's model. `tests/test_fast_path.py` and
`tests/test_codegen.py` check both against Pinocchio and the reference integrator.
"""

from __future__ import annotations

import importlib
import math
import types
from typing import Any

from pegasus.control.compiled import Sample
from pegasus.integration.tableau import _B, _C, _DP_A, _E

_ST_DONE, _ST_CROSS, _ST_UNDERFLOW, _ST_NONFINITE, _ST_SPEED, _ST_BUDGET = 0, 1, 2, 3, 4, 5
_ST_SLICE = 6  # max_steps accepted/rejected steps done: return so Python can check the clock
# `_k_samples` only: every sample done / non-finite torque at sample k / paused at a sample
# boundary (max_steps done or the output arrays full) so Python can check the clock
_ST_ALL_SAMPLES, _ST_TORQUE, _ST_PAUSE = 7, 8, 9


def _mm_into(A: Any, B: Any, out: Any) -> None:
    """Out = A @ B (out must not alias A or B)."""
    m, k = A.shape
    for i in range(m):
        for j in range(B.shape[1]):
            acc = 0.0
            for r in range(k):
                acc += A[i, r] * B[r, j]
            out[i, j] = acc


def _mv_into(A: Any, x: Any, out: Any) -> None:
    """Out = A @ x (out must not alias x)."""
    m, k = A.shape
    for i in range(m):
        acc = 0.0
        for r in range(k):
            acc += A[i, r] * x[r]
        out[i] = acc


def _mtv_into(A: Any, x: Any, out: Any) -> None:
    """Out = A.T @ x (out must not alias x)."""
    m, k = A.shape
    for i in range(k):
        acc = 0.0
        for r in range(m):
            acc += A[r, i] * x[r]
        out[i] = acc


def _dot(a: Any, b: Any) -> float:
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


def _k_force_act(R: Any, p: Any, f: Any, out: Any) -> None:
    """Out = X f for the force action X = [[R, 0], [skew(p) R, R]] of a placement (R, p).

    f = [linear; angular] (6,), from the child's frame into the parent's (Pinocchio's
    ``liMi.act(force)``): out_l = R f_l, out_a = R f_a + p x (R f_l). Out must not alias f.
    """
    for r in range(3):
        out[r] = R[r, 0] * f[0] + R[r, 1] * f[1] + R[r, 2] * f[2]
        out[3 + r] = R[r, 0] * f[3] + R[r, 1] * f[4] + R[r, 2] * f[5]
    out[3] += p[1] * out[2] - p[2] * out[1]
    out[4] += p[2] * out[0] - p[0] * out[2]
    out[5] += p[0] * out[1] - p[1] * out[0]


def _k_motion_inv(R: Any, p: Any, m: Any, out: Any) -> None:
    """Out = X^T m, the inverse motion action of (R, p): parent's motion into the child's.

    m = [linear; angular] (6,): out_l = R^T (m_l - p x m_a), out_a = R^T m_a (Pinocchio's
    ``liMi.actInv(motion)``). Out must not alias m.
    """
    d0 = m[0] - (p[1] * m[5] - p[2] * m[4])
    d1 = m[1] - (p[2] * m[3] - p[0] * m[5])
    d2 = m[2] - (p[0] * m[4] - p[1] * m[3])
    for c in range(3):
        out[c] = R[0, c] * d0 + R[1, c] * d1 + R[2, c] * d2
        out[3 + c] = R[0, c] * m[3] + R[1, c] * m[4] + R[2, c] * m[5]


def _k_rot_block(R: Any, A: Any, r0: int, c0: int, W: Any, out: Any) -> None:
    """Out (3, 3) = R A[r0:r0+3, c0:c0+3] R^T (W (3, 3): scratch)."""
    for r in range(3):
        for c in range(3):
            W[r, c] = R[r, 0] * A[r0, c0 + c] + R[r, 1] * A[r0 + 1, c0 + c] \
                + R[r, 2] * A[r0 + 2, c0 + c]
    for r in range(3):
        for c in range(3):
            out[r, c] = W[r, 0] * R[c, 0] + W[r, 1] * R[c, 1] + W[r, 2] * R[c, 2]


def _k_add_congruence(R: Any, p: Any, A: Any, W: Any, out: Any) -> None:
    """Set out += X A X^T: a child's (articulated) inertia A (6, 6) in its parent's frame.

    X = [[R, 0], [P R, R]] is the force action of the child's placement (R, p), P = skew(p),
    and A = [[A, B], [B^T, D]] is symmetric. With A' = R A R^T, B' = R B R^T, D' = R D R^T:
    X A X^T = [[A', B' - A' P], [B'^T + P A', D' + P B' - B'^T P - P A' P]], which costs a
    third of the two dense 6x6 products. W (6, 3, 3): scratch.
    """
    Ap, Bp, Dp, AP, PB = W[1], W[2], W[3], W[4], W[5]
    _k_rot_block(R, A, 0, 0, W[0], Ap)
    _k_rot_block(R, A, 0, 3, W[0], Bp)
    _k_rot_block(R, A, 3, 3, W[0], Dp)
    p0, p1, p2 = p[0], p[1], p[2]
    for r in range(3):
        AP[r, 0] = Ap[r, 1] * p2 - Ap[r, 2] * p1
        AP[r, 1] = Ap[r, 2] * p0 - Ap[r, 0] * p2
        AP[r, 2] = Ap[r, 0] * p1 - Ap[r, 1] * p0
    for c in range(3):
        PB[0, c] = p1 * Bp[2, c] - p2 * Bp[1, c]
        PB[1, c] = p2 * Bp[0, c] - p0 * Bp[2, c]
        PB[2, c] = p0 * Bp[1, c] - p1 * Bp[0, c]
    for r in range(3):
        for c in range(3):
            out[r, c] += Ap[r, c]
            tr = Bp[r, c] - AP[r, c]
            out[r, 3 + c] += tr
            out[3 + c, r] += tr
    for c in range(3):
        # P (A' P), column c
        pap0 = p1 * AP[2, c] - p2 * AP[1, c]
        pap1 = p2 * AP[0, c] - p0 * AP[2, c]
        pap2 = p0 * AP[1, c] - p1 * AP[0, c]
        out[3, 3 + c] += Dp[0, c] + PB[0, c] + PB[c, 0] - pap0
        out[4, 3 + c] += Dp[1, c] + PB[1, c] + PB[c, 1] - pap1
        out[5, 3 + c] += Dp[2, c] + PB[2, c] + PB[c, 2] - pap2


def _k_base_acceleration(gravity: Any, a0: Any) -> None:
    """Spatial acceleration of the base, [-g; 0]: gravity as a fictitious acceleration."""
    for c in range(3):
        a0[c] = -gravity[c]
        a0[3 + c] = 0.0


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


def _k_fk(P: Any, qu: Any) -> None:
    """Joint placements into the workspace of P (no allocation).

    liM_i = (liR, lip) in the parent, oM_i = (oR, op) in the world.
    """
    jA, jR, jP = P.axis, P.placement_R, P.placement_p
    liR, oR, lip, op = P.R_parent, P.R_world, P.p_parent, P.p_world
    rot, t3 = P.rot, P.t3
    n = jA.shape[0]
    for i in range(n):
        Rp = jR[i]
        pp = jP[i]
        ax = jA[i]
        if not P.prismatic[i]:
            _k_rot(ax, qu[i], rot)
            _mm_into(Rp, rot, liR[i])
            for m in range(3):
                lip[i, m] = pp[m]
        else:
            for m in range(3):
                liR[i, m, 0] = Rp[m, 0]
                liR[i, m, 1] = Rp[m, 1]
                liR[i, m, 2] = Rp[m, 2]
                t3[m] = ax[m] * qu[i]
            for m in range(3):
                lip[i, m] = pp[m] + (Rp[m, 0] * t3[0] + Rp[m, 1] * t3[1] + Rp[m, 2] * t3[2])
        par = P.parent[i]
        if par < 0:
            for m in range(3):
                oR[i, m, 0] = liR[i, m, 0]
                oR[i, m, 1] = liR[i, m, 1]
                oR[i, m, 2] = liR[i, m, 2]
                op[i, m] = lip[i, m]
        else:
            _mm_into(oR[par], liR[i], oR[i])
            Ro = oR[par]
            for m in range(3):
                op[i, m] = (Ro[m, 0] * lip[i, 0] + Ro[m, 1] * lip[i, 1]
                            + Ro[m, 2] * lip[i, 2]) + op[par, m]


def _k_tip(P: Any, tip: Any) -> None:
    """Tip frame origin in the world [m] into ``tip`` (kinematics done)."""
    fj, fp = P.tip_joint, P.tip_offset
    oR, op = P.R_world, P.p_world
    R = oR[fj]
    for m in range(3):
        tip[m] = (R[m, 0] * fp[0] + R[m, 1] * fp[1] + R[m, 2] * fp[2]) + op[fj, m]


def _k_tip_jacobian(P: Any, tip: Any, J: Any) -> None:
    """Linear tip Jacobian [m/rad], world axes, URDF coordinates, into J (3, n).

    Kinematics and ``tip`` done.
    """
    jA, anc = P.axis, P.supports_tip
    oR, op = P.R_world, P.p_world
    w, r = P.w3, P.r3
    n = jA.shape[0]
    for j in range(n):
        for m in range(3):
            J[m, j] = 0.0
        if anc[j]:
            _mv_into(oR[j], jA[j], w)
            if not P.prismatic[j]:
                for m in range(3):
                    r[m] = tip[m] - op[j, m]
                J[0, j] = w[1] * r[2] - w[2] * r[1]
                J[1, j] = w[2] * r[0] - w[0] * r[2]
                J[2, j] = w[0] * r[1] - w[1] * r[0]
            else:
                for m in range(3):
                    J[m, j] = w[m]


def _k_contact_u(P: Any, qu: Any, vu: Any, tau_cu: Any) -> Any:
    """Gap [m], force [N] at (qu, vu) (URDF coordinates, kinematics done); tau_cu += J^T f."""
    J, tip, wn, wp = P.tip_jacobian, P.tip, P.wall_normal, P.wall_point
    n = J.shape[1]
    _k_tip(P, tip)
    g = 0.0
    for m in range(3):
        g += wn[m] * (tip[m] - wp[m])
    if g >= 0.0:
        return g, 0.0
    _k_tip_jacobian(P, tip, J)
    rate = 0.0
    if P.wall_damping > 0.0:
        for m in range(3):
            s = 0.0
            for j in range(n):
                s += J[m, j] * vu[j]
            rate += wn[m] * s
    F = -P.wall_stiffness * g - P.wall_damping * rate
    if F <= 0.0:
        return g, 0.0
    if P.has_wall:
        for j in range(n):
            s = 0.0
            for m in range(3):
                s += J[m, j] * wn[m]
            tau_cu[j] += F * s
    return g, F


def _k_bodies(P: Any, vu: Any) -> None:
    """First pass of the recursive algorithms (kinematics done), into the workspace of P.

    Joint motion subspaces S_i, body velocities v_i [m/s,
    rad/s], velocity-product accelerations c_i = v_i x S_i vu_i and bias forces
    p_i = v_i x* (I_i v_i), each in body i's frame (Pinocchio's conventions).
    """
    jA, inert = P.axis, P.inertia
    liR, lip = P.R_parent, P.p_parent
    vel, cb, pA, S = P.body_velocity, P.body_bias_acc, P.body_bias_force, P.motion_subspace
    v, h = P.v6, P.h6
    n = jA.shape[0]
    for i in range(n):
        ax = jA[i]
        for c in range(3):
            S[i, c] = 0.0
            S[i, 3 + c] = 0.0
        if not P.prismatic[i]:
            for c in range(3):
                S[i, 3 + c] = ax[c]
        else:
            for c in range(3):
                S[i, c] = ax[c]
        par = P.parent[i]
        if par >= 0:
            _k_motion_inv(liR[i], lip[i], vel[par], v)
        else:
            for c in range(6):
                v[c] = 0.0
        vi = vel[i]
        for c in range(6):
            vi[c] = v[c] + S[i, c] * vu[i]
        # c = vi x_m sq with sq = S_i vu_i
        lw, av = vi[0:3], vi[3:6]
        qi = vu[i]
        sl0, sl1, sl2 = S[i, 0] * qi, S[i, 1] * qi, S[i, 2] * qi
        sa0, sa1, sa2 = S[i, 3] * qi, S[i, 4] * qi, S[i, 5] * qi
        cb[i, 0] = av[1] * sl2 - av[2] * sl1 + lw[1] * sa2 - lw[2] * sa1
        cb[i, 1] = av[2] * sl0 - av[0] * sl2 + lw[2] * sa0 - lw[0] * sa2
        cb[i, 2] = av[0] * sl1 - av[1] * sl0 + lw[0] * sa1 - lw[1] * sa0
        cb[i, 3] = av[1] * sa2 - av[2] * sa1
        cb[i, 4] = av[2] * sa0 - av[0] * sa2
        cb[i, 5] = av[0] * sa1 - av[1] * sa0
        # pA = vi x_f (I vi)
        _mv_into(inert[i], vi, h)
        fl, fa = h[0:3], h[3:6]
        pA[i, 0] = av[1] * fl[2] - av[2] * fl[1]
        pA[i, 1] = av[2] * fl[0] - av[0] * fl[2]
        pA[i, 2] = av[0] * fl[1] - av[1] * fl[0]
        pA[i, 3] = av[1] * fa[2] - av[2] * fa[1] + lw[1] * fl[2] - lw[2] * fl[1]
        pA[i, 4] = av[2] * fa[0] - av[0] * fa[2] + lw[2] * fl[0] - lw[0] * fl[2]
        pA[i, 5] = av[0] * fa[1] - av[1] * fa[0] + lw[0] * fl[1] - lw[1] * fl[0]


def _k_aba(P: Any, qu: Any, vu: Any, tauu: Any, au: Any) -> None:
    """Featherstone's articulated-body algorithm (Pinocchio's conventions), kinematics done.

    Works in the workspace arrays of P (no allocation).
    """
    ji, inert, W3 = P.parent, P.inertia, P.congruence_scratch
    liR, lip = P.R_parent, P.p_parent
    cb, pA, U, S, acc = (P.body_bias_acc, P.body_bias_force, P.aba_U, P.motion_subspace,
                         P.body_acc)
    IA = P.body_inertia
    D, uu = P.aba_D, P.aba_u
    v, pa, ai, a0 = P.v6, P.pa6, P.ai6, P.a0
    Ia = P.Ia6
    n = ji.shape[0]
    _k_bodies(P, vu)
    for i in range(n):
        for a in range(6):
            for c in range(6):
                IA[i, a, c] = inert[i, a, c]
    for i in range(n - 1, -1, -1):
        Ui = U[i]
        _mv_into(IA[i], S[i], Ui)
        Di = _dot(S[i], Ui)
        D[i] = Di
        ui = tauu[i] - _dot(S[i], pA[i])
        uu[i] = ui
        par = ji[i]
        if par >= 0:
            for a in range(6):
                for c in range(6):
                    Ia[a, c] = IA[i, a, c] - Ui[a] * Ui[c] / Di
            _mv_into(Ia, cb[i], pa)
            r = ui / Di
            for a in range(6):
                pa[a] = pA[i, a] + pa[a] + Ui[a] * r
            _k_add_congruence(liR[i], lip[i], Ia, W3, IA[par])
            _k_force_act(liR[i], lip[i], pa, v)
            for a in range(6):
                pA[par, a] += v[a]
    _k_base_acceleration(P.gravity, a0)
    for i in range(n):
        par = ji[i]
        ap = a0 if par < 0 else acc[par]
        _k_motion_inv(liR[i], lip[i], ap, ai)
        for c in range(6):
            ai[c] += cb[i, c]
        qdd = (uu[i] - _dot(U[i], ai)) / D[i]
        for c in range(6):
            acc[i, c] = ai[c] + S[i, c] * qdd
        au[i] = qdd


def _k_nle(P: Any, out: Any) -> None:
    """Nonlinear effects h = C(q, v) v + g(q) [N m], URDF coordinates, into out (n,).

    Recursive Newton-Euler with zero joint acceleration (Pinocchio's nonLinearEffects);
    `_k_fk` and `_k_bodies` done. Gravity enters as the base acceleration -g.
    """
    ji, inert = P.parent, P.inertia
    liR, lip = P.R_parent, P.p_parent
    cb, pA, S, acc, f = (P.body_bias_acc, P.body_bias_force, P.motion_subspace, P.body_acc,
                         P.body_force)
    a0, h6 = P.a0, P.h6
    n = ji.shape[0]
    _k_base_acceleration(P.gravity, a0)
    for i in range(n):
        par = ji[i]
        ap = a0 if par < 0 else acc[par]
        _k_motion_inv(liR[i], lip[i], ap, acc[i])
        for c in range(6):
            acc[i, c] += cb[i, c]
        _mv_into(inert[i], acc[i], f[i])
        for c in range(6):
            f[i, c] += pA[i, c]
    for i in range(n - 1, -1, -1):
        out[i] = _dot(S[i], f[i])
        par = ji[i]
        if par >= 0:
            _k_force_act(liR[i], lip[i], f[i], h6)
            for c in range(6):
                f[par, c] += h6[c]


def _k_crba(P: Any, M: Any) -> None:
    """Joint-space inertia M(q) [kg m^2], URDF coordinates, full symmetric, into M (n, n).

    Composite rigid-body algorithm; `_k_fk` and `_k_bodies` done (uses S).
    """
    ji, inert, W3 = P.parent, P.inertia, P.congruence_scratch
    liR, lip = P.R_parent, P.p_parent
    S = P.motion_subspace
    Ic = P.body_inertia
    F, G = P.v6, P.h6
    n = ji.shape[0]
    for i in range(n):
        for a in range(6):
            for c in range(6):
                Ic[i, a, c] = inert[i, a, c]
    for i in range(n - 1, -1, -1):
        _mv_into(Ic[i], S[i], F)
        M[i, i] = _dot(S[i], F)
        j = i
        while ji[j] >= 0:
            _k_force_act(liR[j], lip[j], F, G)
            for c in range(6):
                F[c] = G[c]
            j = ji[j]
            M[i, j] = _dot(S[j], F)
            M[j, i] = M[i, j]
        par = ji[i]
        if par >= 0:
            _k_add_congruence(liR[i], lip[i], Ic[i], W3, Ic[par])


def _k_sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x


def _k_filtered_difference(a: float, ts: float, q: Any, qprev: Any, vh: Any, out: Any) -> None:
    """One sample of the filtered difference (`observer.velocity.FilteredDifferentiator`).

    v_hat <- a v_hat + (1 - a) (q - q_prev) / Ts, q_prev <- q, out = v_hat [rad/s] (n,);
    a = exp(-bandwidth Ts) is the discrete pole. qprev and vh are advanced in place.
    """
    for i in range(q.shape[0]):
        diff = (q[i] - qprev[i]) / ts
        vh[i] = a * vh[i] + (1.0 - a) * diff
        qprev[i] = q[i]
        out[i] = vh[i]


def _k_dahl_estimate(fc: Any, sigma1: Any, ts: float, v: Any, zh: Any, out: Any) -> None:
    """One sample of the Dahl estimate x4_hat (`observer.velocity.DahlEstimator`, eq 5).

    out = z_hat [N m] (n,) at this sample, then z_hat <- the exact solution of eq (5) over
    Ts with v [rad/s] held: z_inf + (z - z_inf) exp(-sigma1 |v| Ts / Fc), z_inf = Fc sgn v.
    """
    for i in range(v.shape[0]):
        zo = zh[i]
        zinf = fc[i] * _k_sign(v[i])
        decay = math.exp(-sigma1[i] * abs(v[i]) * ts / fc[i])
        zh[i] = zinf + (zo - zinf) * decay
        out[i] = zo


def _k_attenuator(Ck: Any, Ad: Any, Bd: Any, q_d: Any, q: Any, xi: Any, xi_next: Any,
                  u_inf: Any) -> None:
    """One sample of the H-infinity attenuator (eqs 35-36, `observer.hinf_observer`).

    u_inf = Ck xi [rad/s^2] (n,), then xi <- Ad xi + Bd (q - q_d) (the exact ZOH of the
    linear observer, xi (2 n,) advanced in place; xi_next (2 n,) is scratch).
    """
    n = q.shape[0]
    _mv_into(Ck, xi, u_inf)
    _mv_into(Ad, xi, xi_next)
    for r in range(2 * n):
        acc = 0.0
        for i in range(n):
            acc += Bd[r, i] * (q[i] - q_d[i])
        xi_next[r] += acc
    for r in range(2 * n):
        xi[r] = xi_next[r]


def _k_estimate(p: Any, m: Any, qprev: Any, vh: Any, zh: Any) -> None:
    """The estimates (x3, x4) into p.x3, p.x4 (`observer.joint_state.JointStateEstimator`).

    Full mode: the true v and Dahl state. Output mode: the filtered difference of q (state
    q_prev, v_hat) and the Dahl model driven by it (state z_hat).
    """
    q, v, z = m.q, m.v, m.z
    n = q.shape[0]
    x3, x4 = p.x3, p.x4
    if p.output_mode:
        _k_filtered_difference(p.diff_pole, p.diff_ts, q, qprev, vh, x3)
        if p.dahl_model:
            _k_dahl_estimate(p.dahl_coulomb, p.dahl_sigma1, p.dahl_ts, x3, zh, x4)
        else:
            for i in range(n):
                x4[i] = 0.0
    else:
        for i in range(n):
            x3[i] = v[i]
            x4[i] = z[i] if p.dahl_model else 0.0


def _k_model_terms(p: Any, q: Any, x3: Any) -> float:
    """The controller's model at (q, x3); returns the model's wall force F [N].

    Writes p.h = C(q, x3) x3 + G(q), p.M = M(q) and the contact feed-forward
    p.tau_c = J(q)^T F n of its wall model (eq 6).
    """
    plant = p.plant
    T = plant.T
    n = q.shape[0]
    qu, x3u, hu, hp, tc = p.q_urdf, p.x3_urdf, p.h_urdf, p.h, p.tau_c
    Mu, Mt, TM, J, Jp, tip = p.M_urdf, p.M, p.TM, p.tip_jacobian_urdf, p.tip_jacobian, p.tip
    ident = plant.identity
    if ident:
        for i in range(n):
            qu[i] = q[i]
            x3u[i] = x3[i]
    else:
        _mv_into(T, q, qu)
        _mv_into(T, x3, x3u)
    _k_fk(plant, qu)
    _k_bodies(plant, x3u)
    _k_nle(plant, hu)
    _k_crba(plant, Mu)
    # contact feed-forward tau_c = J^T (F n) of the controller's wall model (eq 6)
    F = 0.0
    for i in range(n):
        tc[i] = 0.0
    wn = p.wall_normal
    if p.jacobian_feedforward and p.has_wall_model:
        _k_tip(plant, tip)
        g = 0.0
        for r in range(3):
            g += wn[r] * (tip[r] - p.wall_point[r])
        if g < 0.0:
            F = -p.wall_stiffness * g - p.wall_damping * 0.0
            if not F > 0.0:
                F = 0.0
        if F != 0.0:
            _k_tip_jacobian(plant, tip, J)
            if ident:
                for r in range(3):
                    for i in range(n):
                        Jp[r, i] = J[r, i]
            else:
                _mm_into(J, T, Jp)
            for i in range(n):
                acc = 0.0
                for r in range(3):
                    acc += Jp[r, i] * (F * wn[r])
                tc[i] = acc
    if ident:
        for i in range(n):
            hp[i] = hu[i]
        for a in range(n):
            for c in range(n):
                Mt[a, c] = Mu[a, c]
    else:
        _mtv_into(T, hu, hp)
        _mm_into(T.T, Mu, TM)  # M = (T^T Mu) T
        _mm_into(TM, T, Mt)
    return F


def _k_smc(p: Any, state: Any, m: Any, u: Any) -> None:
    """One sample of `SlidingModeController.torque` (law 13, observers 35-36) into u (n,).

    The compiled law's door signature (`pegasus.control.compiled`): p, the law's named
    parameters (`pegasus.integration.controller_params.SmcParams`: gains, options, the
    controller's model ``p.plant``, observer matrices, scratch, telemetry); state
    [x1, eta, q_prev, v_hat, z_hat, xi] (7 n,), advanced in place; m, the sample
    (`pegasus.control.compiled.Sample`: m.q measured positions [rad], m.v, m.z true velocity
    and Dahl state, read in full mode only). Writes p.telemetry (4 n + 1,):
    [s, u_inf, x3, x4, model contact force F]. Same equations in the same order as the
    Python controller, so the same torque to rounding.
    """
    q = m.q
    n = q.shape[0]
    qd, lam, mu, nu, beta, sigma0, phi = p.q_d, p.lambda_, p.mu, p.nu, p.beta, p.sigma0, p.phi
    x2, x3, x4, uinf, s, sw, inner = p.x2, p.x3, p.x4, p.u_inf, p.s, p.switch, p.inner
    hp, tc, Mt = p.h, p.tau_c, p.M
    tele = p.telemetry
    x1 = state[0:n]
    eta = state[n : 2 * n]
    qprev = state[2 * n : 3 * n]
    vh = state[3 * n : 4 * n]
    zh = state[4 * n : 5 * n]
    xi = state[5 * n : 7 * n]
    for i in range(n):
        x2[i] = q[i] - qd[i]
    _k_estimate(p, m, qprev, vh, zh)
    # u_inf = Ck xi, then xi <- Ad xi + Bd (q - q_d) (eq 35-36, exact ZOH)
    if p.has_attenuator:
        _k_attenuator(p.Ck, p.Ad, p.Bd, p.attenuator_q_d, q, xi, p.xi_next, uinf)
    else:
        for i in range(n):
            uinf[i] = 0.0
    for i in range(n):
        s[i] = nu[i] * x1[i] + mu[i] * x2[i] + x3[i] - eta[i]
        if p.boundary_layer:
            sw[i] = min(max(s[i] / phi[i], -1.0), 1.0)
        else:
            sw[i] = _k_sign(s[i])
        if p.printed_law:
            inner[i] = x2[i] + x3[i] - uinf[i] + lam[i] * s[i]
        else:
            inner[i] = nu[i] * x2[i] + mu[i] * x3[i] - uinf[i] + lam[i] * s[i]
        if p.beta_in_acceleration:
            inner[i] = inner[i] + beta[i] * sw[i]
    F = _k_model_terms(p, q, x3)
    for i in range(n):
        acc = 0.0
        for c in range(n):
            acc += Mt[i, c] * inner[c]
        u[i] = hp[i] + sigma0[i] * x3[i] + x4[i] - tc[i] - acc
        if not p.beta_in_acceleration:
            u[i] = u[i] - beta[i] * sw[i]
    ts = p.integrator_ts
    for i in range(n):
        x1[i] = x1[i] + ts * x2[i]
        eta[i] = eta[i] + ts * uinf[i]
        tele[i] = s[i]
        tele[n + i] = uinf[i]
        tele[2 * n + i] = x3[i]
        tele[3 * n + i] = x4[i]
    tele[4 * n] = F


def _k_ct(p: Any, state: Any, m: Any, u: Any) -> None:
    """One sample of `ComputedTorqueController` into u (n,) [N m].

    u = M(q) (-Kp x2 - Kd x3) + C(q, x3) x3 + G(q) + sigma0 x3 + x4 - tau_c(q).

    The door signature of `pegasus.control.compiled`. p: `CtParams` (the controller's model
    ``p.plant`` and wall, gains, the estimators' constants, scratch); state
    [q_prev, v_hat, z_hat] (3 n,) of the estimators (output mode). The same estimators
    (`_k_estimate`) and model terms (`_k_model_terms`) as the paper's law `_k_smc`. Writes
    p.telemetry (2 n,): [x3, x4].
    """
    q = m.q
    n = q.shape[0]
    x3, x4, a, hp, tc, Mt = p.x3, p.x4, p.inner, p.h, p.tau_c, p.M
    _k_estimate(p, m, state[0:n], state[n : 2 * n], state[2 * n : 3 * n])
    for i in range(n):
        a[i] = -p.kp[i] * (q[i] - p.q_d[i]) - p.kd[i] * x3[i]
    _k_model_terms(p, q, x3)
    for i in range(n):
        acc = 0.0
        for c in range(n):
            acc += Mt[i, c] * a[c]
        u[i] = acc + hp[i] + p.sigma0[i] * x3[i] + x4[i] - tc[i]
        p.telemetry[i] = x3[i]
        p.telemetry[n + i] = x4[i]


def _k_pd(p: Any, state: Any, m: Any, u: Any) -> None:
    """One sample of `PDGravityController`: u = G(q) - Kp (q - q_d) - Kd x3 + tau_ff [N m].

    The door signature of `pegasus.control.compiled`. p: `PdParams` (the controller's model
    ``p.plant``, gains, feed-forward, the filtered difference's pole and sample time,
    scratch); state [q_prev, v_hat] (2 n,) of the filtered difference (output mode); x3 is
    m.v in full mode. Writes p.telemetry (n,): x3.
    """
    plant = p.plant
    q = m.q
    n = q.shape[0]
    x3, qu, zero, hu, g = p.x3, p.q_urdf, p.zero, p.h_urdf, p.g
    qprev = state[0:n]
    vh = state[n : 2 * n]
    if p.output_mode:
        _k_filtered_difference(p.diff_pole, p.diff_ts, q, qprev, vh, x3)
    else:
        for i in range(n):
            x3[i] = m.v[i]
    # G(q) = T^T g_urdf(T q): the recursive Newton-Euler terms at zero velocity
    if plant.identity:
        for i in range(n):
            qu[i] = q[i]
    else:
        _mv_into(plant.T, q, qu)
    _k_fk(plant, qu)
    _k_bodies(plant, zero)
    _k_nle(plant, hu)
    if plant.identity:
        for i in range(n):
            g[i] = hu[i]
    else:
        _mtv_into(plant.T, hu, g)
    for i in range(n):
        u[i] = g[i] - p.kp[i] * (q[i] - p.q_d[i]) - p.kd[i] * x3[i] + p.tau_ff[i]
        p.telemetry[i] = x3[i]


def _k_rhs(P: Any, t: float, y: Any, tau: Any, out: Any) -> None:
    """The plant's right-hand side (same equations as `_Plant.rhs`) into ``out``."""
    qu, vu, tm, dz, au, tauu = P.q_urdf, P.v_urdf, P.tau_total, P.z_rate, P.a_urdf, P.tau_urdf
    n = qu.shape[0]
    for m in range(n):
        tm[m] = tau[m]
        dz[m] = 0.0
    if P.has_w1:
        for m in range(n):
            tm[m] += P.w1_amplitude[m] * math.sin(P.w1_omega[m] * t + P.w1_phase[m]) \
                + P.w1_offset[m]
    if P.has_friction:
        for m in range(n):
            vm = y[n + m]
            tm[m] -= P.sigma0[m] * vm + y[2 * n + m]
            dz[m] = P.sigma1[m] * vm - P.sigma1_fc[m] * abs(vm) * y[2 * n + m]
        if P.has_w2:
            for m in range(n):
                dz[m] += P.w2_amplitude[m] * math.sin(P.w2_omega[m] * t + P.w2_phase[m]) \
                    + P.w2_offset[m]
    if P.identity:
        for m in range(n):
            qu[m] = y[m]
            vu[m] = y[n + m]
            tauu[m] = tm[m]
    else:
        _mv_into(P.T, y[0:n], qu)
        _mv_into(P.T, y[n : 2 * n], vu)
        _mv_into(P.T_inv_T, tm, tauu)
    if P.generated:
        # the chain's generated kinematics, contact and ABA (`pegasus.integration.codegen`)
        mode = P.chain_mode
        mode[0] = 1.0
        _call_chain(P.chain_address, qu, vu, tauu, P.chain_constants, mode, au,
                    P.sample_info)  # info: scratch here
    else:
        _k_fk(P, qu)
        if P.has_wall:
            _k_contact_u(P, qu, vu, tauu)
        _k_aba(P, qu, vu, tauu, au)
    for m in range(n):
        out[m] = y[n + m]
        out[2 * n + m] = dz[m]
    if P.identity:
        for m in range(n):
            out[n + m] = au[m]
    else:
        _mv_into(P.T_inv, au, out[n : 2 * n])


def _k_sample_info(P: Any, y: Any, out: Any) -> None:
    """[gap, force, tip_x, tip_y, tip_z] at the state y."""
    qu, vu, tc = P.q_urdf, P.v_urdf, P.tau_contact
    n = qu.shape[0]
    if P.identity:
        for m in range(n):
            qu[m] = y[m]
            vu[m] = y[n + m]
    else:
        _mv_into(P.T, y[0:n], qu)
        _mv_into(P.T, y[n : 2 * n], vu)
    if P.generated:
        mode = P.chain_mode
        mode[0] = 0.0
        _call_chain(P.chain_address, qu, vu, tc, P.chain_constants, mode, P.a_urdf, out)
        g, F = out[0], out[1]
    else:
        _k_fk(P, qu)
        for m in range(n):
            tc[m] = 0.0
        g, F = _k_contact_u(P, qu, vu, tc)
        _k_tip(P, out[2:5])
    out[0] = g if P.has_wall else math.inf
    out[1] = F if P.has_wall else 0.0


def _k_gap(P: Any, y: Any) -> float:
    info = P.sample_info
    _k_sample_info(P, y, info)
    return float(info[0])


def _k_dp(P: Any, t: float, y: Any, f0: Any, h: float, tau: Any, rtol: float, atol: float,
          ynew: Any, fnew: Any, K: Any) -> float:
    """One Dormand-Prince 5(4) step into ynew, fnew; returns the scaled error norm."""
    N = y.shape[0]
    for m in range(N):
        K[0, m] = f0[m]
    yi = P.stage_state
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
    has_wall, has_friction = P.has_wall, P.has_friction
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
        for m in range(y.shape[0]):
            y[m] = ynew[m]
            f0[m] = fnew[m]
        if retrying:
            h = max(h_resume, h)
        else:
            h *= min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** -0.2))
        retrying = False
    return _ST_DONE, t, h, 0.0, h, max_gap, t


def _k_interval(P: Any, t: float, y: Any, f0: Any, h: float, h_max: float, t_next: float,
                tau: Any, rtol: float, atol: float, max_speed: float, in_contact: bool,
                max_gap: float, ctr: Any, max_evals: int, ws: Any, max_steps: int,
                sinfo: Any) -> Any:
    """One control interval for a controller in Python, in one call instead of three.

    The right-hand side at the sample into f0, `_k_advance`, and when that is done the sample
    information at the interval's end into sinfo. Returns what `_k_advance` returns.
    """
    _k_rhs(P, t, y, tau, f0)
    ctr[3] += 1
    res = _k_advance(P, t, y, f0, h, h_max, t_next, tau, rtol, atol, max_speed, in_contact,
                     max_gap, ctr, max_evals, ws, max_steps)
    if res[0] == _ST_DONE:
        _k_sample_info(P, y, sinfo)
    return res


def _k_samples(lp: Any, ls: Any, tele: Any, P: Any, y: Any, f0: Any, sinfo: Any,
               tau: Any, qm: Any, t0: float, Ts: float, k: int, n_samples: int, t_end: float,
               h: float, h_max: float, rtol: float, atol: float, max_speed: float,
               in_contact: bool, max_gap: float, ctr: Any, max_evals: int, ws: Any,
               max_steps: int, noise: Any, has_noise: bool, out_t: Any, out_y: Any,
               out_tau: Any, out_info: Any, out_tele: Any) -> Any:
    """Control samples k, k+1, ... of the closed loop with a compiled law, in one call.

    The door of `pegasus.control.compiled`: the law ``_law(lp, ls, sample, tau)`` is a
    compiled (numba) function, lp its parameters (a named tuple), ls its state array, tele
    the array it leaves its telemetry in (length 0: none). ``_law`` is a global of this
    function: the paper's `_k_smc` here (so that this loop is cached on disk like every
    kernel), a user's law in the copy `samples_loop` makes. Per sample the same sequence
    as the Python loop of `simulate`: measure (q + w0 from ``noise[k]``), the law into
    ``tau``, a record row (t, y, tau, sample info, telemetry) into the ``out_*`` arrays,
    then the interval (`_k_interval`: the right-hand side at the sample, `_k_advance`,
    the sample information at its end). It returns to Python, which does the rest, when an
    interval needs it (a wall crossing to locate, a step-count slice, a failure: the status
    of `_k_advance` with k the interval's sample), when the torque is not finite
    (_ST_TORQUE, not recorded), after ``max_steps`` steps at a sample boundary or with the
    output arrays full (_ST_PAUSE, resume at k), or at the end (_ST_ALL_SAMPLES).

    Returns (status, k, t, h, g_end, h_step, max_gap, t_bad, rows written).
    """
    n = y.shape[0] // 3
    rows = 0
    cap = out_t.shape[0]
    steps0 = ctr[0]
    t = t0
    while k <= n_samples:
        if rows >= cap or (max_steps >= 0 and ctr[0] - steps0 >= max_steps):
            return _ST_PAUSE, k, t, h, 0.0, h, max_gap, t, rows
        t = t0 + k * Ts
        if k == n_samples and t_end - t < 1e-12:
            t = t_end
        for i in range(n):
            qm[i] = y[i] + noise[k, i] if has_noise else y[i]
        _law(lp, ls, Sample(t, qm, y[n : 2 * n], y[2 * n : 3 * n], sinfo[1], Ts), tau)
        for i in range(n):
            if not math.isfinite(tau[i]):
                return _ST_TORQUE, k, t, h, 0.0, h, max_gap, t, rows
        out_t[rows] = t
        for m in range(3 * n):
            out_y[rows, m] = y[m]
        for i in range(n):
            out_tau[rows, i] = tau[i]
        for m in range(5):
            out_info[rows, m] = sinfo[m]
        for m in range(tele.shape[0]):
            out_tele[rows, m] = tele[m]
        rows += 1
        t_next = min(t0 + (k + 1) * Ts, t_end)
        if t_next <= t + 1e-15:
            return _ST_ALL_SAMPLES, k, t, h, 0.0, h, max_gap, t, rows
        status, t, h, g_end, h_c, mg, t_bad = _k_interval(
            P, t, y, f0, h, h_max, t_next, tau, rtol, atol, max_speed, in_contact, max_gap,
            ctr, max_evals, ws, max_steps, sinfo,
        )
        if not in_contact:
            max_gap = mg
        if status != _ST_DONE:
            return status, k, t, h, g_end, h_c, max_gap, t_bad, rows
        t = t_next
        k += 1
    return _ST_ALL_SAMPLES, k, t, h, 0.0, h, max_gap, t, rows


_law = _k_smc  # the law `_k_samples` calls (see `samples_loop`)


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
    "_mm_into", "_mv_into", "_mtv_into", "_dot", "_k_force_act", "_k_motion_inv",
    "_k_rot_block", "_k_add_congruence", "_k_base_acceleration",
    "_k_rot", "_k_fk", "_k_tip",
    "_k_tip_jacobian", "_k_contact_u", "_k_bodies", "_k_aba", "_k_nle", "_k_crba", "_k_sign",
    "_k_filtered_difference", "_k_dahl_estimate", "_k_attenuator",
    "_k_estimate", "_k_model_terms", "_k_smc", "_k_ct", "_k_pd", "_k_rhs", "_k_sample_info",
    "_k_gap", "_k_dp", "_hermite_root", "_k_reversal", "_k_advance", "_k_interval", "_k_samples",

    "_k_check",
)
_KERNELS: dict[str, Any] = {}
_INLINE = ("_mm_into", "_mv_into", "_mtv_into", "_dot", "_k_force_act", "_k_motion_inv",
           "_k_rot_block", "_k_add_congruence",
           "_k_base_acceleration", "_k_rot", "_k_tip", "_k_rhs", "_k_gap", "_k_estimate",
           "_k_model_terms", "_k_filtered_difference", "_k_dahl_estimate", "_k_attenuator")




def _call_chain(addr: int, q: Any, v: Any, tau: Any, mf: Any, mode: Any, a: Any,
                info: Any) -> None:
    """Call the generated chain function at addr (`_compiled` puts numba's intrinsic here)."""
    raise RuntimeError("generated chain dynamics need the compiled kernels")


def numba_available() -> bool:
    """True if numba can be imported (the "compiled" method is then available)."""
    try:
        importlib.import_module("numba")
    except ImportError:
        return False
    return True


def _no_nrt() -> dict[str, bool]:
    """``{"_nrt": False}`` where numba has that (private, long-standing) option, else {}.

    Without it the kernels are the same code with reference counting: correct, ~2x slower.
    """
    cpu = importlib.import_module("numba.core.cpu")
    return {"_nrt": False} if hasattr(getattr(cpu, "CPUTargetOptions", None), "_nrt") else {}


def _compiled() -> dict[str, Any]:
    """The numba-compiled kernels (compiled once, cached on disk by numba).

    Compiled without numba's reference-counting runtime (``_nrt=False``): the kernels
    allocate nothing (every array they touch is an argument, a view of one, or in P), so
    they need no reference counts, and numba's increments and decrements of the meminfo of
    each of P's ~27 arrays at every non-inlined call cost ~0.4 us per call (the 10 s paper
    run: 0.226 s -> 0.092 s). A kernel that allocated would not compile.
    """
    if not _KERNELS:
        numba = importlib.import_module("numba")
        from pegasus.integration._numba_cache import kernel_cache_ok

        cache = kernel_cache_ok()  # numba's pickles only in the verified private folder
        g = globals()
        g["_call_chain"] = importlib.import_module(
            "pegasus.integration._chain_call"
        ).call_chain
        for name in _KERNEL_NAMES:
            _KERNELS[name + "_py"] = g[name]
        for name in _KERNEL_NAMES:
            opts = {"inline": "always"} if name in _INLINE else {}
            g[name] = numba.njit(cache=cache, nogil=True, **_no_nrt(), **opts)(g[name])
        g["_law"] = g["_k_smc"]  # the law of the cached `_k_samples`, resolved when compiled
        for name in _KERNEL_NAMES:
            _KERNELS[name] = g[name]
    return _KERNELS


_LOOPS: dict[Any, Any] = {}
_BUILTIN_LAWS = ("_k_pd", "_k_ct")  # laws of pegasus besides `_k_smc` whose loops are disk-cached


def samples_loop(law: Any) -> Any:
    """`_k_samples` calling ``law`` (a numba function): compiled once per law and process.

    The paper's law gets the module's own, disk-cached `_k_samples`. For any other law the
    loop is the same code with ``_law`` bound to it. pegasus' own laws (`_BUILTIN_LAWS`, with
    parameter types of their own, which key their entries of the shared disk cache) are
    cached; a user's law is compiled in memory: numba's cache keys a loop by its argument
    types, not by the law it calls, so a cached loop could run another law of the same
    parameter type.
    """
    kern = _compiled()
    if law is kern["_k_smc"]:
        return kern["_k_samples"]
    loop = _LOOPS.get(law)
    if loop is None:
        numba = importlib.import_module("numba")
        from pegasus.integration._numba_cache import kernel_cache_ok

        builtin = any(law is kern[name] for name in _BUILTIN_LAWS)
        src = kern["_k_samples_py"]
        fn = types.FunctionType(src.__code__, {**globals(), "_law": law}, "_k_samples")
        fn.__doc__ = src.__doc__
        cache = builtin and kernel_cache_ok()
        loop = numba.njit(cache=cache, nogil=True, **_no_nrt())(fn)
        if not builtin:
            from pegasus.integration import compile_clock

            compile_clock.quiet(loop)
            compile_clock.quiet(law)
        _LOOPS[law] = loop
    return loop

