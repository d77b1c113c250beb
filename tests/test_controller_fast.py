"""The controllers' fast per-sample path (unchecked private model/observer methods) against a
straightforward implementation of the same law on the public, validated API (the Python
object in the loop: ``compiled_controller=False``; the compiled law is tested in
tests/test_controller_kernel.py).

Tolerances: 1e-12 per call. The controllers' torque runs their compiled law (element loops,
not numpy's BLAS products), so a closed-loop trajectory equals the public-API law to
rounding, amplified by the sampled sign over 500 samples (measured 2.3e-12 rad): closed loops
are compared at CLOSED_LOOP_TOL = 1e-9, still far below any physical effect (the quasi-sliding
band is ~1e-4 rad/s).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import pegasus
from pegasus import DahlFriction, IntegratorOptions, Wall, simulate
from pegasus.control.base import Controller, Measurement
from pegasus.control.baselines import ComputedTorqueController
from pegasus.control.hinf import hinf_synthesis, reduced_design_model
from pegasus.control.reference import pegasus_desired_configuration
from pegasus.control.sliding_mode import SlidingModeController, SlidingModeGains
from pegasus.dynamics.contact import contact_torque
from pegasus.errors import ShapeError
from pegasus.observer.hinf_observer import HinfObserver
from pegasus.observer.velocity import DahlEstimator, FilteredDifferentiator

TOL = 1e-12
CLOSED_LOOP_TOL = 1e-9
METHOD = "compiled"
WALL = Wall.paper(0.45, 1000.0)
FRICTION = DahlFriction((0.05, 0.05, 0.02), (10.0, 10.0, 5.0), (0.1, 0.1, 0.05))
GAINS = SlidingModeGains.table2()
Q0 = np.radians([22.5, 45, 45])


@functools.cache
def _design(robot):
    qd = pegasus_desired_configuration(25.0, WALL)
    syn = hinf_synthesis(
        reduced_design_model(GAINS.nu, GAINS.mu, np.linalg.inv(robot.mass_matrix(qd)), 100.0)
    )
    return qd, syn


class ReferenceSMC(Controller):
    """Law (13) written out on the public, validated methods (the code before the fast path)."""

    def __init__(self, robot, qd, syn, mode):
        self.robot, self.n, self.q_d, self.mode = robot, robot.n, qd, mode
        self.att = HinfObserver(syn, qd, 1e-3)
        g = GAINS
        self.lam, self.mu, self.nu, self.beta = (np.asarray(x) for x in (g.lambda_, g.mu, g.nu,
                                                                         g.beta))
        self.sigma0 = np.asarray(FRICTION.sigma0)

    def reset(self, m):
        self.ts = m.sample_time
        self.x1 = np.zeros(self.n)
        if self.mode == "output":
            self.diff = FilteredDifferentiator(self.n, self.ts, 300.0)
            self.diff.reset(m.q)
            self.dahl = DahlEstimator(FRICTION, self.ts)
            self.dahl.reset()
            x3 = np.zeros(self.n)
        else:
            x3 = m.v
        self.eta = self.nu * self.x1 + self.mu * (m.q - self.q_d) + x3
        self.att.reset(m.q)

    def torque(self, m):
        q = m.q
        x2 = q - self.q_d
        if self.mode == "output":
            x3 = self.diff.update(q)
            x4 = self.dahl.update(x3)
        else:
            x3, x4 = m.v, m.friction_state
        u_inf = self.att.update(q)
        s = self.nu * self.x1 + self.mu * x2 + x3 - self.eta
        sw = np.sign(s)
        inner = self.nu * x2 + self.mu * x3 - u_inf + self.lam * s
        F, tau_c = contact_torque(self.robot, q, WALL)
        u = (
            self.robot.nonlinear_effects(q, x3)
            + self.sigma0 * x3
            + x4
            - tau_c
            - self.robot.mass_matrix(q) @ inner
        )
        u = u - self.beta * sw
        self.x1 = self.x1 + self.ts * x2
        self.eta = self.eta + self.ts * u_inf
        self.tele = {"s": s, "u_inf": u_inf, "x3_hat": x3, "x4_hat": x4,
                     "contact_force_model": np.array([F])}
        return u

    def telemetry(self):
        return self.tele


def _run(robot, ctrl, duration=0.5):
    return simulate(robot, q0=Q0, duration=duration, wall=WALL, friction=FRICTION,
                    controller=ctrl, control_rate=1000.0,
                    torque_disturbance=pegasus.paper_torque_disturbance(),
                    options=IntegratorOptions(method=METHOD, compiled_controller=False))


def _assert_same(a, b):
    assert a.t.shape == b.t.shape
    for name in ("t", "q", "v", "friction_state", "tau", "contact_force", "gap"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=CLOSED_LOOP_TOL,
                                   rtol=0)
    assert a.telemetry.keys() == b.telemetry.keys()
    for k in a.telemetry:
        np.testing.assert_allclose(a.telemetry[k], b.telemetry[k], atol=CLOSED_LOOP_TOL,
                                   rtol=0)
    assert [e.kind for e in a.events] == [e.kind for e in b.events]


@pytest.mark.parametrize("mode", ["output", "full"])
def test_sliding_mode_fast_path_matches_public_api_reference(pegasus_robot, mode):
    qd, syn = _design(pegasus_robot)
    fast = SlidingModeController(pegasus_robot, qd, GAINS, wall=WALL, friction=FRICTION,
                                 mode=mode, attenuator=HinfObserver(syn, qd, 1e-3))
    res = _run(pegasus_robot, fast)
    ref = _run(pegasus_robot, ReferenceSMC(pegasus_robot, qd, syn, mode))
    assert len(ref.onsets) >= 1  # the contact branch of tau_c is exercised
    _assert_same(res, ref)


class _Recording(Controller):
    def __init__(self, inner):
        self.inner, self.n, self.log = inner, inner.n, []

    def reset(self, m):
        self.inner.reset(m)

    def torque(self, m):
        tau = self.inner.torque(m)
        self.log.append((m, np.array(tau)))
        return tau


@pytest.mark.parametrize("mode", ["output", "full"])
def test_computed_torque_fast_path_matches_public_api(pegasus_robot, mode):
    """Replay the measurements of a closed-loop run through the textbook formula."""
    qd, _ = _design(pegasus_robot)
    kp, kd = np.array([16.0, 16.0, 16.0]), np.array([8.0, 8.0, 8.0])
    rec = _Recording(ComputedTorqueController(pegasus_robot, qd, kp, kd, wall=WALL,
                                              friction=FRICTION, mode=mode))
    _run(pegasus_robot, rec, duration=0.3)
    r = pegasus_robot
    diff = dahl = None
    for i, (m, tau) in enumerate(rec.log):
        if mode == "output":
            if i == 0:
                diff = FilteredDifferentiator(3, 1e-3, 300.0)
                diff.reset(m.q)
                dahl = DahlEstimator(FRICTION, 1e-3)
            x3 = diff.update(m.q)
            x4 = dahl.update(x3)
        else:
            x3, x4 = m.v, m.friction_state
        _, tau_c = contact_torque(r, m.q, WALL)
        a_ref = -kp * (m.q - qd) - kd * x3
        want = (r.mass_matrix(m.q) @ a_ref + r.nonlinear_effects(m.q, x3)
                + np.asarray(FRICTION.sigma0) * x3 + x4 - tau_c)
        np.testing.assert_allclose(tau, want, atol=TOL, rtol=0)


@pytest.mark.parametrize("coordinates", ["paper", "urdf"])
def test_unchecked_model_terms_equal_public_methods(coordinates, rng):
    r = pegasus.load_pegasus(coordinates=coordinates)
    for _ in range(50):
        q, v = rng.uniform(-2, 2, 3), rng.normal(size=3)
        qu, vu = r._to_urdf(q), r._to_urdf(v)
        assert np.array_equal(r._mass_matrix_u(qu), r.mass_matrix(q))
        assert np.array_equal(r._nonlinear_effects_u(qu, vu), r.nonlinear_effects(q, v))
        assert np.array_equal(r._tip_position_u(qu), r.tip_position(q))
        assert np.array_equal(r._tip_jacobian_u(qu), r.tip_jacobian(q))


def test_unchecked_observer_updates_equal_public_ones(pegasus_robot, rng):
    qd, syn = _design(pegasus_robot)
    pairs = [(FilteredDifferentiator(3, 1e-3), FilteredDifferentiator(3, 1e-3)),
             (DahlEstimator(FRICTION, 1e-3), DahlEstimator(FRICTION, 1e-3)),
             (HinfObserver(syn, qd, 1e-3), HinfObserver(syn, qd, 1e-3))]
    for a, b in pairs:
        a.reset(qd if isinstance(a, FilteredDifferentiator | HinfObserver) else None)
        b.reset(qd if isinstance(b, FilteredDifferentiator | HinfObserver) else None)
        for _ in range(100):
            x = qd + rng.normal(scale=0.1, size=3)
            assert np.array_equal(a._update_unchecked(x), b.update(x))
        assert np.array_equal(a.state, b.state)


@pytest.mark.parametrize("bad", [[0.1, np.nan, 0.2], [0.1, 0.2], [[0.1, 0.2, 0.3]]])
def test_torque_still_validates_the_measurement(pegasus_robot, bad):
    qd, syn = _design(pegasus_robot)
    ctrl = SlidingModeController(pegasus_robot, qd, GAINS, wall=WALL, friction=FRICTION,
                                 mode="output", attenuator=HinfObserver(syn, qd, 1e-3))
    z = np.zeros(3)
    ctrl.reset(Measurement(0.0, Q0.copy(), z, z, np.zeros(3), 1e-3))
    with pytest.raises(ShapeError):
        ctrl.torque(Measurement(1e-3, np.array(bad, dtype=float), z, z, np.zeros(3), 1e-3))
