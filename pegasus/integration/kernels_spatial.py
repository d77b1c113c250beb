"""Compiled kernels, part 1: small linear algebra and spatial algebra (scalar loops).

Matrix products into preallocated outputs, and Pinocchio's spatial conventions (motion
[v; w], force [f; n]): force action, inverse motion transform, congruence of a spatial
inertia. Valid (slow) Python; `pegasus.integration.kernels._compiled` compiles them.
"""

from __future__ import annotations

from typing import Any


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
