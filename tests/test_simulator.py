"""The hybrid simulator: conservation, analytic contact, events, ZOH, determinism, faults."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import EVENT_RTOL

import pegasus
from pegasus import DahlFriction, IntegratorOptions, Wall, simulate
from pegasus.errors import ParameterError, ShapeError, SimulationDiverged

TIGHT = IntegratorOptions(rtol=1e-10, atol=1e-12)


def test_passive_arm_conserves_energy(pegasus_robot):
    """Without friction, wall or torque, kinetic + potential energy drifts < 1e-6 (relative)
    over 5 s at the default tolerances (rtol 1e-8: local errors of 1e-8 over ~5e3 steps)."""
    q0, v0 = np.array([0.3, 0.9, -0.2]), np.array([1.0, -0.5, 2.0])
    res = simulate(pegasus_robot, q0=q0, v0=v0, duration=5.0)
    E = np.array(
        [
            pegasus_robot.kinetic_energy(q, v) + pegasus_robot.potential_energy(q)
            for q, v in zip(res.q, res.v, strict=True)
        ]
    )
    assert np.abs(E - E[0]).max() / abs(E[0]) < 1e-6
    assert res.events == []


def test_slider_strikes_spring_wall_analytically(slider_urdf):
    """A free slider (m = 2 kg) at v0 hits a spring wall k at gap/v0, stays pi sqrt(m/k) and
    leaves at -v0 (relative error <= 1e-6, the issue's bound)."""
    robot = pegasus.RobotModel.from_urdf(slider_urdf, "tip")
    m, k, v0, gap = 2.0, 500.0, 0.5, 0.5
    wall = Wall(point=(0.1 + gap, 0, 0), normal=(-1, 0, 0), stiffness=k)
    res = simulate(robot, q0=[0.0], v0=[v0], duration=2.0, wall=wall, options=TIGHT)
    onset, release = res.events
    assert (onset.kind, release.kind) == ("onset", "release")
    assert onset.time == pytest.approx(gap / v0, rel=EVENT_RTOL)
    assert release.time - onset.time == pytest.approx(math.pi * math.sqrt(m / k), rel=EVENT_RTOL)
    assert release.tip_velocity[0] == pytest.approx(-v0, rel=EVENT_RTOL)
    assert onset.normal_velocity == pytest.approx(-v0, rel=EVENT_RTOL)
    # peak force of the undamped spring: k * v0 * sqrt(m/k) (sampled at 1 kHz: within 0.1 %)
    assert res.contact_force.max() == pytest.approx(v0 * math.sqrt(m * k), rel=1e-3)
    assert res.metrics["contacts"] == 1 and res.metrics["rebounds"] == 1


def _reference_rk4(robot, q0, duration, wall, friction, controller, rate, h):
    """Fixed-step RK4 from the public model API, torque held per sample; gap sign changes
    located by linear interpolation between steps."""
    n = robot.n

    def rhs(y, tau):
        q, v, z = y[:n], y[n : 2 * n], y[2 * n :]
        p = robot.tip_position(q)
        J = robot.tip_jacobian(q)
        tau_tot = tau + J.T @ wall.force(p) - friction.torque(v, z)
        return np.concatenate(
            [v, robot.forward_dynamics(q, v, tau_tot), friction.state_derivative(v, z)]
        )

    y = np.concatenate([q0, np.zeros(2 * n)])
    steps = round(1 / (rate * h))
    out, onsets = [y.copy()], []
    g_prev = wall.gap(robot.tip_position(y[:n]))
    for k in range(round(duration * rate)):
        meas = pegasus.Measurement(
            k / rate,
            y[:n].copy(),
            y[n : 2 * n].copy(),
            y[2 * n :].copy(),
            np.zeros(3),
            1 / rate,
        )
        tau = controller(meas)
        for i in range(steps):
            k1 = rhs(y, tau)
            k2 = rhs(y + h / 2 * k1, tau)
            k3 = rhs(y + h / 2 * k2, tau)
            k4 = rhs(y + h * k3, tau)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            g = wall.gap(robot.tip_position(y[:n]))
            if g_prev >= 0 > g:
                t_step = k / rate + i * h
                onsets.append(t_step + h * g_prev / (g_prev - g))
            g_prev = g
        out.append(y.copy())
    return np.array(out), onsets


@pytest.mark.slow
def test_event_located_run_matches_fixed_step_reference(pegasus_robot):
    """The adaptive, event-located run agrees with fixed-step RK4 at h = 5e-5 s (20 steps per
    sample) on the Pegasus falling onto the wall under a sampled PD law with Dahl friction.

    Tolerances: joint positions 1e-6 rad at every sample (RK4's global error at this h is
    O(h^4) ~ 1e-9 away from the contact kink; each kink crossing costs O(h^2 k/m) ~ 1e-7) and
    onset time 1e-6 s (the reference locates it by linear interpolation within a step).
    """
    robot = pegasus_robot
    friction = DahlFriction((0.05, 0.05, 0.02), (10.0, 10.0, 5.0), (0.1, 0.1, 0.05))
    wall = Wall.paper(x0=0.45, stiffness=1000.0)
    q_ref = np.array([0.1, 0.2, -0.2])

    def pd(meas):
        return 0.3 * (q_ref - meas.q) - 0.02 * meas.v + robot.gravity_torque(meas.q) * 0.5

    q0 = np.array([0.0, 1.2, 1.2])
    res = simulate(
        robot,
        q0=q0,
        duration=0.5,
        wall=wall,
        friction=friction,
        controller=pd,
        control_rate=1000.0,
        options=TIGHT,
    )
    ref, ref_onsets = _reference_rk4(robot, q0, 0.5, wall, friction, pd, 1000.0, 5e-5)
    samples = res.is_sample
    assert samples.sum() == 501
    np.testing.assert_allclose(res.q[samples], ref[:, :3], atol=1e-6)
    assert len(res.onsets) == len(ref_onsets) >= 1
    for e, t_ref in zip(res.onsets, ref_onsets, strict=True):
        assert abs(e.time - t_ref) < 1e-6
        # the located event sits on the wall to within the event tolerance times the speed
        assert abs(wall.gap(robot.tip_position(e.q))) < 1e-10


def test_controller_runs_at_fixed_rate_with_zero_order_hold(slider_urdf):
    """The controller is called once per sample at t_k = k Ts; tau is held in between
    (rows added at events carry the last sample's torque)."""
    robot = pegasus.RobotModel.from_urdf(slider_urdf, "tip")
    calls = []

    def ctrl(meas):
        calls.append(meas.t)
        return np.array([10.0 * meas.t])

    wall = Wall(point=(0.2, 0, 0), normal=(-1, 0, 0), stiffness=1e4)
    res = simulate(
        robot,
        q0=[0.0],
        v0=[0.3],
        duration=0.5,
        wall=wall,
        controller=ctrl,
        control_rate=200.0,
    )
    np.testing.assert_allclose(calls, np.arange(101) / 200.0, atol=1e-12)
    for e in res.events:
        i = int(np.searchsorted(res.t, e.time))
        held = 10.0 * math.floor(e.time * 200.0 + 1e-12) / 200.0
        assert res.t[i] == e.time and res.tau[i, 0] == pytest.approx(held)
    # between samples the motion is that of a constant force: a = tau/m exactly (no wall)
    free = simulate(robot, q0=[0.0], duration=0.1, controller=lambda m: [1.0], options=TIGHT)
    np.testing.assert_allclose(free.v[:, 0], free.t / 2.0, atol=1e-10)


def test_same_inputs_give_identical_results(pegasus_robot):
    """Two runs with the same inputs are bit-identical (arrays and events)."""
    kw = dict(
        q0=[0.0, 1.2, 1.2],
        duration=0.5,
        wall=Wall.paper(0.45, 1000.0),
        friction=DahlFriction.uniform(3, 0.05, 10.0, 0.1),
        torque_disturbance=pegasus.paper_torque_disturbance(),
    )
    a, b = simulate(pegasus_robot, **kw), simulate(pegasus_robot, **kw)
    for name in ("t", "q", "v", "friction_state", "tau", "contact_force", "gap"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert [(e.kind, e.time) for e in a.events] == [(e.kind, e.time) for e in b.events]


def test_friction_state_is_carried(pegasus_robot):
    """The Dahl state evolves with the motion and stays within +-Fc (w2 = 0, z0 = 0)."""
    fr = DahlFriction.uniform(3, 0.05, 10.0, 0.1)
    res = simulate(pegasus_robot, q0=[0.0, 1.2, 1.2], duration=0.5, friction=fr)
    assert np.abs(res.friction_state).max() > 0.05
    assert np.abs(res.friction_state).max() <= 0.1 * (1 + 1e-9)


def test_unstable_loop_raises_with_partial_trajectory(pegasus_robot):
    """Positive position feedback explodes: SimulationDiverged keeps the run so far."""
    with pytest.raises(SimulationDiverged) as info:
        simulate(
            pegasus_robot,
            q0=[0.1, 0.5, 0.5],
            duration=5.0,
            controller=lambda m: 1e3 * m.q + 10 * m.v,
        )
    res = info.value.result
    assert res is not None and res.status == "diverged"
    assert 0 < res.t[-1] < 5.0 and len(res.t) > 1
    assert "reduce the gains" in str(info.value)


def test_non_finite_controller_output_is_a_divergence(pegasus_robot):
    """A controller returning NaN stops the run with SimulationDiverged, not a NaN result."""
    with pytest.raises(SimulationDiverged, match="non-finite torque"):
        simulate(
            pegasus_robot,
            q0=[0, 0.5, 0.5],
            duration=0.1,
            controller=lambda m: np.full(3, np.nan) if m.t > 0.05 else np.zeros(3),
        )


@pytest.mark.parametrize(
    "kwargs, exc, word",
    [
        ({"control_rate": 0.0}, ParameterError, "control_rate"),
        ({"control_rate": -5.0}, ParameterError, "control_rate"),
        ({"duration": 0.0}, ParameterError, "duration"),
        ({"q0": [0.0, 0.0]}, ShapeError, r"\(3,\)"),
        ({"v0": [[0.0, 0.0, 0.0, 1.0]]}, ShapeError, r"\(3,\)"),
        ({"q0": [0.0, float("nan"), 0.0]}, ShapeError, "non-finite"),
        (
            {"friction": DahlFriction.uniform(2, 0.1, 1.0, 1.0)},
            ParameterError,
            "joints",
        ),
    ],
)
def test_bad_simulation_input_raises(pegasus_robot, kwargs, exc, word):
    """Bad rates, durations, shapes and mismatched friction give typed errors."""
    args = {"q0": [0.0, 0.5, 0.5], "duration": 0.1} | kwargs
    with pytest.raises(exc, match=word):
        simulate(pegasus_robot, **args)


def test_controller_with_wrong_torque_shape(pegasus_robot):
    """A controller returning the wrong shape names the expected one."""
    with pytest.raises(ShapeError, match=r"expected \(3,\)"):
        simulate(pegasus_robot, q0=[0, 0.5, 0.5], duration=0.01, controller=lambda m: [0.0])


def test_sinusoid_sample_equals_calls():
    """`Sinusoid.sample` (used by the metrics) is the per-time call, vectorised: equal bits."""
    ts = np.arange(0.0, 10.0005, 1e-3)
    for s in (pegasus.paper_torque_disturbance(),
              pegasus.Sinusoid(amplitude=(0.3, 0.1), omega=(2.0, 7.0), phase=0.2,
                               offset=(0.01, 0.0))):
        np.testing.assert_array_equal(s.sample(ts), np.array([s(t) for t in ts]))
