"""Tests of the sampled H-infinity observer (35)-(36) and the velocity estimates."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from pegasus.control.hinf import HinfSynthesis, hinf_synthesis, reduced_design_model
from pegasus.dynamics.friction import DahlFriction
from pegasus.errors import ParameterError, ShapeError
from pegasus.observer.hinf_observer import HinfObserver, zoh_discretize
from pegasus.observer.velocity import DahlEstimator, FilteredDifferentiator

NU = (9.0, 16.0, 16.0)
MU = (7.0, 9.0, 9.0)
Q_D = np.array([0.0, math.radians(53.178), 0.0])
TS = 1e-3


def pegasus_mass_matrix(q: np.ndarray) -> np.ndarray:
    """Analytic M(q) of notes E9 (absolute joint angles) with the Table 1 values."""
    l1 = 0.297
    m1, m2 = 0.38, 0.34
    i1, i2, i3 = 0.000243, 0.000068, 0.000015
    lc1 = lc2 = 0.1485
    a2 = i2 + m1 * lc1**2 + m2 * l1**2
    a3 = i3 + m2 * lc2**2
    b = m2 * l1 * lc2
    c2, c3 = math.cos(q[1]), math.cos(q[2])
    m11 = i1 + a2 * c2**2 + a3 * c3**2 + 2 * b * c2 * c3
    m23 = b * math.cos(q[1] - q[2])
    return np.array([[m11, 0.0, 0.0], [0.0, a2, m23], [0.0, m23, a3]])


def minv(q: np.ndarray) -> np.ndarray:
    m = np.linalg.inv(pegasus_mass_matrix(q))
    return 0.5 * (m + m.T)


@cache
def design(rho: float) -> HinfSynthesis:
    return hinf_synthesis(reduced_design_model(NU, MU, minv(Q_D), rho))


X0 = np.array([0.01, -0.02, 0.015, 0.05, -0.1, 0.02])


def run_closed_loop(
    obs: HinfObserver, x0: np.ndarray, steps: int, noise: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Design model (x2, x3) of E32 with w1 = 0 in closed loop with the sampled filter.

    The plant is linear, so its ZOH step with u_inf held is exact. Returns the state
    and filter histories, shape (steps + 1, 6) each.
    """
    pl = obs.synthesis.plant
    phi, gam = zoh_discretize(pl.A, pl.B2, obs.sample_time)
    x = x0.copy()
    y0 = x[:3] + Q_D + (0.0 if noise is None else noise[0])
    obs.reset(y0)
    xs, xis = [x.copy()], [obs.state]
    for k in range(steps):
        q_meas = x[:3] + Q_D + (0.0 if noise is None else noise[k])
        u = obs.update(q_meas)
        x = phi @ x + gam @ u
        xs.append(x.copy())
        xis.append(obs.state)
    return np.array(xs), np.array(xis)


@pytest.mark.parametrize("xi0", ["zero", "measured"])
@pytest.mark.parametrize("rho", [1.0, 100.0])
def test_estimation_error_decays_noise_free(rho: float, xi0: str) -> None:
    """Noise-free closed loop: ||xi - [x2; x3]|| shrinks by 1e2 (rho = 1), 1e6 (100).

    e = x - xi is a combination of the sampled closed-loop modes; the slowest pole is
    -1.71 (rho = 1) or -4.72 (rho = 100) 1/s, so over 4 s e decays at least like
    exp(-6.8) = 1.1e-3 resp. exp(-18.9) = 6e-9 times the modal condition number; the
    bounds allow a factor 10 resp. 100 for it. Measured: 7.9e-6 and 7.9e-10. Either initial
    state: xi(0) = 0 (error = the whole state) or xi2(0) = y(0) (error = the velocity).
    """
    s = design(rho)
    obs = HinfObserver(s, Q_D, TS, xi0=xi0)  # type: ignore[arg-type]
    xs, xis = run_closed_loop(obs, X0, 4000)
    err = np.linalg.norm(xis - xs, axis=1)
    e0 = X0 if xi0 == "zero" else X0[3:]  # xi = 0, or xi2(0) = y(0), xi3(0) = 0
    assert err[0] == pytest.approx(np.linalg.norm(e0))
    bound = 1e-2 if rho == 1.0 else 1e-6
    assert err[-1] < bound * err[0]
    assert np.all(np.isfinite(err))


def test_estimation_error_bounded_with_white_noise() -> None:
    """w0 white, std 1e-4 rad: after the transient |e_i| < 6 sigma_i for all samples.

    sigma_i is the exact steady-state standard deviation of the error e = x - xi of the
    sampled closed loop (discrete Lyapunov equation of the 12-state loop driven by the
    noise through Bd). For a Gaussian the chance of one |e_i| > 6 sigma_i among 3000 x 6
    samples is < 4e-5; the empirical RMS must also be within 30 % of sigma_i.
    """
    s = design(100.0)
    obs = HinfObserver(s, Q_D, TS)
    pl = s.plant
    phi, gam = zoh_discretize(pl.A, pl.B2, TS)
    ad, bd = obs.discrete_matrices
    big_a = np.block([[phi, gam @ s.Ck], [bd @ pl.C2, ad]])
    big_b = np.vstack([np.zeros((6, 3)), bd])
    std = 1e-4
    cov = solve_discrete_lyapunov(big_a, std**2 * big_b @ big_b.T)
    t = np.hstack([np.eye(6), -np.eye(6)])
    sigma = np.sqrt(np.diag(t @ cov @ t.T))
    rng = np.random.default_rng(12345)
    noise = rng.normal(0.0, std, size=(6001, 3))
    xs, xis = run_closed_loop(obs, X0, 6000, noise)
    tail = (xs - xis)[3000:]
    assert np.all(np.abs(tail) < 6 * sigma)
    rms = np.sqrt(np.mean(tail**2, axis=0))
    np.testing.assert_allclose(rms, sigma, rtol=0.3)


def rk4_one_sample(obs: HinfObserver, xi: np.ndarray, y: np.ndarray, n: int) -> np.ndarray:
    h = obs.sample_time / n
    x = xi.copy()
    for _ in range(n):
        k1 = obs.derivative(x, y)
        k2 = obs.derivative(x + 0.5 * h * k1, y)
        k3 = obs.derivative(x + 0.5 * h * k2, y)
        k4 = obs.derivative(x + h * k3, y)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize("rho", [1.0, 100.0])
def test_zoh_matches_fine_rk4(rho: float) -> None:
    """Exact ZOH step = 1000-substep RK4 of the continuous (35) with y held, to 1e-10.

    RK4 error per sample ~ Ts (h ||Ak||)^4 ||Ak|| / 120 with h ||Ak|| ~ 1e-4: far below
    1e-10, so any larger gap is an error in the discretisation.
    """
    s = design(rho)
    obs = HinfObserver(s, Q_D, TS)
    rng = np.random.default_rng(1)
    xi0 = rng.normal(size=6) * 0.05
    q = Q_D + rng.normal(size=3) * 0.01
    obs.set_state(xi0)
    u = obs.update(q)
    np.testing.assert_allclose(u, s.Ck @ xi0, rtol=0, atol=1e-15)
    ref = rk4_one_sample(obs, xi0, q - Q_D, 1000)
    np.testing.assert_allclose(obs.state, ref, rtol=0, atol=1e-10 * np.abs(xi0).max())


def test_nonlinear_form_with_constant_mass_equals_linear() -> None:
    """g1='nonlinear' with M^-1(q) = M^-1(q_d) is the linear filter (RK4 4 substeps).

    RK4 error over 500 samples with h ||Ak|| ~ 1e-2 is ~1e-10 relative; bound 1e-8.
    """
    s = design(100.0)
    lin = HinfObserver(s, Q_D, TS)
    m0 = minv(Q_D)
    nl = HinfObserver(s, Q_D, TS, g1="nonlinear", inverse_mass_matrix=lambda q: m0)
    rng = np.random.default_rng(7)
    lin.reset(Q_D + 0.01)
    nl.reset(Q_D + 0.01)
    for _ in range(500):
        q = Q_D + rng.normal(size=3) * 1e-3
        np.testing.assert_allclose(nl.update(q), lin.update(q), rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(nl.state, lin.state, rtol=1e-8, atol=1e-12)


def test_nonlinear_form_uses_state_dependent_mass() -> None:
    """g1='nonlinear' evaluates M^-1 at xi2 + q_d (E36), which changes the estimate."""
    s = design(1.0)
    calls: list[np.ndarray] = []

    def fn(q: np.ndarray) -> np.ndarray:
        calls.append(q.copy())
        return minv(q)

    nl = HinfObserver(s, Q_D, TS, g1="nonlinear", inverse_mass_matrix=fn, substeps=2,
                      xi0="measured")
    nl.reset(Q_D + np.array([0.0, 0.3, -0.2]))
    nl.update(Q_D + np.array([0.0, 0.3, -0.2]))
    assert len(calls) == 8  # 2 substeps x 4 stages
    np.testing.assert_allclose(calls[0], Q_D + np.array([0.0, 0.3, -0.2]))


def test_observer_xi0_choices() -> None:
    """xi0="zero" (default) starts at xi = 0, u_inf(0) = 0; "measured" at xi2 = y(0).

    With "measured" the first u_inf is Ck [y(0); 0], the kick of notes E40; an unknown
    choice is a ParameterError naming both valid values.
    """
    s = design(100.0)
    q0 = Q_D + np.array([0.39, -0.14, 0.79])  # Table 2's start relative to q_d [rad]
    zero = HinfObserver(s, Q_D, TS)
    assert zero.xi0 == "zero"
    zero.reset(q0)
    assert np.all(zero.state == 0.0)
    assert np.all(zero.update(q0) == 0.0)
    meas = HinfObserver(s, Q_D, TS, xi0="measured")
    meas.reset(q0)
    np.testing.assert_allclose(meas.state, np.r_[q0 - Q_D, np.zeros(3)])
    np.testing.assert_allclose(meas.update(q0), s.Ck[:, :3] @ (q0 - Q_D), rtol=1e-12)
    with pytest.raises(ParameterError, match="'zero' or 'measured'"):
        HinfObserver(s, Q_D, TS, xi0="y0")  # type: ignore[arg-type]
    with pytest.raises(ShapeError):
        zero.reset(np.zeros(2))


def test_observer_reset_and_shapes() -> None:
    """reset (xi0="measured") gives xi2 = y(0), xi3 = 0; bad shapes/params raise typed errors."""
    s = design(1.0)
    obs = HinfObserver(s, Q_D, TS, xi0="measured")
    q0 = Q_D + np.array([0.1, -0.2, 0.3])
    obs.reset(q0)
    np.testing.assert_allclose(obs.state, np.r_[q0 - Q_D, np.zeros(3)])
    assert obs.u_inf.shape == (3,)
    np.testing.assert_allclose(obs.u_inf, -s.plant.B2.T @ s.P @ obs.state)
    assert np.abs(obs.discrete_poles).max() < 1
    with pytest.raises(ShapeError):
        obs.update(np.zeros(2))
    with pytest.raises(ShapeError):
        HinfObserver(s, np.zeros(2), TS)
    with pytest.raises(ParameterError):
        HinfObserver(s, Q_D, 0.0)
    with pytest.raises(ParameterError):
        HinfObserver(s, Q_D, TS, g1="nonlinear")
    with pytest.raises(ParameterError):
        HinfObserver(s, Q_D, TS, g1="quadratic")  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------
# FilteredDifferentiator
# --------------------------------------------------------------------------------------


def test_differentiator_converges_on_ramp() -> None:
    """On q = q0 + c t the estimate is c (1 - a^k): within 1e-9 |c| after 100 steps."""
    c = np.array([0.5, -1.0, 2.0])
    f = FilteredDifferentiator(3, TS, 300.0)
    f.reset(np.zeros(3))
    for k in range(1, 101):
        v = f.update(c * k * TS)
    np.testing.assert_allclose(v, c, rtol=1e-9)
    assert f.pole == pytest.approx(math.exp(-0.3))


@pytest.mark.parametrize("omega", [20.0, 100.0])
def test_differentiator_phase_lag_first_order(omega: float) -> None:
    """Sinusoid in: gain/phase of v vs dq/dt equal the discrete filter's (1e-6) and the
    continuous first-order filter's, lag atan(omega/omega_c), to 3e-3 rad."""
    f = FilteredDifferentiator(1, TS, 300.0)
    t = np.arange(4000) * TS
    q = np.sin(omega * t)
    f.reset(q[:1])
    v = np.array([f.update(q[k : k + 1])[0] for k in range(1, t.size)])
    tt, vv = t[2000:], v[1999:]
    basis = np.column_stack([np.cos(omega * tt), np.sin(omega * tt)])
    a_cos, a_sin = np.linalg.lstsq(basis, vv, rcond=None)[0]
    # v ~ Re(G e^{j w t}) with G relative to dq/dt = omega cos(omega t).
    g = (a_cos - 1j * a_sin) / omega
    exact = f.frequency_response(omega) / (1j * omega)
    assert abs(g - exact) < 1e-6
    assert -np.angle(g) == pytest.approx(math.atan(omega / 300.0), abs=3e-3)
    assert abs(g) == pytest.approx(1 / math.sqrt(1 + (omega / 300.0) ** 2), rel=1e-4)


def test_differentiator_errors() -> None:
    """Bad n, sample_time, bandwidth or sample shape raise the typed errors."""
    with pytest.raises(ParameterError):
        FilteredDifferentiator(0, TS)
    with pytest.raises(ParameterError):
        FilteredDifferentiator(3, -1.0)
    with pytest.raises(ParameterError):
        FilteredDifferentiator(3, TS, bandwidth=0.0)
    f = FilteredDifferentiator(3, TS)
    with pytest.raises(ShapeError):
        f.update(np.zeros(4))
    np.testing.assert_array_equal(f.update(np.ones(3)), np.zeros(3))  # first sample


# --------------------------------------------------------------------------------------
# DahlEstimator
# --------------------------------------------------------------------------------------

FRICTION = DahlFriction((0.05, 0.05, 0.02), (10.0, 10.0, 5.0), (0.1, 0.1, 0.05))


@pytest.mark.parametrize("v", [0.3, -2.0])
def test_dahl_estimator_matches_constant_velocity_response(v: float) -> None:
    """Constant v: z_k = DahlFriction.constant_velocity_response(v, k Ts) to 1e-12."""
    est = DahlEstimator(FRICTION, TS)
    est.reset()
    zs = np.array([est.update(np.full(3, v)) for _ in range(2000)])
    ref = FRICTION.constant_velocity_response(v, np.arange(2000, dtype=float) * TS)
    np.testing.assert_allclose(zs, ref, rtol=0, atol=1e-12)


def test_dahl_estimator_stays_within_coulomb() -> None:
    """|z| <= Fc for arbitrary (random, huge) velocities and even a huge sample time."""
    fc = np.asarray(FRICTION.coulomb)
    rng = np.random.default_rng(3)
    for ts in (1e-3, 10.0):
        est = DahlEstimator(FRICTION, ts)
        est.reset(np.array([0.1, -0.1, 0.05]))
        for _ in range(2000):
            z = est.update(rng.normal(size=3) * 10 ** rng.uniform(-3, 3))
            assert np.all(np.abs(z) <= fc)
        assert np.all(np.abs(est.state) <= fc)


def test_dahl_estimator_errors() -> None:
    """|z0| > Fc, bad shapes and sample_time <= 0 raise the typed errors."""
    with pytest.raises(ParameterError):
        DahlEstimator(FRICTION, 0.0)
    est = DahlEstimator(FRICTION, TS)
    with pytest.raises(ParameterError, match="clip"):
        est.reset(np.array([1.0, 0.0, 0.0]))
    with pytest.raises(ShapeError):
        est.update(np.zeros(2))
