"""Result files: bit-exact save/load round trip, typed errors, `simulate --save` and `replay`."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import stderr_lines

import pegasus
from pegasus.errors import PegasusError, ResultError, SimulationDiverged
from pegasus.results import load_result, save_result

ARRAYS = (
    "t",
    "q",
    "v",
    "friction_state",
    "tau",
    "contact_force",
    "gap",
    "tip_position",
    "is_sample",
)


def assert_results_identical(a, b) -> None:
    """Every array bit for bit (same dtype), every event field exactly, same info/status."""
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=True), name
    assert list(a.telemetry) == list(b.telemetry)
    for key in a.telemetry:
        assert a.telemetry[key].dtype == b.telemetry[key].dtype, key
        assert np.array_equal(a.telemetry[key], b.telemetry[key], equal_nan=True), key
    assert len(a.events) == len(b.events)
    for ea, eb in zip(a.events, b.events, strict=True):
        assert ea.kind == eb.kind
        assert ea.time == eb.time
        assert ea.normal_velocity == eb.normal_velocity
        assert ea.force == eb.force
        assert np.array_equal(ea.tip_velocity, eb.tip_velocity)
        assert np.array_equal(ea.q, eb.q)
        assert ea.max_gap_after == eb.max_gap_after or (
            math.isnan(ea.max_gap_after) and math.isnan(eb.max_gap_after)
        )
    assert a.control_rate == b.control_rate
    assert a.status == b.status


@pytest.fixture(scope="module")
def paper_run():
    from pegasus.scenario import paper_scenario, run_scenario

    return run_scenario(paper_scenario(), duration=0.3)


@pytest.fixture(scope="module")
def saved(paper_run, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("results") / "run.npz"
    save_result(paper_run.result, path)
    return path


def test_round_trip_is_bit_exact(paper_run, saved):
    """Arrays, telemetry, events, info, metadata and the wall survive exactly."""
    r = paper_run.result
    assert r.events, "the 0.3 s paper run has a contact onset"
    back = load_result(saved)
    assert_results_identical(r, back)
    assert back.info == r.info
    assert back.metadata["scenario_toml"] == r.metadata["scenario_toml"]
    assert np.array_equal(back.metadata["q_d"], r.metadata["q_d"])
    assert back.metadata["force_ref_N"] == r.metadata["force_ref_N"]
    assert np.array_equal(back.wall.p, r.wall.p) and np.array_equal(back.wall.n, r.wall.n)
    assert (back.wall.stiffness, back.wall.damping) == (r.wall.stiffness, r.wall.damping)
    assert back.metrics == r.metrics


def test_loaded_robot_is_rebuilt(paper_run, saved):
    """The robot is the bundled Pegasus in paper coordinates, with the same dynamics."""
    r, back = paper_run.result, load_result(saved)
    assert back.robot.name == "pegasus" and back.robot.tip_frame == r.robot.tip_frame
    assert back.robot.coordinates.name == "paper"
    q = r.q[-1]
    assert np.array_equal(back.robot.mass_matrix(q), r.robot.mass_matrix(q))
    assert np.array_equal(back.robot.tip_position(q), r.robot.tip_position(q))


def test_header_records_versions_seed_and_date(saved):
    info = load_result(saved).metadata["result_file"]
    assert info["versions"]["pegasus"] == pegasus.__version__
    assert info["versions"]["numpy"] == np.__version__
    assert info["seed"] == 0
    assert info["created_utc"].endswith("+00:00")
    assert info["robot"]["kind"] == "pegasus"


def test_save_is_exactly_the_given_path_and_resaves(saved, tmp_path):
    """No '.npz' suffix is appended; a loaded result saves again to an identical result."""
    back = load_result(saved)
    path = tmp_path / "again.result"
    assert save_result(back, path) == path and path.is_file()
    assert not (tmp_path / "again.result.npz").exists()
    assert_results_identical(back, load_result(path))
    assert [p.name for p in tmp_path.iterdir()] == ["again.result"]  # no temp file left


def test_sensor_noise_seed_and_urdf_robot(tmp_path, slider_urdf):
    """A URDF robot is rebuilt from its path; a moved URDF is a clear ResultError."""
    urdf = tmp_path / "slider.urdf"
    shutil.copy(slider_urdf, urdf)
    robot = pegasus.RobotModel.from_urdf(urdf, "tip")
    res = pegasus.simulate(robot, q0=np.zeros(robot.n), duration=0.05, control_rate=200.0)
    path = tmp_path / "slider.npz"
    save_result(res, path)
    back = load_result(path)
    assert_results_identical(res, back)
    assert back.wall is None and back.metadata["result_file"]["seed"] is None
    urdf.unlink()
    with pytest.raises(ResultError, match="no longer exists") as err:
        load_result(path)
    assert str(path) in str(err.value)
    # the escape hatch: give the robot
    back = load_result(path, robot=pegasus.RobotModel.from_urdf(slider_urdf, "tip"))
    assert_results_identical(res, back)


def test_diverged_result_round_trips(tmp_path):
    """A partial trajectory (status 'diverged') is saved and reloaded as such."""
    robot = pegasus.load_pegasus()
    with pytest.raises(SimulationDiverged) as err:
        pegasus.simulate(
            robot,
            q0=[0.0, 1.2, 1.2],
            duration=1.0,
            controller=lambda m: np.full(3, 1e9),
            options=pegasus.IntegratorOptions(max_rhs_evaluations=20_000),
        )
    partial = err.value.result
    assert partial.status == "diverged"
    save_result(partial, tmp_path / "d.npz")
    back = load_result(tmp_path / "d.npz")
    assert back.status == "diverged"
    assert_results_identical(partial, back)


def _corruptions(good: bytes) -> dict[str, bytes]:
    mid = len(good) // 2
    flipped = bytearray(good)
    for i in range(200, len(good) - 200, 997):
        flipped[i] ^= 0xFF
    return {
        "empty": b"",
        "truncated": good[: len(good) // 3],
        "truncated_end": good[:-40],
        "bitflips": bytes(flipped),
        "garbage": b"PK\x03\x04" + b"\x00garbage" * 50,
        "text": b"hello, I am not a result\n",
        "middle_zeroed": good[:mid] + b"\x00" * 512 + good[mid + 512 :],
    }


def test_corrupted_files_raise_result_error(saved, tmp_path):
    good = saved.read_bytes()
    for name, data in _corruptions(good).items():
        path = tmp_path / f"{name}.npz"
        path.write_bytes(data)
        with pytest.raises(ResultError) as err:
            load_result(path)
        assert str(path) in str(err.value), name


def test_foreign_npz_and_npy_raise_result_error(tmp_path):
    plain = tmp_path / "plain.npz"
    np.savez(plain, a=np.arange(3))
    with pytest.raises(ResultError, match="not a pegasus result"):
        load_result(plain)
    npy = tmp_path / "x.npy"
    np.save(npy, np.arange(3))
    with pytest.raises(ResultError, match="not a pegasus result"):
        load_result(npy)
    with pytest.raises(ResultError, match="does not exist"):
        load_result(tmp_path / "missing.npz")
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, __pegasus_result__=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ResultError):
        load_result(pickled)


def test_tampered_header_and_arrays(saved, tmp_path):
    """A readable archive with a wrong header or a missing/reshaped array is a ResultError."""
    with np.load(saved, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    header = json.loads(str(arrays["__pegasus_result__"]))
    cases = {}
    cases["future_version"] = {"__pegasus_result__": {**header, "format_version": 99}}
    cases["wrong_format"] = {"__pegasus_result__": {**header, "format": "other"}}
    cases["no_rows"] = {"__pegasus_result__": {k: v for k, v in header.items() if k != "n_rows"}}
    cases["bad_robot"] = {"__pegasus_result__": {**header, "robot": {"kind": "submarine"}}}
    cases["bad_wall"] = {"__pegasus_result__": {**header, "wall": {"point": [0, 0]}}}
    cases["short_q"] = {"q": arrays["q"][:-1]}
    cases["no_gap"] = {"gap": None}
    cases["bad_kind"] = {"event_kind": np.array(["bounce"] * len(arrays["event_kind"]))}
    for name, change in cases.items():
        mutated = dict(arrays)
        for key, value in change.items():
            if value is None:
                del mutated[key]
            elif key == "__pegasus_result__":
                mutated[key] = np.array(json.dumps(value))
            else:
                mutated[key] = value
        path = tmp_path / f"{name}.npz"
        np.savez_compressed(path, **mutated)
        with pytest.raises(ResultError) as err:
            load_result(path)
        assert str(path) in str(err.value) and len(str(err.value)) > 20, name


def test_zip_members_corrupted_one_by_one(saved, tmp_path):
    """Rewriting each member with garbage gives a ResultError, never another exception."""
    with zipfile.ZipFile(saved) as zf:
        names = zf.namelist()
        members = {n: zf.read(n) for n in names}
    for victim in names:
        path = tmp_path / "m.npz"
        with zipfile.ZipFile(path, "w") as zf:
            for n, data in members.items():
                zf.writestr(n, data[: len(data) // 2] if n == victim else data)
        try:
            load_result(path)
        except ResultError as exc:
            assert str(exc)
        except Exception as exc:  # pragma: no cover - the failure being tested for
            pytest.fail(f"member {victim}: {type(exc).__name__}: {exc}")


def test_save_rejects_objects(paper_run, tmp_path):
    import copy

    r = copy.copy(paper_run.result)
    r.metadata = dict(r.metadata, callback=print)
    with pytest.raises(ResultError, match="callback"):
        save_result(r, tmp_path / "x.npz")
    r = copy.copy(paper_run.result)
    r.telemetry = {"x": np.array([object()])}
    with pytest.raises(ResultError, match="not numeric"):
        save_result(r, tmp_path / "x.npz")
    with pytest.raises(ResultError):
        save_result("not a result", tmp_path / "x.npz")  # type: ignore[arg-type]
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------------ CLI
def _cli(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pegasus.cli", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_cli_simulate_save_then_replay_json(tmp_path):
    """`simulate --save` then `replay --json` gives the same metrics, without re-simulating."""
    from pegasus.cli import main

    path = tmp_path / "run.npz"
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["simulate", "--duration", "0.3", "--save", str(path), "--json", str(a)]) == 0
    assert main(["replay", str(path), "--json", str(b)]) == 0
    ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
    assert ja == jb
    res = load_result(path)
    assert res.info["control_samples"] == 301


def test_cli_replay_errors_are_one_line(saved, tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(saved.read_bytes()[:500])
    for argv in (["replay", str(bad)], ["replay", str(tmp_path / "none.npz")], ["replay"]):
        proc = _cli(*argv)
        assert proc.returncode == 2, argv
        lines = stderr_lines(proc.stderr)
        assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr


def test_cli_replay_text_and_json(saved, capsys):
    from pegasus.cli import main

    assert main(["replay", str(saved), "--json", "-"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["contacts"] == 1 and m["scenario"] == "paper" and m["status"] == "ok"
    assert main(["replay", str(saved)]) == 0
    assert "status ok" in capsys.readouterr().out


def test_load_result_is_a_pegasus_error(tmp_path):
    (tmp_path / "x.npz").write_text("nope")
    with pytest.raises(PegasusError):
        load_result(tmp_path / "x.npz")
    with pytest.raises(ValueError):
        load_result(tmp_path / "x.npz")
