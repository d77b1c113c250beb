"""A user's compiled law (`pegasus.control.compiled`) in the compiled sample loop.

The loop and the Python path call the same compiled function, so they must agree bit for
bit; a plain Python `Controller` doing the same arithmetic agrees to rounding.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np
import pytest

import pegasus
from pegasus.control.base import Controller, Measurement
from pegasus.control.compiled import CompiledController, Sample
from pegasus.errors import ParameterError, SimulationDiverged
from pegasus.scenario import build

SETUP = build(pegasus.paper_scenario())  # the paper's arm, wall, friction, q0 and q_d
Q0 = SETUP.q0


class Gains(NamedTuple):
    q_d: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    full_state: bool


@numba.njit
def pd_law(p: Any, state: Any, sample: Any, tau: Any) -> None:
    """PD on the true velocity (full state) or the backward difference of q (state: last q)."""
    for i in range(tau.shape[0]):
        v = sample.v[i] if p.full_state else (sample.q[i] - state[i]) / sample.sample_time
        tau[i] = p.kp[i] * (p.q_d[i] - sample.q[i]) - p.kd[i] * v
        state[i] = sample.q[i]
    state[3] = -sample.measured_force[0]  # the last normal force read [N] (normal -x)


class PythonPD(Controller):
    def __init__(self, g: Gains) -> None:
        self.n, self.g = 3, g

    def reset(self, m: Measurement) -> None:
        self.prev = Q0.copy()

    def torque(self, m: Measurement) -> np.ndarray:
        g = self.g
        v = m.v if g.full_state else (m.q - self.prev) / m.sample_time
        self.prev = m.q.copy()
        return g.kp * (g.q_d - m.q) - g.kd * v


def _run(ctrl: Any, **opts: Any) -> Any:
    return pegasus.simulate(
        SETUP.robot, q0=Q0, duration=1.0, wall=SETUP.wall, friction=SETUP.friction,
        controller=ctrl, sensor_noise=lambda t: 1e-5 * np.sin(100 * t) * np.ones(3),
        force_sensor=pegasus.ForceSensorSpec(),  # ideal below 222 N: the law logs the force
        options=pegasus.IntegratorOptions(**opts),
    )


def _gains(full: bool) -> Gains:
    return Gains(SETUP.q_d.copy(), np.full(3, 60.0), np.full(3, 4.0), full)


@pytest.mark.parametrize("full", [False, True])
def test_compiled_loop_equals_python_loop_and_python_controller(full: bool) -> None:
    g = _gains(full)
    state0 = np.concatenate([Q0, [0.0]])
    loop = CompiledController(pd_law, g, n=3, state=state0)
    res = _run(loop)
    assert res.info["controller"] == "compiled"
    assert len(res.events) >= 1  # the law drives the tip into the wall: contact is exercised
    py_loop = _run(CompiledController(pd_law, g, n=3, state=state0), compiled_controller=False)
    assert py_loop.info["controller"] == "python"
    # the same compiled function on the same inputs: the same trajectory, bit for bit
    np.testing.assert_array_equal(res.q, py_loop.q)
    np.testing.assert_array_equal(res.tau, py_loop.tau)
    # numpy arithmetic instead of the compiled loop's scalar loop: equal to rounding, which
    # the adaptive steps of 1 s of contact amplify at most to ~1e-9 rad
    ref = _run(PythonPD(g))
    np.testing.assert_allclose(res.q, ref.q, atol=1e-9)
    # the state after the run is the loop's (shared with the object): the last q and force
    assert loop.state[3] == pytest.approx(float(res.contact_force[-1]), abs=1e-12)
    np.testing.assert_allclose(loop.state[:3], res.q[-1], atol=1e-5)  # + noise of 1e-5 rad


def test_reset_restores_the_initial_state_and_torque_is_the_same_function() -> None:
    ctrl = CompiledController(pd_law, _gains(False), n=3, state=np.concatenate([Q0, [0.0]]))
    m = Measurement(0.0, Q0 + 0.01, np.zeros(3), np.zeros(3), np.array([-2.5, 0.0, 0.0]), 1e-3)
    ctrl.reset(m)
    tau = ctrl.torque(m)
    np.testing.assert_allclose(tau, 60.0 * (SETUP.q_d - Q0 - 0.01)
                               - 4.0 * 0.01 / 1e-3, rtol=1e-12)
    assert ctrl.state[3] == 2.5
    ctrl.reset(m)
    np.testing.assert_array_equal(ctrl.state, np.concatenate([Q0, [0.0]]))


def test_a_plain_python_law_is_compiled_and_a_nan_torque_is_refused() -> None:
    def nan_law(p: Any, state: Any, sample: Any, tau: Any) -> None:
        for i in range(tau.shape[0]):
            tau[i] = np.nan if sample.t > 0.0105 else 0.0

    with pytest.raises(SimulationDiverged, match="torque"):
        _run(CompiledController(nan_law, _gains(False), n=3))


def test_bad_params_and_law_are_typed_errors() -> None:
    with pytest.raises(ParameterError, match="NamedTuple"):
        CompiledController(pd_law, {"kp": 1.0}, n=3)
    with pytest.raises(ParameterError, match="function"):
        CompiledController(3.0, _gains(False), n=3)
    with pytest.raises(ParameterError, match="n must be"):
        CompiledController(pd_law, _gains(False), n=0)


def test_sample_fields_are_the_documented_ones() -> None:
    assert Sample._fields == ("t", "q", "v", "z", "measured_force", "sample_time")


@pytest.mark.parametrize("robot_name", ["pegasus", "ur5"])
def test_pd_baseline_is_the_compiled_law_and_equals_pinocchio(robot_name: str) -> None:
    """`PDGravityController.torque` runs `_k_pd`: G(q) from the kernels equals Pinocchio's."""
    from pegasus.control.baselines import PDGravityController

    robot = (SETUP.robot if robot_name == "pegasus"
             else pegasus.RobotModel.from_example_robot_data("ur5", "tool0"))
    n = robot.n
    rng = np.random.default_rng(3)
    q_d = rng.uniform(-1, 1, n)
    kp, kd = rng.uniform(5, 50, n), rng.uniform(0.5, 5, n)
    ctrl = PDGravityController(robot, q_d, kp, kd, mode="full")
    for _ in range(10):
        q, v = rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)
        m = Measurement(0.0, q, v, np.zeros(n), np.zeros(3), 1e-3)
        ctrl.reset(m)
        assert ctrl._kernel is not None
        tau = ctrl.torque(m)
        ref = robot.gravity_torque(q) - kp * (q - q_d) - kd * v
        scale = max(1.0, float(np.max(np.abs(ref))))
        np.testing.assert_allclose(tau, ref, atol=1e-12 * scale)  # two ways to sum RNEA terms
        np.testing.assert_array_equal(ctrl.telemetry()["x3_hat"], v)


def test_pd_baseline_runs_in_the_compiled_loop() -> None:
    run = pegasus.run_scenario(pegasus.paper_scenario(), controller="pd", duration=0.5)
    assert run.result.info["controller"] == "compiled"
    assert run.result.telemetry["x3_hat"].shape == (len(run.result.telemetry["t"]), 3)


def test_a_users_law_is_not_announced_as_the_once_per_install_compile(monkeypatch: Any) -> None:
    """The loop made for a user's law compiles in every process: no "once" message for it."""
    import io

    from pegasus.integration import compile_clock

    @numba.njit
    def zero_law(p: Any, state: Any, sample: Any, tau: Any) -> None:
        for i in range(tau.shape[0]):
            tau[i] = 0.0

    # the kernels compiled or loaded first (on a cold cache they are announced, rightly)
    _run(CompiledController(pd_law, _gains(False), n=3, state=np.concatenate([Q0, [0.0]])))
    monkeypatch.setattr(compile_clock, "_announced", compile_clock.threading.Event())
    err = io.StringIO()
    monkeypatch.setattr(compile_clock.sys, "stderr", err)
    res = _run(CompiledController(zero_law, _gains(False), n=3))
    assert res.info["controller"] == "compiled" and res.info["compile_time_s"] > 0.0
    assert "compiling kernels once" not in err.getvalue()
