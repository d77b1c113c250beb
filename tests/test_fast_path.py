"""The compiled path (numba kernels) against the straightforward "reference" integrator
(the Pinocchio-based oracle) on the same scenarios.

Tolerances: the two methods take the same Dormand-Prince steps and differ only in
floating-point summation order and in the reversal root finder (bisection vs np.roots, both
to ~1e-15 of the step), so trajectories agree to ~1e-9 over 0.3 s of the closed loop
(rtol 1e-8; rounding differences are amplified by the chattering sliding mode) and event
times to 1e-9 s.
"""

from __future__ import annotations

import numpy as np
import pytest

import pegasus
from pegasus import DahlFriction, IntegratorOptions, Wall, simulate
from pegasus.control.hinf import hinf_synthesis, reduced_design_model
from pegasus.control.reference import pegasus_desired_configuration
from pegasus.control.sliding_mode import SlidingModeController, SlidingModeGains
from pegasus.integration import kernels as K
from pegasus.integration.kernel_params import _kernel_params
from pegasus.integration.plant import _Plant
from pegasus.observer.hinf_observer import HinfObserver

HAS_NUMBA = K.numba_available()
METHODS = ["compiled"] if HAS_NUMBA else []
STATE_ATOL = 1e-9
EVENT_ATOL = 1e-9


def _paper(robot, method, mode="output", duration=0.3):
    wall = Wall.paper(0.45, 1000.0)
    qd = pegasus_desired_configuration(25.0, wall)
    fr = DahlFriction((0.05, 0.05, 0.02), (10.0, 10.0, 5.0), (0.1, 0.1, 0.05))
    g = SlidingModeGains.table2()
    syn = hinf_synthesis(
        reduced_design_model(g.nu, g.mu, np.linalg.inv(robot.mass_matrix(qd)), 100.0)
    )
    ctrl = SlidingModeController(robot, qd, g, wall=wall, friction=fr, mode=mode,
                                 attenuator=HinfObserver(syn, qd, 1e-3, xi0="measured"))
    # xi2(0) = y(0): impact at 0.12 s, inside the 0.3 s run (from xi(0) = 0 at 0.3 s)
    return simulate(robot, q0=np.radians([22.5, 45, 45]), duration=duration, wall=wall,
                    friction=fr, controller=ctrl, control_rate=1000.0,
                    torque_disturbance=pegasus.paper_torque_disturbance(),
                    options=IntegratorOptions(method=method))


def _compare(a, b):
    assert a.t.shape == b.t.shape
    np.testing.assert_allclose(a.t, b.t, atol=EVENT_ATOL, rtol=0)
    for name in ("q", "v", "friction_state", "tau"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=STATE_ATOL, rtol=0)
    np.testing.assert_allclose(a.contact_force, b.contact_force, atol=1e-6, rtol=0)
    assert [e.kind for e in a.events] == [e.kind for e in b.events]
    for ea, eb in zip(a.events, b.events, strict=True):
        assert abs(ea.time - eb.time) < EVENT_ATOL


@pytest.fixture(scope="module")
def reference_run(pegasus_robot):
    return {mode: _paper(pegasus_robot, "reference", mode) for mode in ("output", "full")}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("mode", ["output", "full"])
def test_paper_scenario_matches_reference(pegasus_robot, reference_run, method, mode):
    res = _paper(pegasus_robot, method, mode)
    assert res.info["method"] == method
    ref = reference_run[mode]
    assert len(ref.onsets) >= 1
    _compare(res, ref)
    assert res.info["steps"] == ref.info["steps"]


@pytest.mark.parametrize("method", METHODS)
def test_slider_in_urdf_coordinates_matches_reference(slider_urdf, method):
    """Prismatic joint, identity coordinates, a wall and a release."""
    robot = pegasus.RobotModel.from_urdf(slider_urdf, "tip")
    wall = Wall(point=(0.6, 0, 0), normal=(-1, 0, 0), stiffness=500.0, damping=2.0)
    kw = dict(q0=[0.0], v0=[0.5], duration=1.5, wall=wall,
              friction=DahlFriction((0.05,), (10.0,), (0.1,)))
    ref = simulate(robot, **kw, options=IntegratorOptions(method="reference"))
    res = simulate(robot, **kw, options=IntegratorOptions(method=method))
    assert [e.kind for e in ref.events] == ["onset", "release"]
    _compare(res, ref)


@pytest.mark.skipif(not HAS_NUMBA, reason="numba not installed")
def test_compiled_rhs_matches_pinocchio(pegasus_robot, rng):
    """The numba articulated-body kernel equals the Pinocchio right-hand side (1e-10)."""
    wall = Wall.paper(0.45, 1000.0, damping=3.0)
    fr = DahlFriction((0.05, 0.05, 0.02), (10.0, 10.0, 5.0), (0.1, 0.1, 0.05))
    plant = _Plant(pegasus_robot, wall, fr, pegasus.paper_torque_disturbance(), None)
    P = _kernel_params(plant)
    k = K._compiled()
    out = np.zeros(9)
    for _ in range(50):
        y = rng.uniform(-1.5, 1.5, 9)
        y[:3] += (0.0, 0.7, 0.7)
        plant.tau = rng.normal(size=3)
        k["_k_rhs"](P, 0.3, y, plant.tau, out)
        np.testing.assert_allclose(out, plant.rhs(0.3, y), atol=1e-10, rtol=1e-10)
        info = np.zeros(5)
        k["_k_sample_info"](P, y, info)
        g, F, _ = plant.contact(y[:3], y[3:6])
        assert info[0] == pytest.approx(g, abs=1e-14) and info[1] == pytest.approx(F, abs=1e-10)


def test_unsupported_inputs_are_a_typed_error_not_a_slow_path(pegasus_robot):
    """A non-Sinusoid disturbance cannot be compiled: auto and "compiled" refuse, naming the
    input and the fix; the oracle runs it when asked; "fast" (removed) says so."""
    kw = dict(q0=[0.0, 1.2, 1.2], duration=0.01, torque_disturbance=lambda t: np.zeros(3))
    for opts in (IntegratorOptions(), IntegratorOptions(method="compiled")):
        with pytest.raises(pegasus.errors.CompiledPathUnsupported,
                           match="torque_disturbance of type function.*method='reference'"):
            simulate(pegasus_robot, **kw, options=opts)
    ref = simulate(pegasus_robot, **kw, options=IntegratorOptions(method="reference"))
    assert ref.info["method"] == "reference"
    with pytest.raises(pegasus.errors.ParameterError, match="'fast'.*removed"):
        IntegratorOptions(method="fast")
    with pytest.raises(pegasus.errors.ParameterError, match="method"):
        IntegratorOptions(method="rk4")


def test_hermite_root_matches_numpy_roots():
    rng = np.random.default_rng(1)
    for _ in range(200):
        p0, p1 = rng.uniform(0.01, 1), -rng.uniform(0.01, 1)
        m0, m1 = rng.normal(size=2)
        s = K._KERNELS.get("_hermite_root_py", K._hermite_root)(p0, p1, m0, m1)
        c = [2 * p0 + m0 - 2 * p1 + m1, -3 * p0 - 2 * m0 + 3 * p1 - m1, m0, p0]
        real = [r.real for r in np.roots(c) if abs(r.imag) < 1e-9 and 0 < r.real < 1]
        assert s == pytest.approx(min(real), abs=1e-12)
