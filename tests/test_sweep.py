"""Rebound metrics, sweep specs, the results table, resume and executors."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

import pegasus
from pegasus.errors import ParameterError, PegasusError, ScenarioError
from pegasus.metrics import rebound_metrics
from pegasus.study.sweep import SpecError, SweepSpec, read_table, run_sweep

SHORT = 0.2  # s: a contact onset happens at 0.115 s in the paper scenario


def _spec(params: dict, **sweep) -> SweepSpec:
    return SweepSpec.from_dict({"sweep": {"duration_s": SHORT, **sweep}, "parameters": params})


# ------------------------------------------------------------------------------ metrics
def _bounce(slider_urdf, damping=0.0):
    robot = pegasus.RobotModel.from_urdf(slider_urdf, "tip")
    wall = pegasus.Wall.paper(x0=0.2, stiffness=1000.0, damping=damping)
    return pegasus.simulate(
        robot, q0=[0.0], v0=[1.0], duration=0.5, wall=wall, controller=None, control_rate=1000.0
    )


def test_slider_bounce_has_one_rebound_at_v0(slider_urdf):
    r = _bounce(slider_urdf)
    m = rebound_metrics(r, np.array([0.0]), 0.0, rho=1.0)
    assert m["rebounds"] == 1 and m["contacts"] == 1
    assert m["impact_velocity_m_s"] == pytest.approx(1.0, rel=1e-9)
    assert m["impact_kinetic_energy_J"] == pytest.approx(1.0, rel=1e-9)  # 1/2 2 kg (1 m/s)^2
    # a pure spring: peak force k v0 sqrt(m/k), nothing dissipated, no control torque
    assert m["peak_force_N"] == pytest.approx(1000.0 * np.sqrt(2.0 / 1000.0), rel=1e-3)
    assert m["energy_dissipated_J"] == pytest.approx(0.0, abs=1e-12)
    assert m["in_contact_at_end"] is False and m["permanent_contact_time_s"] is None
    assert m["torque_chatter_rms_N_m"] == [0.0]
    assert m["l2_gain"] is None  # no disturbance


def test_wall_damping_dissipation_matches_kinetic_energy_loss(slider_urdf):
    from pegasus.metrics import dissipated_energy

    r = _bounce(slider_urdf, damping=5.0)
    v_out = r.releases[0].normal_velocity
    assert dissipated_energy(r) == pytest.approx(1.0 - v_out**2, rel=1e-3)  # 1/2 m = 1 kg


@pytest.fixture(scope="module")
def paper_short():
    from pegasus.scenario import paper_scenario, run_scenario

    return run_scenario(paper_scenario(), duration=0.3)


def test_paper_run_metrics(paper_short):
    s, r = paper_short.setup, paper_short.result
    m = rebound_metrics(r, s.q_d, s.force_ref, setup=s)
    assert m["rebounds"] == 0 and m["in_contact_at_end"]
    assert m["permanent_contact_time_s"] == pytest.approx(m["first_impact_time_s"])
    assert m["gamma"] == pytest.approx(s.synthesis.gamma)
    assert len(m["torque_chatter_rms_N_m"]) == 3 and min(m["torque_chatter_rms_N_m"]) > 0
    # by hand: z = [u_inf; rho x2], w = w1 at the samples
    tel = r.telemetry
    x2 = r.q[r.is_sample] - s.q_d
    w1 = np.array([s.torque_disturbance(t) for t in tel["t"]])
    z2 = np.sum(tel["u_inf"] ** 2) + 100.0**2 * np.sum(x2**2)
    assert m["l2_gain"] == pytest.approx(np.sqrt(z2 / np.sum(w1**2)), rel=1e-9)
    assert m["l2_gain_contact"] < m["gamma"]  # after the impact transient: below gamma
    assert m["l2_gain_over_gamma"] == pytest.approx(m["l2_gain"] / m["gamma"])


# ------------------------------------------------------------------------------ specs
def test_grid_expansion_order_and_broadcast():
    spec = _spec(
        {
            "controller.beta": [0.5, 2.0],
            "wall.stiffness_N_m": {"low": 1e3, "high": 1e5, "log": True, "num": 3},
        }
    )
    pts = spec.expand()
    assert [p.params["wall.stiffness_N_m"] for p in pts[:3]] == pytest.approx([1e3, 1e4, 1e5])
    assert [p.params["controller.beta"] for p in pts] == [0.5] * 3 + [2.0] * 3
    assert [p.index for p in pts] == list(range(6)) and len({p.run_id for p in pts}) == 6
    # a scalar of a per-joint field broadcasts to every joint when built
    from pegasus.scenario import build

    setup = build(spec.scenario.replace(**pts[-1].params))
    assert setup.controller.gains.beta == (2.0, 2.0, 2.0)


def test_random_expansion_is_seeded():
    params = {
        "wall.stiffness_N_m": {"low": 1e3, "high": 5e4, "log": True},
        "controller.lambda": {"low": 5.0, "high": 80.0, "size": 3},
        "initial.v_deg_s": [[0, 0, 0], [0, 45, 0]],
    }
    a = _spec(params, kind="random", samples=5, seed=3).expand()
    b = _spec(params, kind="random", samples=5, seed=3).expand()
    c = _spec(params, kind="random", samples=5, seed=4).expand()
    assert [p.params for p in a] == [p.params for p in b]
    assert [p.run_id for p in a] == [p.run_id for p in b]
    assert [p.params for p in a] != [p.params for p in c]
    for p in a:
        assert 1e3 <= p.params["wall.stiffness_N_m"] <= 5e4
        assert len(p.params["controller.lambda"]) == 3


@pytest.mark.parametrize(
    ("params", "sweep", "match"),
    [
        ({"controller.betta": [1.0]}, {}, "unknown scenario field 'controller.betta'"),
        ({"wal.stiffness_N_m": [1.0]}, {}, "valid sections"),
        ({"controller.beta": []}, {}, "empty list"),
        ({"controller.beta": {"low": 2.0, "high": 1.0, "num": 2}}, {}, "low .* must be < high"),
        ({"controller.beta": {"low": 1.0, "high": 1.0, "num": 2}}, {}, "empty range"),
        ({"controller.beta": {"low": 0.0, "high": 1.0}}, {}, "needs num"),
        ({"controller.beta": {"low": 0.0, "high": 1.0, "log": True}}, {"kind": "random",
         "samples": 2}, "log = true needs low > 0"),
        ({"controller.beta": [1.0]}, {"kind": "random"}, "needs samples"),
        ({"controller.beta": [1.0]}, {"kind": "latin"}, "choose grid or random"),
        ({"wall.stiffness_N_m": [-5.0]}, {}, "not a valid scenario.*stiffness"),
        ({"controller.beta": [1.0]}, {"workers": 2}, "unknown key"),
    ],
)
def test_validation_errors(params, sweep, match):
    with pytest.raises(SpecError, match=match) as info:
        _spec(params, **sweep)
    assert isinstance(info.value, ScenarioError | PegasusError)


@pytest.mark.parametrize("workers", [0, -1])
def test_bad_worker_count(tmp_path, workers):
    spec = _spec({"controller.beta": [1.0]})
    with pytest.raises(ParameterError, match="worker count must be an integer >= 1"):
        run_sweep(spec, tmp_path / "r.csv", workers=workers)
    assert not (tmp_path / "r.csv").exists()  # nothing ran


# ------------------------------------------------------------------------------ runs
def test_failing_run_is_an_error_row(tmp_path):
    spec = _spec({"reference.force_N": [25.0, 1e4]}, duration_s=0.05)
    res = run_sweep(spec, tmp_path / "r.csv", workers=1, progress=False)
    rows = read_table(res.path)
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert rows[1]["error"].startswith("ForceUnreachable:") and rows[0]["error"] is None
    assert rows[0]["peak_force_N"] is not None and rows[1]["peak_force_N"] is None
    assert res.failed == 1


@pytest.mark.slow
def test_resume_reruns_only_missing_rows_and_table_is_reproducible(tmp_path, monkeypatch):
    spec = _spec({"controller.beta": [0.5, 1.0, 2.0]})
    out = tmp_path / "r.csv"
    res = run_sweep(spec, out, workers=1, progress=False)
    assert res.ran == 3 and res.failed == 0
    full = out.read_bytes()
    lines = full.decode().splitlines(keepends=True)
    out.write_text("".join(lines[:2] + lines[3:]))  # delete run 1
    with pytest.raises(SpecError, match="--resume"):
        run_sweep(spec, out, workers=1)
    from pegasus.study.sweep import runner

    ran = []
    real = runner.run_point
    monkeypatch.setattr(runner, "run_point", lambda t: ran.append(t["index"]) or real(t))
    res = run_sweep(spec, out, workers=1, resume=True, progress=False)
    assert ran == [1] and res.skipped == 2 and res.ran == 1
    assert out.read_bytes() == full  # same spec, same table, byte for byte
    other = _spec({"controller.beta": [3.0]})
    with pytest.raises(SpecError, match="another spec"):
        run_sweep(other, out, workers=1, resume=True)


@pytest.mark.slow
def test_process_pool_matches_in_process(tmp_path):
    spec = _spec({"controller.beta": [0.5, 2.0]}, duration_s=0.15)
    a = run_sweep(spec, tmp_path / "pool.csv", workers=2, progress=True)
    b = run_sweep(spec, tmp_path / "inline.csv", workers=1, progress=False)
    assert a.path.read_bytes() == b.path.read_bytes()


@pytest.mark.slow
def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    spec = _spec({"controller.beta": [0.5, 2.0]}, duration_s=0.15)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        res = run_sweep(spec, tmp_path / "dask.csv", scheduler=cluster.scheduler_address)
    ref = run_sweep(spec, tmp_path / "inline.csv", workers=1, progress=False)
    assert res.ran == 2 and res.path.read_bytes() == ref.path.read_bytes()


# ------------------------------------------------------------------------------ CLI
import pegasus.cli  # noqa: E402

_BUILD_PARSER = pegasus.cli.build_parser


def _parser() -> argparse.ArgumentParser:
    from pegasus.study.cli import add_commands

    parser = _BUILD_PARSER()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    if "sweep" not in sub.choices:
        add_commands(sub)
    return parser


def _main(argv, monkeypatch) -> int:
    monkeypatch.setattr(pegasus.cli, "build_parser", _parser)
    return pegasus.cli.main(argv)


def test_cli_sweep_and_heatmap(tmp_path, monkeypatch, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(
        '[sweep]\nduration_s = 0.05\n[parameters]\n"controller.beta" = [0.5, 1.0]\n'
        '"reference.force_N" = [20.0, 25.0]\n'
    )
    out = tmp_path / "r.csv"
    assert _main(["sweep", str(spec), "--out", str(out), "--workers", "0"], monkeypatch) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "worker count" in err
    assert _main(["sweep", str(spec), "--out", str(out), "--workers", "1",
                  "--no-progress"], monkeypatch) == 0
    assert "4 runs (0 resumed, 4 run, 0 failed)" in capsys.readouterr().out
    assert _main(["sweep", str(spec), "--out", str(out)], monkeypatch) == 2
    assert "--resume" in capsys.readouterr().err
    png = tmp_path / "h.png"
    args = ["heatmap", str(out), "--x", "controller.beta", "--y", "reference.force_N",
            "--metric", "peak_force_N", "--out", str(png)]
    assert _main(args, monkeypatch) == 0 and png.stat().st_size > 1000
    assert _main(args[:4] + ["--y", "nope", "--out", str(png)], monkeypatch) == 2
    assert "no column 'nope'" in capsys.readouterr().err


def test_every_shipped_spec_validates():
    """The study specs the docs quote (pegasus/study/specs) load, expand and build."""
    from pathlib import Path

    from pegasus.scenario import build
    from pegasus.study.tune import load_tune_spec

    specs = sorted((Path(pegasus.__file__).parent / "study" / "specs").glob("*.toml"))
    assert len(specs) >= 8
    for path in specs:
        if path.name.startswith("tune-"):
            assert load_tune_spec(path).budget >= 1
            continue
        spec = SweepSpec.from_toml(path)
        pts = spec.expand()
        assert pts, path
        build(spec.scenario.replace(**pts[-1].params))


def _worker_run_info(_: int) -> tuple[str, str]:
    from pegasus.scenario import paper_scenario, run_scenario

    info = run_scenario(paper_scenario(), duration=0.05).result.info
    return info["method"], info.get("controller", "")


def test_local_workers_fork_from_the_warmed_server():
    """Local workers start from the fork server preloaded with pegasus.study._warm_worker
    (spawn only where there is no fork server), and run the compiled path there."""
    import multiprocessing

    from pegasus.integration.kernels import numba_available
    from pegasus.study.sweep import make_executor

    handle = make_executor(2)
    try:
        ex = handle.executor
        if "forkserver" in multiprocessing.get_all_start_methods():
            assert ex._mp_context.get_start_method() == "forkserver"
        method, controller = ex.submit(_worker_run_info, 0).result(timeout=120)
    finally:
        handle.close()
    if numba_available():
        assert (method, controller) == ("compiled", "compiled")
