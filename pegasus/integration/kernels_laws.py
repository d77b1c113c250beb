"""Compiled kernels, part 3: the compiled laws and their estimators.

The paper's law `_k_smc` (eqs 12-13 with the attenuator of eqs 35-36), the computed-torque
and PD baselines (`_k_ct`, `_k_pd`), and the pieces they share: the estimators
(`_k_filtered_difference`, `_k_dahl_estimate`, `_k_estimate`), the attenuator
(`_k_attenuator`) and the controller's model terms (`_k_model_terms`). Each has the door
signature of `pegasus.control.compiled` where it is a law. Valid (slow) Python;
`pegasus.integration.kernels._compiled` compiles them.
"""

from __future__ import annotations

import math
from typing import Any

from pegasus.integration.kernels_rigid_body import (
    _k_bodies,
    _k_crba,
    _k_fk,
    _k_nle,
    _k_tip,
    _k_tip_jacobian,
)
from pegasus.integration.kernels_spatial import _mm_into, _mtv_into, _mv_into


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
