"""The source of the generated chain dynamics: expressions with the model constants folded.

An `_Emitter` builds the body of ``chain_dynamics`` line by line from expressions that are
Python floats (model constants, folded: products by 0 and 1 vanish) or strings (runtime
values, each named once, ``t123 = ...``): forward kinematics and the tip (the generic
`_k_fk`, `_k_tip`), the wall contact (`_k_contact_u`) and Featherstone's ABA (`_k_aba`), in
Pinocchio's spatial conventions (motion [v; w], force [f; n]). :func:`chain_source` returns
the whole text; `pegasus.integration.codegen` compiles and caches it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pegasus.integration.layouts import (
    FORCE,
    GAP,
    GRAVITY,
    MODE,
    MODE_SAMPLE_INFO,
    TIP,
    WALL_DAMPING,
    WALL_NORMAL,
    WALL_POINT,
    WALL_STIFFNESS,
)

__all__ = [
    "chain_source",
]


Expr = float | str


def _is_name(e: str) -> bool:
    """A variable or an argument element (``t12``, ``q[0]``): no need to name it again."""
    return e.isidentifier() or (e.endswith("]") and e.split("[")[0].isidentifier()
                                and e.count("[") == 1)


def _mul(a: Expr, b: Expr) -> Expr:
    """A * b, folded: constants multiply now, and 0, 1 and -1 vanish."""
    if isinstance(a, float) and isinstance(b, float):
        return a * b
    if isinstance(a, float):
        a, b = b, a
    if isinstance(b, float):
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
        if b == -1.0:
            return f"(-{a})"
        return f"({a} * {b!r})"
    return f"({a} * {b})"


def _add(*terms: Expr) -> Expr:
    """The sum of the terms: the constants summed now, zeros dropped."""
    const = 0.0
    sym: list[str] = []
    for t in terms:
        if isinstance(t, float):
            const += t
        else:
            sym.append(t)
    if not sym:
        return const
    if const != 0.0:
        sym.append(repr(const))
    return sym[0] if len(sym) == 1 else "(" + " + ".join(sym) + ")"


def _neg(a: Expr) -> Expr:
    return -a if isinstance(a, float) else f"(-{a})"


def _sub(a: Expr, b: Expr) -> Expr:
    return _add(a, _neg(b))


def _cross(a: Sequence[Expr], b: Sequence[Expr]) -> list[Expr]:
    return [
        _sub(_mul(a[1], b[2]), _mul(a[2], b[1])),
        _sub(_mul(a[2], b[0]), _mul(a[0], b[2])),
        _sub(_mul(a[0], b[1]), _mul(a[1], b[0])),
    ]


class _Emitter:
    """Lines of the generated body; `name` gives a runtime expression a variable."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.k = 0

    def name(self, e: Expr) -> Expr:
        if isinstance(e, float) or _is_name(e):
            return e
        v = f"t{self.k}"
        self.k += 1
        self.lines.append(f"{v} = {e}")
        return v

    def vec(self, es: Sequence[Expr]) -> list[Expr]:
        return [self.name(e) for e in es]

    def dot(self, a: Sequence[Expr], b: Sequence[Expr]) -> Expr:
        return self.name(_add(*[_mul(x, y) for x, y in zip(a, b, strict=True)]))

    def matvec(self, A: Sequence[Sequence[Expr]], x: Sequence[Expr]) -> list[Expr]:
        return [self.dot(row, x) for row in A]


def _const(x: Any) -> float:
    return float(x) + 0.0  # -0.0 -> 0.0


def _rotation(e: _Emitter, axis: np.ndarray, i: int) -> list[list[Expr]]:
    """Rotation of revolute joint i about its unit axis by q[i] (c_i, s_i emitted)."""
    c, s = f"c{i}", f"s{i}"
    e.lines.append(f"{c} = math.cos(q[{i}])")
    e.lines.append(f"{s} = math.sin(q[{i}])")
    nz = [k for k in range(3) if axis[k] != 0.0]
    if len(nz) == 1 and abs(axis[nz[0]]) == 1.0:
        k = nz[0]
        sk: Expr = s if axis[k] > 0 else _neg(s)
        R: list[list[Expr]] = [[0.0] * 3 for _ in range(3)]
        R[k][k] = 1.0
        a1, a2 = (k + 1) % 3, (k + 2) % 3
        R[a1][a1], R[a2][a2] = c, c
        R[a1][a2], R[a2][a1] = _neg(sk), sk
        return R
    x, y, z = (_const(a) for a in axis)
    t = e.name(f"(1.0 - {c})")
    return [
        [_add(c, _mul(t, x * x)), _sub(_mul(t, x * y), _mul(s, z)),
         _add(_mul(t, x * z), _mul(s, y))],
        [_add(_mul(t, x * y), _mul(s, z)), _add(c, _mul(t, y * y)),
         _sub(_mul(t, y * z), _mul(s, x))],
        [_sub(_mul(t, x * z), _mul(s, y)), _add(_mul(t, y * z), _mul(s, x)),
         _add(c, _mul(t, z * z))],
    ]


def _matmul(e: _Emitter, A: list[list[Expr]], B: list[list[Expr]]) -> list[list[Expr]]:
    n, m, k = len(A), len(B[0]), len(B)
    return [[e.name(_add(*[_mul(A[r][j], B[j][c]) for j in range(k)])) for c in range(m)]
            for r in range(n)]


def _motion_inv(
    e: _Emitter, R: list[list[Expr]], p: Sequence[Expr], m: Sequence[Expr]
) -> list[Expr]:
    """R^T (m_l - p x m_a), R^T m_a (the generic `_k_motion_inv`)."""
    px = _cross(p, m[3:6])
    d = e.vec([_sub(m[k], px[k]) for k in range(3)])
    out = [e.dot([R[0][c], R[1][c], R[2][c]], d) for c in range(3)]
    out += [e.dot([R[0][c], R[1][c], R[2][c]], m[3:6]) for c in range(3)]
    return out


def _force_transform(R: list[list[Expr]], p: Sequence[Expr]) -> list[list[Expr]]:
    """X = [[R, 0], [skew(p) R, R]], the force action of a placement (R, p)."""
    Q = [[_sub(_mul(p[(r + 1) % 3], R[(r + 2) % 3][c]), _mul(p[(r + 2) % 3], R[(r + 1) % 3][c]))
          for c in range(3)] for r in range(3)]
    X: list[list[Expr]] = [[0.0] * 6 for _ in range(6)]
    for r in range(3):
        for c in range(3):
            X[r][c] = R[r][c]
            X[3 + r][3 + c] = R[r][c]
            X[3 + r][c] = Q[r][c]
    return X


@dataclass(frozen=True)
class _Chain:
    """The model constants of a packed chain (`pegasus.integration.kernel_params`)."""

    parent: list[int]  # parent joint index, -1 for the base
    revolute: list[bool]  # else prismatic
    axis: np.ndarray  # (n, 3) joint axes in the joint frame
    inertia: np.ndarray  # (n, 6, 6) spatial inertias, Pinocchio's [f; n] convention
    placement_R: np.ndarray  # (n, 3, 3) joint placements in the parent
    placement_p: np.ndarray  # (n, 3) [m]
    gravity: np.ndarray  # (3,) [m/s^2]
    tip_joint: int
    tip_offset: np.ndarray  # (3,) tip frame origin in its joint [m]
    supports_tip: list[bool]  # the joints between the base and the tip

    @classmethod
    def unpack(cls, P: Any) -> _Chain:
        """From a `ChainModel` or a `PlantArrays` (the same fields, read by name)."""
        return cls(
            parent=[int(j) for j in P.parent], revolute=[not bool(k) for k in P.prismatic],
            axis=P.axis, inertia=P.inertia, placement_R=P.placement_R,
            placement_p=P.placement_p, gravity=P.chain_constants[GRAVITY : GRAVITY + 3],
            tip_joint=int(P.tip_joint), tip_offset=P.tip_offset,
            supports_tip=[bool(x) for x in P.supports_tip],
        )

    @property
    def n(self) -> int:
        return len(self.parent)


@dataclass
class _Kinematics:
    """Expressions of the joint placements and of the tip.

    In the parent (liR, lip), in the world for the tip's supports (oR, op), and the tip's
    world position.
    """

    liR: list[list[list[Expr]]]
    lip: list[list[Expr]]
    oR: dict[int, list[list[Expr]]]
    op: dict[int, list[Expr]]
    tip: list[Expr]


def _emit_kinematics(e: _Emitter, ch: _Chain) -> _Kinematics:
    """Forward kinematics (the generic `_k_fk` and `_k_tip`)."""
    liR: list[list[list[Expr]]] = []
    lip: list[list[Expr]] = []
    for i in range(ch.n):
        Rp: list[list[Expr]] = [[_const(ch.placement_R[i, r, c]) for c in range(3)]
                                for r in range(3)]
        pp: list[Expr] = [_const(ch.placement_p[i, r]) for r in range(3)]
        if ch.revolute[i]:
            liR.append(_matmul(e, Rp, _rotation(e, ch.axis[i], i)))
            lip.append(pp)
        else:
            liR.append(Rp)
            t3 = [_mul(f"q[{i}]", _const(ch.axis[i, m])) for m in range(3)]
            lip.append(e.vec([_add(pp[r], *[_mul(Rp[r][k], t3[k]) for k in range(3)])
                              for r in range(3)]))
    oR: dict[int, list[list[Expr]]] = {}
    op: dict[int, list[Expr]] = {}
    for i in range(ch.n):
        if not ch.supports_tip[i]:
            continue
        par = ch.parent[i]
        if par < 0:
            oR[i], op[i] = liR[i], lip[i]
        else:
            oR[i] = _matmul(e, oR[par], liR[i])
            op[i] = e.vec([_add(*[_mul(oR[par][r][k], lip[i][k]) for k in range(3)], op[par][r])
                           for r in range(3)])
    fj = ch.tip_joint
    tip = e.vec([_add(*[_mul(oR[fj][r][k], _const(ch.tip_offset[k])) for k in range(3)],
                      op[fj][r]) for r in range(3)])
    return _Kinematics(liR, lip, oR, op, tip)


def _emit_contact(e: _Emitter, ch: _Chain, kin: _Kinematics) -> None:
    """Gap, wall force and joint torques fc_j = F (J^T n)_j of eq (6) (`_k_contact_u`).

    Then the sample information, and a return when only the kinematics are asked for.
    """
    n, L, tip = ch.n, e.lines, kin.tip
    nrm, pt = WALL_NORMAL, WALL_POINT  # the layout of mf (`pegasus.integration.layouts`)
    L.append(f"nx, ny, nz = mf[{nrm}], mf[{nrm + 1}], mf[{nrm + 2}]")
    L.append(f"g = nx * ({tip[0]} - mf[{pt}]) + ny * ({tip[1]} - mf[{pt + 1}]) "
             f"+ nz * ({tip[2]} - mf[{pt + 2}])")
    L.append("F = 0.0")
    for j in range(n):
        L.append(f"fc{j} = 0.0")
    L.append("if g < 0.0:")
    body = _Emitter()  # the tip Jacobian only where the tip penetrates
    body.k = e.k
    J: list[list[Expr]] = [[0.0] * n for _ in range(3)]
    for j in range(n):
        if not ch.supports_tip[j]:
            continue
        w = body.vec([_add(*[_mul(kin.oR[j][r][k], _const(ch.axis[j, k])) for k in range(3)])
                      for r in range(3)])
        if ch.revolute[j]:
            r_ = body.vec([_sub(tip[m], kin.op[j][m]) for m in range(3)])
            col = body.vec(_cross(w, r_))
        else:
            col = w
        for m in range(3):
            J[m][j] = col[m]
    jv = [body.dot(J[m], [f"v[{j}]" for j in range(n)]) for m in range(3)]
    body.lines.append(f"rate = nx * {jv[0]} + ny * {jv[1]} + nz * {jv[2]}")
    body.lines.append(f"F = -mf[{WALL_STIFFNESS}] * g - mf[{WALL_DAMPING}] * rate")
    body.lines.append("if F > 0.0:")
    for j in range(n):
        if ch.supports_tip[j]:
            body.lines.append(f"    fc{j} = F * (nx * {J[0][j]} + ny * {J[1][j]} + nz * {J[2][j]})")
    body.lines.append("else:")
    body.lines.append("    F = 0.0")
    L.extend("    " + ln for ln in body.lines)
    e.k = body.k
    L.append(f"info[{GAP}] = g")
    L.append(f"info[{FORCE}] = F")
    for m in range(3):
        L.append(f"info[{TIP + m}] = {tip[m]}")
    L.append(f"if mode[{MODE}] == {MODE_SAMPLE_INFO}:")
    L.append("    return")


def _emit_aba(e: _Emitter, ch: _Chain, kin: _Kinematics) -> None:
    """Featherstone's articulated-body algorithm (`_k_bodies`, `_k_aba`) into a[i]."""
    n, liR, lip = ch.n, kin.liR, kin.lip
    # first pass: velocities v_i, velocity-product accelerations c_i, bias forces p_i
    S: list[list[Expr]] = []
    for i in range(n):
        ax: list[Expr] = [_const(a) for a in ch.axis[i]]
        zero: list[Expr] = [0.0, 0.0, 0.0]
        S.append(zero + ax if ch.revolute[i] else ax + zero)
    vel: list[list[Expr]] = []
    cb: list[list[Expr]] = []
    pA: list[list[Expr]] = []
    I6: list[list[list[Expr]]] = [
        [[_const(ch.inertia[i, r, c]) for c in range(6)] for r in range(6)] for i in range(n)
    ]
    for i in range(n):
        par = ch.parent[i]
        vp = _motion_inv(e, liR[i], lip[i], vel[par]) if par >= 0 else [0.0] * 6
        qi = f"v[{i}]"
        sq = [_mul(S[i][c], qi) for c in range(6)]
        vi = e.vec([_add(vp[c], sq[c]) for c in range(6)])
        vel.append(vi)
        lw, av = vi[0:3], vi[3:6]
        c1 = _cross(av, sq[0:3])
        c2 = _cross(lw, sq[3:6])
        c3 = _cross(av, sq[3:6])
        cb.append(e.vec([_add(c1[k], c2[k]) for k in range(3)] + c3))
        h = e.matvec(I6[i], vi)
        p1 = _cross(av, h[0:3])
        p2 = _cross(av, h[3:6])
        p3 = _cross(lw, h[0:3])
        pA.append(e.vec(p1 + [_add(p2[k], p3[k]) for k in range(3)]))
    # backward pass: articulated inertias IA (symmetric) and bias forces, children first
    IA: list[list[list[Expr]]] = [[row[:] for row in I6[i]] for i in range(n)]
    U: list[list[Expr]] = [[] for _ in range(n)]
    D: list[Expr] = [0.0] * n
    uu: list[Expr] = [0.0] * n
    for i in range(n - 1, -1, -1):
        U[i] = e.matvec(IA[i], S[i])
        D[i] = e.dot(S[i], U[i])
        tq = f"(tau[{i}] + fc{i})"
        uu[i] = e.name(_sub(tq, _add(*[_mul(S[i][c], pA[i][c]) for c in range(6)])))
        par = ch.parent[i]
        if par < 0:
            continue
        di = D[i]
        inv_d: Expr = 1.0 / di if isinstance(di, float) else e.name(f"(1.0 / {di})")
        Ud = e.vec([_mul(U[i][a], inv_d) for a in range(6)])
        Ia: list[list[Expr]] = [[0.0] * 6 for _ in range(6)]
        for a in range(6):
            for c in range(a, 6):
                Ia[a][c] = e.name(_sub(IA[i][a][c], _mul(Ud[a], U[i][c])))
                Ia[c][a] = Ia[a][c]
        r = e.name(_mul(uu[i], inv_d))
        Iac = e.matvec(Ia, cb[i])
        pa = e.vec([_add(pA[i][a], Iac[a], _mul(U[i][a], r)) for a in range(6)])
        X = _force_transform(liR[i], lip[i])
        T = _matmul(e, X, Ia)
        for a in range(6):
            for c in range(a, 6):
                add = _add(*[_mul(T[a][k], X[c][k]) for k in range(6)])
                IA[par][a][c] = e.name(_add(IA[par][a][c], add))
                IA[par][c][a] = IA[par][a][c]
        f = e.matvec(X, pa)
        pA[par] = e.vec([_add(pA[par][a], f[a]) for a in range(6)])
    # forward pass: accelerations, gravity as the base acceleration [-g; 0]
    acc: list[list[Expr]] = []
    a0: list[Expr] = [_const(-ch.gravity[0]), _const(-ch.gravity[1]), _const(-ch.gravity[2]),
                      0.0, 0.0, 0.0]
    for i in range(n):
        par = ch.parent[i]
        ap = a0 if par < 0 else acc[par]
        mi_ = _motion_inv(e, liR[i], lip[i], ap)
        ai = e.vec([_add(mi_[c], cb[i][c]) for c in range(6)])
        num = e.name(_sub(uu[i], _add(*[_mul(U[i][c], ai[c]) for c in range(6)])))
        qdd = e.name(f"({num} / {D[i]})")
        e.lines.append(f"a[{i}] = {qdd}")
        acc.append(e.vec([_add(ai[c], _mul(S[i][c], qdd)) for c in range(6)]))


_HEADER = [
    '"""Generated by pegasus.integration.codegen (do not edit): see its docstring."""',
    "import math",
    "import numba",
    "from numba import types",
    "",
    "_F = types.CPointer(types.float64)",
    "",
    "",
    "@numba.cfunc(types.void(_F, _F, _F, _F, _F, _F, _F), cache=True, nogil=True)",
    "def chain_dynamics(q, v, tau, mf, mode, a, info):",
]


def chain_source(P: Any) -> str:
    """The generated source of `chain_dynamics` for the chain in P (`ChainModel`, `PlantArrays`)."""
    ch = _Chain.unpack(P)
    e = _Emitter()
    kin = _emit_kinematics(e, ch)
    _emit_contact(e, ch, kin)
    _emit_aba(e, ch, kin)
    return "\n".join(_HEADER + ["    " + ln for ln in e.lines]) + "\n"
