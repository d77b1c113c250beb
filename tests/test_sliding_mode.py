"""The sliding-mode controller (12)-(13): surface, law, Lemma 1, Theorem 1 in sampled data."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

import pegasus
from pegasus.control.base import Measurement
from pegasus.control.sliding_mode import SlidingModeController, SlidingModeGains
from pegasus.errors import ParameterError
from pegasus.scenario import build, paper_scenario


def _meas(q, v, t=0.0, z=None):
    z = np.zeros(3) if z is None else z
    return Measurement(t, np.asarray(q, float), np.asarray(v, float), z, np.zeros(3), 1e-3)


def test_surface_starts_at_zero_and_integrates(pegasus_robot):
    """s(0) = 0 by eta(0) (E17); then x1 += Ts x2 and eta += Ts u_inf after each sample."""
    q_d = np.array([0.0, 0.93, 0.0])
    c = SlidingModeController(pegasus_robot, q_d, SlidingModeGains.table2())
    q0, v0 = np.array([0.3, 0.7, 0.6]), np.array([0.1, -0.2, 0.3])
    c.reset(_meas(q0, v0))
    np.testing.assert_allclose(c.sliding_surface(q0 - q_d, v0), 0, atol=1e-15)
    c.torque(_meas(q0, v0))
    np.testing.assert_allclose(c.x1, 1e-3 * (q0 - q_d))
    assert np.allclose(c.telemetry()["s"], 0)


def test_law_cancels_the_model_exactly(pegasus_robot, rng):
    """With the law (13), M(q) a = u - h + ... gives a = -nu x2 - mu x3 - lambda s -
    M^-1 beta sgn(s) on the exact model (E15, E16), to 1e-9 relative."""
    g = SlidingModeGains.table2()
    q_d = np.array([0.0, 0.93, 0.0])
    wall = pegasus.Wall.paper(0.45, 1000.0)
    fr = pegasus.DahlFriction((0.05, 0.05, 0.02), (10.0, 10.0, 5.0), (0.1, 0.1, 0.05))
    for _ in range(5):
        q = q_d + rng.normal(scale=0.1, size=3)
        v, z = rng.normal(size=3), rng.uniform(-0.05, 0.05, size=3)
        c = SlidingModeController(pegasus_robot, q_d, g, wall=wall, friction=fr)
        c.reset(_meas(q, v, z=z))
        c.eta = c.eta - 0.05  # move off the surface: s = 0.05
        u = c.torque(_meas(q, v, z=z))
        s = c.telemetry()["s"]
        _, tau_c = pegasus.dynamics.contact.contact_torque(pegasus_robot, q, wall)
        a = pegasus_robot.forward_dynamics(q, v, u + tau_c - fr.torque(v, z))
        M = pegasus_robot.mass_matrix(q)
        expected = (
            -np.asarray(g.nu) * (q - q_d)
            - np.asarray(g.mu) * v
            - np.asarray(g.lambda_) * s
            - np.linalg.solve(M, np.asarray(g.beta) * np.sign(s))
        )
        np.testing.assert_allclose(a, expected, rtol=1e-9, atol=1e-9)


def test_printed_law_is_kept_as_an_ablation(pegasus_robot):
    """printed_law=True uses x2 + x3 in the bracket (nu = mu = 1), a different torque."""
    q_d = np.array([0.0, 0.93, 0.0])
    q, v = q_d + 0.1, np.full(3, 0.2)
    out = []
    for printed in (False, True):
        c = SlidingModeController(
            pegasus_robot, q_d, SlidingModeGains.table2(), printed_law=printed
        )
        c.reset(_meas(q, v))
        out.append(c.torque(_meas(q, v)))
    assert not np.allclose(out[0], out[1])


def test_beta_modes(pegasus_robot):
    """beta_mode 'torque' adds -beta sgn(s); 'accel' adds -M beta sgn(s) (E19)."""
    q_d = np.array([0.0, 0.93, 0.0])
    q, v = q_d + 0.05, np.zeros(3)
    g0 = SlidingModeGains((40, 30, 30), (7, 9, 9), (9, 16, 16), (0, 0, 0))
    g1 = SlidingModeGains((40, 30, 30), (7, 9, 9), (9, 16, 16), (1, 1, 1))
    res = {}
    for name, gains, mode in (
        ("none", g0, "torque"),
        ("torque", g1, "torque"),
        ("accel", g1, "accel"),
    ):
        c = SlidingModeController(pegasus_robot, q_d, gains, beta_mode=mode)
        c.reset(_meas(q, v))
        c.eta = c.eta - 0.01  # s = +0.01 on every joint
        res[name] = c.torque(_meas(q, v))
    np.testing.assert_allclose(res["torque"] - res["none"], -np.ones(3), atol=1e-12)
    M = pegasus_robot.mass_matrix(q)
    np.testing.assert_allclose(res["accel"] - res["none"], -M @ np.ones(3), atol=1e-12)


def test_lemma1_valid_lyapunov_function():
    """V = x^T P x with P of `lyapunov_matrix` gives V' = -(mu nu x2^2 + mu x3^2) exactly for
    Table 2's gains (E22), whereas the paper's V (19) is not a Lyapunov function for them."""
    g = SlidingModeGains.table2()
    n = 3
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(g.nu), -np.diag(g.mu)]])
    P = g.lyapunov_matrix()
    assert np.linalg.eigvalsh(P).min() > 0
    Q = -(A.T @ P + P @ A)
    np.testing.assert_allclose(Q, np.diag(np.r_[np.multiply(g.mu, g.nu), g.mu]), atol=1e-12)
    # the paper's V = (x2 + x3)^2 + 2 x2^2 + x3^2 per joint
    Pp = np.block([[3 * np.eye(n), np.eye(n)], [np.eye(n), 2 * np.eye(n)]])
    assert np.linalg.eigvalsh(-(A.T @ Pp + Pp @ A)).min() < 0
    np.testing.assert_array_equal(g.paper_lemma1_condition(), [-44, -76, -76])
    # and the sliding poles are Hurwitz (overdamped, E23)
    assert np.all(g.sliding_poles().real < 0) and np.all(g.sliding_poles().imag == 0)
    # cross-check P with scipy's Lyapunov solver on the same Q
    np.testing.assert_allclose(solve_continuous_lyapunov(A.T, -Q), P, atol=1e-10)


def test_gain_validation():
    """Non-positive lambda, mu, nu, negative beta, wrong lengths: ParameterError."""
    with pytest.raises(ParameterError, match="lambda"):
        SlidingModeGains((0, 1, 1), (1, 1, 1), (1, 1, 1), (1, 1, 1))
    with pytest.raises(ParameterError, match="beta"):
        SlidingModeGains((1, 1, 1), (1, 1, 1), (1, 1, 1), (-1, 1, 1))
    with pytest.raises(ParameterError, match="entries"):
        SlidingModeGains((1, 1, 1), (1, 1), (1, 1, 1), (1, 1, 1))
    with pytest.raises(ParameterError, match="nu"):
        SlidingModeGains((1, 1, 1), (1, 1, 1), (float("nan"), 1, 1), (1, 1, 1))


def _deviation_from_sliding_dynamics(rate):
    setup, res = _full_state_run(
        1.5, **{"disturbances.w1_amplitude_N_m": [0.0], "simulation.control_rate_hz": rate,
                "controller.switching": "sign", "controller.boundary_layer": [0.0]}
    )
    g = setup.controller.gains
    x20 = setup.q0 - setup.q_d
    t = res.t
    ref = np.zeros((len(t), 3))
    for i in range(3):
        r1, r2 = np.roots([1.0, g.mu[i], g.nu[i]]).real
        c2 = -r1 * x20[i] / (r2 - r1)  # x(0) = x20, x'(0) = 0
        ref[:, i] = (x20[i] - c2) * np.exp(r1 * t) + c2 * np.exp(r2 * t)
    return np.abs(res.q - setup.q_d - ref).max(axis=0), res


@pytest.mark.slow
def test_sliding_dynamics_hold_in_full_state_mode_up_to_O_Ts():
    """Theorem 1 + (18): with true states, s(0) = 0 and w1 = 0, q follows the linear sliding
    dynamics x'' + mu x' + nu x = 0 from x2(0) through the impact (the feed-forward cancels
    the wall), up to the quasi-sliding deviation of the sampled sign, which is O(Ts):
    below 1e-2 rad at 1 kHz and 4x smaller at 4 kHz (ratio within 3.5-4.5). The impact comes
    at 0.413 s as the notes predict (~0.42 s)."""
    d1, res = _deviation_from_sliding_dynamics(1000.0)
    d4, _ = _deviation_from_sliding_dynamics(4000.0)
    assert d1.max() < 1e-2
    ratio = d1 / d4
    assert np.all((ratio > 3.5) & (ratio < 4.5)), ratio
    assert res.metrics["contacts"] == 1
    assert res.metrics["first_impact_time_s"] == pytest.approx(0.413, abs=0.005)
    assert res.metrics["rebounds"] == 0


def _full_state_run(duration, **changes):
    sc = paper_scenario().replace(**({"controller.mode": "full"} | changes))
    setup = build(sc, controller="smc")
    res = pegasus.simulate(
        setup.robot,
        q0=setup.q0,
        duration=duration,
        wall=setup.wall,
        friction=setup.friction,
        controller=setup.controller,
        control_rate=sc.simulation.control_rate_hz,
        torque_disturbance=setup.torque_disturbance,
    )
    return setup, res


@pytest.mark.slow
def test_quasi_sliding_band_matches_sampled_data_prediction():
    """Once at q_d, |s_i| <= a_i = Ts sum_j |(M^-1 beta)_ij| / (2 - lambda_i Ts) (notes
    "Sampled-data"; predicted [0.0129, 0.0403, 0.1157] rad/s), within 3 %."""
    setup, res = _full_state_run(4.0, **{"disturbances.w1_amplitude_N_m": [0.0],
                                          "controller.switching": "sign",
                                          "controller.boundary_layer": [0.0]})
    g = setup.controller.gains
    Minv = np.linalg.inv(setup.robot.mass_matrix(setup.q_d))
    Ts = 1e-3
    band = (
        Ts
        * np.abs(Minv * np.asarray(g.beta)[None, :]).sum(axis=1)
        / (2 - np.asarray(g.lambda_) * Ts)
    )
    np.testing.assert_allclose(band, [0.0129, 0.0403, 0.1157], atol=6e-4)
    tele = res.telemetry
    tail = tele["t"] > 3.0
    observed = np.abs(tele["s"][tail]).max(axis=0)
    np.testing.assert_allclose(observed, band, rtol=0.03)
