"""The compiled sliding-mode law (`_k_smc`) and its rigid-body kernels against Pinocchio and
the labelled Python variant of the law (`SlidingModeController._torque_python`: Pinocchio's
model terms and numpy products; `torque` itself runs `_k_smc`).

Tolerances: the kernels solve the same equations in the same order as the Python code but
with their own rigid-body recursions (not Pinocchio's) and without BLAS, so results agree
to rounding, not bit for bit: 1e-12 relative per evaluation. In closed loop the step-size
control turns such differences into slightly different steps (within the integrator's
rtol = 1e-8), so trajectories are compared at 1e-7.
"""

from __future__ import annotations

import numpy as np
import pytest

import pegasus
from pegasus import IntegratorOptions, simulate
from pegasus.control.base import Measurement
from pegasus.control.compiled import sample_of
from pegasus.control.sliding_mode import SlidingModeController
from pegasus.integration.controller_params import TELEMETRY_KEYS, _SmcKernel
from pegasus.integration.kernel_params import _kernel_params
from pegasus.integration.kernels import numba_available
from pegasus.integration.plant import _Plant
from pegasus.scenario import build, paper_scenario

pytestmark = pytest.mark.skipif(not numba_available(), reason="numba not installed")

PER_CALL_RTOL = 1e-12
CLOSED_LOOP_ATOL = 1e-7


def _kernels():
    from pegasus.integration.kernels import _compiled

    return _compiled()


@pytest.fixture(scope="module")
def ur5():
    return pegasus.RobotModel.from_example_robot_data("ur5", "tool0")


@pytest.mark.parametrize("which", ["pegasus", "ur5"])
def test_crba_rnea_jacobian_match_pinocchio(which, pegasus_robot, ur5, rng):
    """M(q), C(q, v) v + g(q) and the tip Jacobian of the kernels equal Pinocchio's."""
    robot = pegasus_robot if which == "pegasus" else ur5
    urdf = robot.in_urdf_coordinates()
    P = _kernel_params(_Plant(urdf, None, None, None, None))
    k = _kernels()
    n = robot.n
    M, h, J = np.zeros((n, n)), np.zeros(n), np.zeros((3, n))
    for _ in range(20):
        q, v = rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
        k["_k_fk"](P, q)
        k["_k_bodies"](P, v)
        k["_k_nle"](P, h)
        k["_k_crba"](P, M)
        tip = np.zeros(3)
        k["_k_tip"](P, tip)
        k["_k_tip_jacobian"](P, tip, J)
        Mr = urdf.mass_matrix(q)
        hr = urdf.nonlinear_effects(q, v)
        Jr = urdf.tip_jacobian(q)
        assert np.linalg.norm(M - Mr) <= PER_CALL_RTOL * np.linalg.norm(Mr)
        assert np.linalg.norm(h - hr) <= PER_CALL_RTOL * 10 * np.linalg.norm(hr)
        assert np.linalg.norm(J - Jr) <= PER_CALL_RTOL * np.linalg.norm(Jr)
        assert np.linalg.norm(tip - urdf.tip_position(q)) <= 1e-15 * 10


def _replay(changes: dict, duration: float = 0.6):
    """Feed one recorded run's measurements to a Python controller and to the kernel."""
    sc = paper_scenario().replace(**changes)
    setup = build(sc)
    res = simulate(
        setup.robot, q0=setup.q0, v0=setup.v0, duration=duration, wall=setup.wall,
        friction=setup.friction, controller=setup.controller, control_rate=1000.0,
        torque_disturbance=setup.torque_disturbance,
        options=IntegratorOptions(compiled_controller=False),
    )
    py, kc_obj = build(sc).controller, build(sc).controller
    k = _kernels()
    kc = None
    worst = 0.0
    contact_samples = 0
    for j, i in enumerate(np.flatnonzero(res.is_sample)):
        m = Measurement(res.t[i], res.q[i].copy(), res.v[i].copy(),
                        res.friction_state[i].copy(),
                        float(res.contact_force[i]) * setup.wall.n, 1e-3)
        if j == 0:
            py.reset(m)
            kc_obj.reset(m)
            kc = _SmcKernel.pack(kc_obj)
            assert kc is not None
        u_py = py._torque_python(m)
        k["_k_smc"](kc.params, kc.state, sample_of(m), kc.u)
        scale = max(1.0, float(np.max(np.abs(u_py))))
        worst = max(worst, float(np.max(np.abs(u_py - kc.u))) / scale)
        tele_py, tele_k = py.telemetry(), kc.telemetry()
        assert tele_py.keys() == tele_k.keys() == set(TELEMETRY_KEYS)
        for key in TELEMETRY_KEYS:
            np.testing.assert_allclose(tele_k[key], tele_py[key], rtol=1e-10, atol=1e-12)
        contact_samples += tele_py["contact_force_model"][0] > 0
    kc.store()
    return py, kc_obj, worst, contact_samples


CONFIGS = {
    "paper output": {},
    "paper full": {"controller.mode": "full"},
    "no attenuator": {"controller.kind": "smc"},
    "boundary layer, accel beta": {"controller.switching": "boundary-layer",
                                   "controller.boundary_layer": [0.05],
                                   "controller.beta_mode": "accel"},
    "printed law": {"controller.printed_law": True},
    "no contact feed-forward": {"controller.contact_feedforward": "none"},
    "wrong wall model": {"controller.model_stiffness_scale": 1.5,
                         "controller.model_wall_offset_m": 1e-3},
    "no friction": {"friction.enabled": False},
}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_compiled_law_matches_python_controller_sample_by_sample(name):
    """Same measurements in, same torque out (1e-12 relative) through contact; the state
    written back into the object equals the Python object's."""
    py, kc_obj, worst, contact_samples = _replay(CONFIGS[name])
    assert worst <= PER_CALL_RTOL
    if name != "no contact feed-forward":
        assert contact_samples > 100  # the contact branch was exercised
    np.testing.assert_allclose(kc_obj.x1, py.x1, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(kc_obj.eta, py.eta, rtol=1e-10, atol=1e-12)
    if py.attenuator is not None:
        np.testing.assert_allclose(kc_obj.attenuator.state, py.attenuator.state,
                                   rtol=1e-10, atol=1e-12)
    if py.mode == "output":
        np.testing.assert_allclose(kc_obj._estimator._diff.state, py._estimator._diff.state,
                                   rtol=1e-10, atol=1e-10)


def _closed_loop(compiled: bool, duration: float = 0.5, **changes):
    setup = build(paper_scenario().replace(**changes))
    res = simulate(
        setup.robot, q0=setup.q0, v0=setup.v0, duration=duration, wall=setup.wall,
        friction=setup.friction, controller=setup.controller, control_rate=1000.0,
        torque_disturbance=setup.torque_disturbance, sensor_noise=setup.sensor_noise,
        options=IntegratorOptions(method="compiled", compiled_controller=compiled),
    )
    return res, setup.controller


@pytest.mark.parametrize("changes", [{}, {"disturbances.w0_std_rad": 1e-4}],
                         ids=["paper", "sensor noise"])
def test_closed_loop_with_compiled_law_matches_python_loop(changes):
    a, ca = _closed_loop(True, **changes)
    b, cb = _closed_loop(False, **changes)
    assert a.info["controller"] == "compiled" and b.info["controller"] == "python"
    assert [e.kind for e in a.events] == [e.kind for e in b.events] == ["onset"]
    assert abs(a.events[0].time - b.events[0].time) < 1e-9
    sa, sb = a.is_sample, b.is_sample
    np.testing.assert_allclose(a.q[sa], b.q[sb], atol=CLOSED_LOOP_ATOL, rtol=0)
    np.testing.assert_allclose(a.tau[sa], b.tau[sb], atol=1e-5, rtol=0)
    for key in TELEMETRY_KEYS:
        assert a.telemetry[key].shape == b.telemetry[key].shape
    np.testing.assert_allclose(a.telemetry["s"], b.telemetry["s"], atol=1e-5)
    # the controller objects end in the same state
    np.testing.assert_allclose(ca.x1, cb.x1, atol=1e-9)
    np.testing.assert_allclose(ca.telemetry()["u_inf"], cb.telemetry()["u_inf"], atol=1e-5)


def test_unsupported_controllers_stay_in_python():
    class Tweaked(SlidingModeController):
        pass

    setup = build(paper_scenario())
    c = setup.controller
    tweaked = Tweaked(c.robot, c.q_d, c.gains, wall=c.wall, friction=c.friction, mode=c.mode,
                      attenuator=c.attenuator)
    printed = build(paper_scenario().replace(**{"controller.contact_feedforward": "printed"}))
    for ctrl in (tweaked, printed.controller):
        assert not _SmcKernel.supported(ctrl)
        r = simulate(setup.robot, q0=setup.q0, duration=0.01, wall=setup.wall,
                     friction=setup.friction, controller=ctrl)
        assert r.info["controller"] == "python"
    r = simulate(setup.robot, q0=setup.q0, duration=0.01, wall=setup.wall,
                 friction=setup.friction, controller=build(paper_scenario()).controller,
                 options=IntegratorOptions(method="reference"))
    assert r.info["controller"] == "python"


def test_diverging_run_writes_the_state_back():
    """A run that diverges still leaves the controller object at its last sample."""
    setup = build(paper_scenario().replace(**{"simulation.control_rate_hz": 20.0,
                                              "wall.stiffness_N_m": 1e4}))
    with pytest.raises(pegasus.errors.SimulationDiverged) as info:
        simulate(setup.robot, q0=setup.q0, duration=1.5, wall=setup.wall,
                 friction=setup.friction, controller=setup.controller, control_rate=20.0,
                 options=IntegratorOptions(max_rhs_evaluations=2_000_000))
    res = info.value.result
    assert res.info["controller"] == "compiled"
    last = res.telemetry["s"][-1]
    np.testing.assert_array_equal(setup.controller.telemetry()["s"], last)


def _arrays(res):
    out = [res.t, res.q, res.v, res.friction_state, res.tau, res.contact_force, res.gap,
           res.tip_position]
    return out + [res.telemetry[k] for k in sorted(res.telemetry)]


def test_compiled_sample_loop_pauses_do_not_change_the_run(monkeypatch):
    """The compiled sample loop returns to Python at full record blocks, at wall-clock slices
    and at every contact event; none of these may change a bit of the trajectory."""
    from pegasus.integration import run_support

    # the paper's choices before issue 12 (sign held per sample, xi2(0) = y(0)): 3 onsets
    changes = {"wall.stiffness_N_m": 3e4, "disturbances.w0_std_rad": 1e-4,
               "controller.switching": "sign", "controller.boundary_layer": [0.0],
               "hinf.xi0": "measured"}
    ref, _ = _closed_loop(True, duration=0.6, **changes)
    assert len(ref.events) >= 4
    monkeypatch.setattr(run_support, "BLOCK_ROWS", 7)
    small, _ = _closed_loop(True, duration=0.6, **changes)
    monkeypatch.undo()
    setup = build(paper_scenario().replace(**changes))
    sliced = simulate(
        setup.robot, q0=setup.q0, v0=setup.v0, duration=0.6, wall=setup.wall,
        friction=setup.friction, controller=setup.controller, control_rate=1000.0,
        torque_disturbance=setup.torque_disturbance, sensor_noise=setup.sensor_noise,
        options=IntegratorOptions(method="compiled", max_wall_time=1e3),
    )
    for other in (small, sliced):
        assert [e.time for e in other.events] == [e.time for e in ref.events]
        for a, b in zip(_arrays(other), _arrays(ref), strict=True):
            np.testing.assert_array_equal(a, b)
        assert other.info["steps"] == ref.info["steps"]
        assert other.info["control_samples"] == ref.info["control_samples"] == 601
