"""Compiled kernels, part 3: the compiled laws and their estimators.

The paper's law `_k_smc` (eqs 12-13 with the attenuator of eqs 35-36), the computed-torque
and PD baselines (`_k_ct`, `_k_pd`), and the pieces they share: the estimators
(`_k_filtered_difference`, `_k_dahl_estimate`, `_k_estimate`), the attenuator
(`_k_attenuator`) and the controller's model terms (`_k_model_terms`); the force feedback
on the paper's law, an extension beyond the paper (`_k_force_set_point`,
`_k_force_feedforward`; docs/force-feedback.md). Each has the door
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


def _k_force_set_point(p: Any, m: Any, fs: Any) -> None:
    """The force loop's set point for this sample, then one step of its integrator.

    An extension beyond the paper (docs/force-feedback.md), off unless p.force_integral:

        F = m.measured_force . n        (n: the model wall's outward normal)    [N]
        e_F = F_d - F                                                            [N]
        q_d,eff = q_d - d delta,        d = J(q_d)^+ n                  [rad], (n,)
        delta <- delta + Ts g r,        g = k_I / k_model               [m / (N s)]

    delta [m] (fs[0]) moves the set point's tip into the wall (along -n) beyond the
    model's; the attenuator's reference moves with it. The integrated error r [N]
    (anti-windup): 0 (delta held) while the tip is more than p.seek_distance = F_on / k_model
    [m] outside its set point along n (w . (q - q_d,eff), w = J(q_d)^T n [m/rad]: the arm
    is still on its way, before contact or during the force's rise after an impact);
    otherwise e_F clipped to [-F_d, F_d] in contact (F >= F_on), and F_on out of contact
    (the tip is at its set point and feels no wall: the wall is farther than the model's,
    and the set point creeps on at g F_on until it is found). Writes p.set_point and
    p.attenuator_set_point (n,) (used by the law at this sample, with delta before the
    step, as x1 and eta) and p.force_loop (2,): [delta, e_F] (e_F unclipped). Off: the
    set points are q_d and the attenuator's q_d.
    """
    n = p.q_d.shape[0]
    sp, asp = p.set_point, p.attenuator_set_point
    if not p.force_integral:
        for i in range(n):
            sp[i] = p.q_d[i]
            asp[i] = p.attenuator_q_d[i]
        return
    wn = p.wall_normal
    F = 0.0
    for r in range(3):
        F += m.measured_force[r] * wn[r]
    e = p.force_ref - F
    delta = fs[0]
    d = p.set_point_direction
    for i in range(n):
        sp[i] = p.q_d[i] - d[i] * delta
        asp[i] = p.attenuator_q_d[i] - d[i] * delta
    p.force_loop[0] = delta
    p.force_loop[1] = e
    gap = 0.0  # the tip's normal distance outside its set point [m] (linearised at q_d)
    for i in range(n):
        gap += p.normal_row[i] * (m.q[i] - sp[i])
    if gap > p.seek_distance:  # the tip is still on its way to the set point: hold
        return
    if F < p.force_threshold:  # out of contact, at the set point: seek at the rate of F_on
        e_rate = p.force_threshold
    else:  # in contact: |delta'| <= g F_d
        e_rate = min(max(e, -p.force_ref), p.force_ref)
    fs[0] = delta + p.integrator_ts * p.force_gain * e_rate


def _k_force_feedforward(p: Any, m: Any) -> None:
    """With force feedback, the contact feed-forward from the measured force (extension).

    tau_c = J(q)^T f_meas [N m] (n,) into p.tau_c, replacing the model's J^T k_model
    (delta - dx0) n: the measured force is what the model term estimates, and with it the
    feed-forward's slope is the real wall's, so a stiffness overestimated in the model no
    longer leaves the net negative spring (k_model - k) that drives the arm into the wall
    (docs/force-feedback.md). Needs the controller's kinematics at q (`_k_model_terms`
    first). Nothing unless p.force_integral and p.measured_feedforward.
    """
    if not (p.force_integral and p.measured_feedforward):
        return
    plant = p.plant
    n = p.q_d.shape[0]
    f = m.measured_force
    tc, J, Jp, tip = p.tau_c, p.tip_jacobian_urdf, p.tip_jacobian, p.tip
    _k_tip(plant, tip)
    _k_tip_jacobian(plant, tip, J)
    if plant.identity:
        for r in range(3):
            for i in range(n):
                Jp[r, i] = J[r, i]
    else:
        _mm_into(J, plant.T, Jp)
    for i in range(n):
        acc = 0.0
        for r in range(3):
            acc += Jp[r, i] * f[r]
        tc[i] = acc


def _k_smc(p: Any, state: Any, m: Any, u: Any) -> None:
    """One sample of `SlidingModeController.torque` (law 13, observers 35-36) into u (n,).

    The compiled law's door signature (`pegasus.control.compiled`): p, the law's named
    parameters (`pegasus.integration.controller_params.SmcParams`: gains, options, the
    controller's model ``p.plant``, observer matrices, scratch, telemetry); state
    [x1, eta, q_prev, v_hat, z_hat, xi, delta] (7 n + 1,), advanced in place; m, the sample
    (`pegasus.control.compiled.Sample`: m.q measured positions [rad], m.v, m.z true velocity
    and Dahl state, read in full mode only; m.measured_force with force feedback only).
    Writes p.telemetry (4 n + 1,): [s, u_inf, x3, x4, model contact force F], and with
    force feedback (4 n + 3,): [..., delta, F_d - F_measured]. Same equations in the same
    order as the Python controller, so the same torque to rounding. With force feedback
    (`_k_force_set_point`, an extension) q_d is the moved set point.
    """
    q = m.q
    n = q.shape[0]
    _k_force_set_point(p, m, state[7 * n : 7 * n + 1])
    qd, lam, mu, nu, beta, sigma0, phi = (p.set_point, p.lambda_, p.mu, p.nu, p.beta,
                                          p.sigma0, p.phi)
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
        _k_attenuator(p.Ck, p.Ad, p.Bd, p.attenuator_set_point, q, xi, p.xi_next, uinf)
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
    _k_force_feedforward(p, m)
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
    if p.force_integral:
        tele[4 * n + 1] = p.force_loop[0]
        tele[4 * n + 2] = p.force_loop[1]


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
