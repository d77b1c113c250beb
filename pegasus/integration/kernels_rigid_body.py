"""Compiled kernels, part 2: rigid-body algorithms on the chain (`PlantArrays` P).

Forward kinematics, the tip and its Jacobian, the wall's torque, body velocities, the
articulated-body algorithm, the recursive Newton-Euler terms and the composite-rigid-body
mass matrix. Valid (slow) Python; `pegasus.integration.kernels._compiled` compiles them.
"""

from __future__ import annotations

import math
from typing import Any

from pegasus.integration.kernels_spatial import (
    _dot,
    _k_add_congruence,
    _k_force_act,
    _k_motion_inv,
    _mm_into,
    _mv_into,
)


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
