"""The force sensor inside the simulator: closed forms at the sample instants, both loops.

A 1-DOF slider (prismatic along x, tip at the cart) held pressed into a spring wall by a
constant push equal to the wall's force is a static equilibrium: the true force is a constant
F0 n from t = 0, a step for the sensor (which starts unloaded). A compiled law stores every
`Sample.measured_force` it is given into its state, so the tests read what the controller
read, not only what the result recorded.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
import pytest

import pegasus
from pegasus.cli import main
from pegasus.control.admittance import AdmittanceController
from pegasus.control.compiled import CompiledController
from pegasus.control.parallel import ParallelForcePositionController
from pegasus.dynamics import RobotModel, Wall
from pegasus.dynamics.force_sensor import ForceSensor, ForceSensorSpec, noise_samples
from pegasus.errors import ForceSensorRequired, ParameterError, ScenarioError, SensorError
from pegasus.results import load_result
from pegasus.scenario import build

RATE = 1000.0
K_WALL = 1024.0  # [N/m]
X_WALL = 0.5  # wall plane x [m], normal -x
DEPTH = 0.03125  # [m]: q0 = X_WALL + DEPTH and F0 = K DEPTH are exact binary fractions
F0 = K_WALL * DEPTH  # 32 N
NORMAL = np.array([-1.0, 0.0, 0.0])
SLIDER = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <joint name="slide" type="prismatic">
    <parent link="base"/><child link="cart"/>
    <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="500" velocity="10"/>
  </joint>
  <link name="cart"><inertial><mass value="2.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="tip_joint" type="fixed"><parent link="cart"/><child link="tip"/></joint>
  <link name="tip"/>
</robot>
"""
WALL = Wall(point=(X_WALL, 0.0, 0.0), normal=tuple(NORMAL), stiffness=K_WALL)
# the equilibrium holds the true force at F0 to rounding (a few 1e-15 relative per step);
# the filter recursion adds one rounding per sample on O(F0) values: 1e-9 N is 1e5 x both
STEP_ATOL = 1e-9


class Push(NamedTuple):
    tau: np.ndarray  # the constant torque [N] (a force: the joint is prismatic)


@numba.njit(cache=False)
def recording_law(p, state, sample, tau):  # pragma: no cover - compiled
    """tau = p.tau; state = [count, f_0 (3), f_1 (3), ...] of the readings."""
    k = int(state[0])
    if 1 + 3 * k + 3 <= state.shape[0]:
        for m in range(3):
            state[1 + 3 * k + m] = sample.measured_force[m]
        state[0] = k + 1.0
    for i in range(tau.shape[0]):
        tau[i] = p.tau[i]


@pytest.fixture(scope="module")
def slider(tmp_path_factory: pytest.TempPathFactory) -> RobotModel:
    path = Path(tmp_path_factory.mktemp("slider13")) / "slider.urdf"
    path.write_text(SLIDER)
    return RobotModel.from_urdf(str(path), "tip")


def _run(slider: RobotModel, sensor: ForceSensorSpec | None, *, duration: float = 0.2,
         push: float = F0, q0: float = X_WALL + DEPTH, method: str = "compiled",
         compiled_controller: bool = True) -> tuple[pegasus.SimulationResult, np.ndarray]:
    """Run the held slider; (result, the readings the law got, shape (samples, 3))."""
    samples = int(round(duration * RATE)) + 1
    ctrl = CompiledController(recording_law, Push(np.array([push])), n=1,
                              state=np.zeros(1 + 3 * samples))
    opts = pegasus.IntegratorOptions(method=method, compiled_controller=compiled_controller)
    res = pegasus.simulate(slider, q0=[q0], duration=duration, wall=WALL, controller=ctrl,
                           control_rate=RATE, force_sensor=sensor, options=opts,
                           allow_initial_penetration=True)
    read = ctrl.state[1:].reshape(samples, 3)
    assert int(ctrl.state[0]) == samples == int(res.is_sample.sum())
    return res, read


def test_filter_step_response_at_the_samples_is_the_closed_form(slider: RobotModel) -> None:
    """A force step F0 n at t0 reads F0 (1 - exp(-2 pi fc t_k)) n at t_k (exact ZOH)."""
    fc = 20.0
    res, read = _run(slider, ForceSensorSpec(cutoff_hz=fc))
    assert res.info["controller"] == "compiled"
    np.testing.assert_allclose(res.contact_force, F0, rtol=1e-12)  # the step: constant force
    k = np.arange(len(read))
    step = F0 * (1.0 - np.exp(-2 * math.pi * fc * k / RATE))
    np.testing.assert_allclose(read[:, 0], -step, rtol=0, atol=STEP_ATOL)  # along n = -x
    np.testing.assert_array_equal(read[:, 1:], 0.0)
    assert read[0, 0] == 0.0  # unloaded at t0: the held input makes the reading a sample late
    # the result records what the law read, per control sample
    np.testing.assert_array_equal(res.measured_force[res.is_sample], read)
    assert res.info["force_sensor"]["cutoff_hz"] == fc
    assert res.info["force_sensor_saturated_samples"] == 0


def test_python_and_compiled_loops_read_the_same_bits(slider: RobotModel) -> None:
    """Compiled loop vs Python loop (same plant kernels): identical readings, bit for bit.

    The Pinocchio oracle ("reference") computes the true force with other roundings: equal
    to 1e-12 N there (the state is the same equilibrium).
    """
    spec = ForceSensorSpec(cutoff_hz=35.0, noise_std_N=0.4, bias_N=(0.5, -0.25, 0.0), seed=5)
    compiled, a = _run(slider, spec, duration=0.1)
    python, b = _run(slider, spec, duration=0.1, compiled_controller=False)
    ref, c = _run(slider, spec, duration=0.1, method="reference")
    assert (compiled.info["controller"], python.info["controller"]) == ("compiled", "python")
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(compiled.measured_force, python.measured_force)
    np.testing.assert_allclose(c, a, rtol=0, atol=1e-12)
    # and the standalone ForceSensor (the same kernel, its own seeded draws) reads the same
    s = ForceSensor(spec, RATE)
    standalone = np.array([s.measure(f * NORMAL) for f in compiled.contact_force[
        compiled.is_sample]])
    np.testing.assert_array_equal(standalone, a)


def test_saturation_at_the_range_is_clipped_and_counted(slider: RobotModel) -> None:
    """Range 20 N < F0 = 32 N: every reading is -20 N on x, each counted.

    With a 20 Hz filter the reading crosses the range where 32 (1 - a^k) > 20: the count is
    the number of such samples, in closed form.
    """
    res, read = _run(slider, ForceSensorSpec(range_N=20.0), duration=0.05)
    np.testing.assert_array_equal(read[:, 0], -20.0)
    assert res.info["force_sensor_saturated_samples"] == len(read)
    res_f, read_f = _run(slider, ForceSensorSpec(range_N=20.0, cutoff_hz=20.0), duration=0.1)
    a = math.exp(-2 * math.pi * 20.0 / RATE)
    k = np.arange(len(read_f))
    clipped = F0 * (1 - a**k) > 20.0
    assert res_f.info["force_sensor_saturated_samples"] == int(clipped.sum()) > 0
    np.testing.assert_array_equal(read_f[clipped, 0], -20.0)
    assert np.all(read_f[~clipped, 0] > -20.0)


def test_seeded_noise_and_bias_statistics_through_the_simulator(slider: RobotModel) -> None:
    """Noise std 0.5 N + bias: mean F0 n + b and std 0.5 N per axis over N = 2001 samples.

    Bounds: 5 standard errors (sigma / sqrt N for the mean, sigma / sqrt(2 (N - 1)) for the
    std). The readings are exactly (F0 n + b) + w_k with w_k `noise_samples` of the seed.
    """
    sigma, bias = 0.5, (1.0, -2.0, 0.5)
    spec = ForceSensorSpec(noise_std_N=sigma, bias_N=bias, seed=11)
    res, read = _run(slider, spec, duration=2.0)
    n = len(read)
    mean = F0 * NORMAL + np.array(bias)  # F0 n + b
    assert np.all(np.abs(read.mean(axis=0) - mean) < 5 * sigma / math.sqrt(n))
    assert np.all(np.abs(read.std(axis=0, ddof=1) - sigma) < 5 * sigma / math.sqrt(2 * (n - 1)))
    true = res.contact_force[res.is_sample][:, None] * NORMAL
    np.testing.assert_allclose(read, (true + np.array(bias)) + noise_samples(spec, n),
                               rtol=0, atol=1e-12)
    again, read2 = _run(slider, spec, duration=2.0)
    np.testing.assert_array_equal(read2, read)  # same seed, same readings
    _, other = _run(slider, dataclasses.replace(spec, seed=12), duration=0.05)
    assert not np.array_equal(other, read[: len(other)])


def test_no_sensor_reads_zeros_and_event_rows_hold_the_last_reading(slider: RobotModel) -> None:
    """Without a sensor: zeros. With one: an event row holds the previous sample's reading."""
    res, read = _run(slider, None, duration=0.05)
    assert np.all(res.contact_force > 30.0)  # in contact all along, yet:
    np.testing.assert_array_equal(read, 0.0)
    np.testing.assert_array_equal(res.measured_force, 0.0)
    assert res.info["force_sensor"] is None and res.info["force_sensor_saturated_samples"] == 0
    # from 2 mm off the wall, pushed: the onset is an event row between two samples
    hit, _ = _run(slider, ForceSensorSpec(), duration=0.2, push=5.0, q0=X_WALL - 0.002)
    rows = np.flatnonzero(~hit.is_sample)
    assert len(rows) >= 1 and hit.events[0].kind == "onset"
    for r in rows:
        np.testing.assert_array_equal(hit.measured_force[r], hit.measured_force[r - 1])


def test_measured_force_round_trips_through_a_result_file(slider: RobotModel,
                                                         tmp_path: Path) -> None:
    """Saved and loaded bit for bit (result format 2)."""
    res, _ = _run(slider, ForceSensorSpec(noise_std_N=0.2, seed=1), duration=0.02)
    back = load_result(res.save(tmp_path / "r.npz"), robot=slider)
    np.testing.assert_array_equal(back.measured_force, res.measured_force)
    assert back.info["force_sensor"]["noise_std_N"] == 0.2


def test_a_version_1_result_file_loads_with_zeros_a_version_2_needs_the_array(
        slider: RobotModel, tmp_path: Path) -> None:
    """Format 1 had no measured_force: it loads as zeros; a format-2 file without it is refused."""
    import json

    from pegasus.errors import ResultError

    res, _ = _run(slider, ForceSensorSpec(bias_N=1.0), duration=0.02)
    with np.load(res.save(tmp_path / "r.npz"), allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    header = json.loads(str(arrays["__pegasus_result__"]))
    assert header["format_version"] == 2
    del arrays["measured_force"]
    np.savez_compressed(tmp_path / "v2.npz", **arrays)
    with pytest.raises(ResultError, match="measured_force"):
        load_result(tmp_path / "v2.npz", robot=slider)
    arrays["__pegasus_result__"] = np.array(json.dumps({**header, "format_version": 1}))
    np.savez_compressed(tmp_path / "v1.npz", **arrays)
    old = load_result(tmp_path / "v1.npz", robot=slider)
    np.testing.assert_array_equal(old.measured_force, np.zeros((len(res.t), 3)))
    np.testing.assert_array_equal(old.q, res.q)


def test_force_panel_draws_the_reading_dashed_beside_the_true_force(slider: RobotModel) -> None:
    from matplotlib.figure import Figure

    from pegasus.viz.figures_run import plot_force

    res, read = _run(slider, ForceSensorSpec(cutoff_hz=20.0), duration=0.05)
    ax = plot_force(Figure().subplots(), res)
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert lines["F measured"].get_linestyle() == "--"
    np.testing.assert_allclose(lines["F measured"].get_ydata(), -read[:, 0])  # . n = -x
    none, _ = _run(slider, None, duration=0.02)
    assert "F measured" not in {ln.get_label() for ln in plot_force(Figure().subplots(),
                                                                     none).get_lines()}


def test_reads_force_flags_and_the_api_refusals(slider: RobotModel) -> None:
    """Admittance and parallel read the force: without a sensor simulate refuses them."""
    adm = AdmittanceController(slider, [X_WALL], NORMAL, mass=1.0, damping=500.0,
                               stiffness=0.0, force_ref=25.0, inner_stiffness=3000.0,
                               inner_damping=40.0)
    par = ParallelForcePositionController(slider, [X_WALL], NORMAL, position_stiffness=1e3,
                                          damping=60.0, force_ref=25.0, force_gain=0.2,
                                          force_integral_gain=5.0)
    assert adm.reads_force and par.reads_force
    assert not pegasus.Controller.reads_force
    for ctrl in (adm, par):
        with pytest.raises(ForceSensorRequired, match=r"force_sensor=ForceSensorSpec\(\)") as e:
            pegasus.simulate(slider, q0=[X_WALL - 0.01], duration=0.01, wall=WALL,
                             controller=ctrl)
        assert isinstance(e.value, ParameterError) and "reads the measured" in str(e.value)
    with pytest.raises(SensorError, match=r"force_sensor.cutoff_hz: .*Nyquist.*below 50 Hz"):
        pegasus.simulate(slider, q0=[X_WALL - 0.01], duration=0.01, wall=WALL,
                         control_rate=100.0, force_sensor=ForceSensorSpec(cutoff_hz=50.0))
    with pytest.raises(ParameterError, match="force_sensor must be a .*ForceSensorSpec"):
        pegasus.simulate(slider, q0=[X_WALL - 0.01], duration=0.01, wall=WALL,
                         force_sensor={"range_N": 100.0})  # type: ignore[arg-type]


def _no_sensor(scenario: pegasus.Scenario) -> pegasus.Scenario:
    return dataclasses.replace(scenario, force_sensor=None)


def test_scenario_force_sensor_section_and_its_errors() -> None:
    """[force_sensor]: the rig's defaults; each bad key a ScenarioError naming key and fix."""
    paper = pegasus.paper_scenario()
    assert paper.force_sensor_spec() == ForceSensorSpec()  # 222.41 N, ideal otherwise
    bare = _no_sensor(paper)
    assert bare.force_sensor_spec() is None and "force_sensor" not in bare.to_dict()
    assert pegasus.Scenario.from_toml_text(paper.to_toml()) == paper
    # --set on a scenario without the section adds it, with the other keys at their defaults
    noisy = bare.replace(**{"force_sensor.noise_std_N": 0.5, "force_sensor.bias_N": [1, 2, 3]})
    assert noisy.force_sensor_spec() == ForceSensorSpec(noise_std_N=0.5, bias_N=(1.0, 2.0, 3.0))
    for kind in ("admittance", "parallel"):
        with pytest.raises(ScenarioError, match=rf"--controller {kind} .*\[force_sensor\]"):
            build(bare, controller=kind)
        with pytest.raises(ScenarioError, match=rf"controller.kind = '{kind}' .*add a "):
            build(bare.replace(**{"controller.kind": kind}))
    for key, value, fix in (
        ("cutoff_hz", 500.0, "below 500 Hz"),
        ("cutoff_hz", 0.0, "leave it out"),
        ("noise_std_N", -0.1, "use 0 for a noiseless sensor"),
        ("range_N", -5.0, "222.41"),
        ("bias_N", [1.0, 2.0], "three"),
        ("seed", -1, ">= 0"),
    ):
        with pytest.raises(ScenarioError, match=rf"force_sensor.{key}: .*{fix}"):
            paper.replace(**{f"force_sensor.{key}": value})
    # the Nyquist check follows the control rate
    assert paper.replace(**{"force_sensor.cutoff_hz": 500.0,
                            "simulation.control_rate_hz": 2000.0}).force_sensor.cutoff_hz == 500
    with pytest.raises(ScenarioError, match=r"key 'noise_std' \(did you mean 'noise_std_N'"):
        paper.replace(**{"force_sensor.noise_std": 1.0})


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--controller", "admittance"], "[force_sensor]"),
        (["--set", "force_sensor.cutoff_hz=500"], "Nyquist"),
        (["--set", "force_sensor.noise_std_N=-1"], "force_sensor.noise_std_N"),
        (["--set", "force_sensor.noise_std=1"], "did you mean 'noise_std_N'"),
    ],
)
def test_cli_force_sensor_errors_are_one_line_exit_2(args, word, tmp_path, capsys) -> None:
    """Each bad input: one `pegasus: error:` line naming the key, exit status 2."""
    path = tmp_path / "no-sensor.toml"
    path.write_text(_no_sensor(pegasus.paper_scenario()).to_toml())
    where = [str(path)] if args[0] == "--controller" else []
    assert main(["simulate", *where, *args, "--duration", "0.01"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("pegasus: error")]
    assert len(err) == 1 and word in err[0]


def test_cli_set_force_sensor_key_runs(capsys) -> None:
    """`--set force_sensor.noise_std_N=0.5` is a valid override (a 10 ms run)."""
    assert main(["simulate", "--set", "force_sensor.noise_std_N=0.5", "--duration", "0.01",
                 "--json", "-"]) == 0
    assert '"final_force_N"' in capsys.readouterr().out


@pytest.mark.slow
def test_paper_trajectory_does_not_depend_on_its_sensor() -> None:
    """The paper's law does not read the force: with or without a (noisy) sensor, same bits."""
    paper = pegasus.paper_scenario()
    runs = [pegasus.run_scenario(s, duration=0.5).result for s in (
        paper, _no_sensor(paper),
        paper.replace(**{"force_sensor.noise_std_N": 2.0, "force_sensor.cutoff_hz": 30.0}))]
    for r in runs[1:]:
        for col in ("t", "q", "v", "tau", "contact_force"):
            np.testing.assert_array_equal(getattr(r, col), getattr(runs[0], col))
    assert not np.array_equal(runs[2].measured_force, runs[0].measured_force)
