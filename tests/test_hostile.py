"""Hostile and careless input: one test (or a few) per numbered item of the security review.

Each test states what an attacker or a careless user does and what pegasus must do instead
(see docs/reliability.md, "Threat model"). Item numbers refer to that review.
"""

from __future__ import annotations

import os
import stat
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import stderr_lines

from pegasus import _safe_io
from pegasus.errors import CacheWarning
from pegasus.integration import codegen
from pegasus.integration.kernel_params import _kernel_params
from pegasus.integration.plant import _Plant


# ----------------------------------------------------------------------------- 1: code cache
@pytest.fixture
def chain_p(pegasus_robot):
    """The Pegasus arm's packed chain (no wall): its generated source and cache key."""
    plant = _Plant(pegasus_robot, None, None, None, None)
    P = _kernel_params(plant)
    src = codegen.chain_source(P)
    key = codegen.hashlib.sha256((codegen._SOURCE_VERSION + src).encode()).hexdigest()[:20]
    return P, src, key


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty process-level function table and PEGASUS_CACHE_DIR in a private tmp dir."""
    root = tmp_path / "cache"
    monkeypatch.setenv("PEGASUS_CACHE_DIR", str(root))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(codegen, "_FUNCTIONS", {})
    return root


def _works(fn, P) -> None:
    """The compiled chain computes a finite tip position (kinematics mode)."""
    import ctypes

    n = P[0].shape[0] if hasattr(P[0], "shape") else len(P[0])
    q, v, tau, a = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    mf, mode, info = np.zeros(11), np.zeros(1), np.zeros(5)

    def ptr(x):
        return x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    fn.ctypes(ptr(q), ptr(v), ptr(tau), ptr(mf), ptr(mode), ptr(a), ptr(info))
    assert np.all(np.isfinite(info[2:5])) and np.linalg.norm(info[2:5]) > 0.1


def test_cache_is_created_private(fresh_cache, chain_p):
    """1: a new cache folder (root, chains, numba's folder) is mode 0700."""
    P, src, key = chain_p
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        fn = codegen.chain_dynamics(P)
    _works(fn, P)
    for d in (fresh_cache, fresh_cache / "chains", fresh_cache / "chains" / "__pycache__"):
        assert stat.S_IMODE(d.stat().st_mode) == 0o700, d
    assert (fresh_cache / "chains" / f"chain_{key}.py").read_text() == src


@pytest.mark.parametrize("mode", [0o777, 0o770, 0o702])
def test_group_or_world_writable_cache_is_refused(fresh_cache, chain_p, mode):
    """1: a cache folder others can write is not used: a warning, the run goes on, nothing
    is written or imported from it, and there is no fallback folder in $TMPDIR."""
    P, src, key = chain_p
    chains = fresh_cache / "chains"
    chains.mkdir(parents=True, mode=0o700)
    planted = chains / f"chain_{key}.py"
    planted.write_text("raise SystemExit('planted code ran')\n")
    os.chmod(chains, mode)
    with pytest.warns(CacheWarning, match="writable by group or others"):
        fn = codegen.chain_dynamics(P)
    _works(fn, P)
    assert planted.read_text().startswith("raise SystemExit")  # left alone, never imported
    assert not (chains / "__pycache__").exists()


def test_foreign_owned_cache_is_refused(fresh_cache, chain_p, monkeypatch):
    """1: a cache folder owned by another user is refused (ownership seen as another uid)."""
    P, _, _ = chain_p
    fresh_cache.mkdir(mode=0o700)
    monkeypatch.setattr(_safe_io, "_uid", lambda: 4242)  # we are now someone else
    with pytest.warns(CacheWarning, match="owned by uid"):
        fn = codegen.chain_dynamics(P)
    _works(fn, P)


def test_unwritable_cache_has_no_guessable_fallback(tmp_path, monkeypatch, chain_p):
    """1: a cache path that cannot be created (a file in the way) gives a warning and no
    ``$TMPDIR/pegasus-<uid>`` folder (another user could create that one first)."""
    P, _, _ = chain_p
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("PEGASUS_CACHE_DIR", str(blocker / "cache"))
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(codegen, "_FUNCTIONS", {})
    with pytest.warns(CacheWarning, match="cannot be created"):
        fn = codegen.chain_dynamics(P)
    _works(fn, P)
    assert list((tmp_path / "tmp").iterdir()) == []


def test_planted_source_is_not_imported_and_is_rebuilt(fresh_cache, chain_p, tmp_path):
    """1: a chain file of the right name but another text (planted or corrupted) never runs;
    it is replaced by the generated text, with a warning that says so."""
    P, src, key = chain_p
    marker = tmp_path / "pwned"
    codegen.chain_dynamics(P)  # a good cache entry first
    codegen._FUNCTIONS.clear()
    path = fresh_cache / "chains" / f"chain_{key}.py"
    path.write_text(f"open({str(marker)!r}, 'w').write('x')\n" + src)
    with pytest.warns(CacheWarning, match="corrupted.*rebuilt"):
        fn = codegen.chain_dynamics(P)
    _works(fn, P)
    assert not marker.exists()
    assert path.read_text() == src


def test_corrupted_numba_index_is_rebuilt(fresh_cache, chain_p):
    """1: numba's pickled index or data file, corrupted, is removed and recompiled."""
    P, _, key = chain_p
    codegen.chain_dynamics(P)
    nd = fresh_cache / "chains" / "__pycache__"
    files = sorted(nd.glob(f"chain_{key}*"))
    assert any(f.suffix == ".nbi" for f in files) and any(f.suffix == ".nbc" for f in files)
    for f in files:
        data = f.read_bytes()
        f.write_bytes(data[:12] + b"\x00garbage" * 8)
    codegen._FUNCTIONS.clear()
    with pytest.warns(CacheWarning, match="could not be loaded.*rebuilt"):
        fn = codegen.chain_dynamics(P)
    _works(fn, P)


def test_foreign_numba_file_is_refused(fresh_cache, chain_p):
    """1: a numba index file of this chain that others can write is not unpickled."""
    P, _, key = chain_p
    codegen.chain_dynamics(P)
    nbi = next((fresh_cache / "chains" / "__pycache__").glob(f"chain_{key}*.nbi"))
    os.chmod(nbi, 0o666)
    codegen._FUNCTIONS.clear()
    with pytest.warns(CacheWarning, match=r"\.nbi is writable by group or others"):
        fn = codegen.chain_dynamics(P)
    _works(fn, P)


def test_world_writable_parent_is_refused(tmp_path, monkeypatch, chain_p):
    """1: a private cache folder inside a non-sticky world-writable folder can be swapped
    by anyone: refused. A sticky one (like /tmp) is fine."""
    P, _, _ = chain_p
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)
    monkeypatch.setenv("PEGASUS_CACHE_DIR", str(shared / "mine"))
    monkeypatch.setattr(codegen, "_FUNCTIONS", {})
    with pytest.warns(CacheWarning, match="its parent"):
        codegen.chain_dynamics(P)
    os.chmod(shared, 0o1777)
    assert _safe_io.private_dir(shared / "mine") is None


# ----------------------------------------------------------------------------- result files
@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A short saved paper run (0.05 s) and its path."""
    from pegasus.results import save_result
    from pegasus.scenario import paper_scenario, run_scenario

    run = run_scenario(paper_scenario(), duration=0.05)
    path = tmp_path_factory.mktemp("res") / "run.npz"
    save_result(run.result, path)
    return run, path


def _npy_header(shape, dtype="<f8") -> bytes:
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": dtype, "fortran_order": False, "shape": shape})
    return buf.getvalue()


def _rewrite(src, dst, *, header=None, replace=None, extra=None):
    """Copy a result archive, changing its JSON header, replacing or adding members.

    ``replace``/``extra``: name -> (npy header bytes, number of zero bytes) streamed in
    (compressed ~1000:1, so a member of hundreds of MB costs a fraction of a second).
    """
    import json
    import zipfile

    replace = dict(replace or {})
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            name = info.filename[:-4]
            if name in replace:
                continue
            data = zin.read(info)
            if name == "__pegasus_result__" and header is not None:
                h = json.loads(str(np.load(zin.open(info))))
                header(h)
                import io

                buf = io.BytesIO()
                np.save(buf, np.array(json.dumps(h)))
                data = buf.getvalue()
            zout.writestr(info.filename, data)
        for name, (hdr, zeros) in {**replace, **(extra or {})}.items():
            with zout.open(name + ".npy", "w", force_zip64=True) as fh:
                fh.write(hdr)
                chunk = bytes(2**20)
                for _ in range(zeros // 2**20):
                    fh.write(chunk)
                fh.write(bytes(zeros % 2**20))


def _peak_mb(fn) -> float:
    import tracemalloc

    tracemalloc.start()
    try:
        fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak / 2**20


def test_extra_member_of_zeros_is_refused_without_decompressing(saved, tmp_path):
    """2: a result with an undeclared 400 MB member of zeros (a 0.4 MB file) is refused, and
    loading it allocates almost nothing (no member is decompressed)."""
    from pegasus.errors import ResultError
    from pegasus.results import load_result

    bomb = tmp_path / "bomb.npz"
    _rewrite(saved[1], bomb, extra={"zeros": (_npy_header((50 * 2**20,)), 400 * 2**20)})
    assert bomb.stat().st_size < 5 * 2**20

    def load():
        with pytest.raises(ResultError, match="does not declare"):
            load_result(bomb)

    assert _peak_mb(load) < 20


def test_declared_size_beyond_the_header_is_refused(saved, tmp_path):
    """2: a known member larger than the header's shapes says is refused before reading,
    and so is a header that claims more data than a file of that size can hold."""
    from pegasus.errors import ResultError
    from pegasus.results import load_result

    n = saved[0].result.t.shape[0]
    big = tmp_path / "big.npz"
    _rewrite(saved[1], big, replace={"t": (_npy_header((n + 10**6,)), 8 * (n + 10**6))})
    with pytest.raises(ResultError, match="shape"):
        load_result(big)
    rows = 20 * 2**20  # 160 MB of t declared in a file of well under 1 MB
    lie = tmp_path / "lie.npz"
    _rewrite(saved[1], lie, header=lambda h: h.update(n_rows=rows),
             replace={"t": (_npy_header((rows,)), 8 * rows)})

    def load():
        with pytest.raises(ResultError, match="decompression bomb"):
            load_result(lie)

    assert _peak_mb(load) < 20


def test_round_trip_still_bit_exact(saved, tmp_path):
    """2: the new reader gives back every array bit for bit."""
    from pegasus.results import load_result

    r = saved[0].result
    back = load_result(saved[1])
    for name in ("t", "q", "v", "tau", "contact_force", "gap", "tip_position", "is_sample"):
        assert np.array_equal(getattr(back, name), getattr(r, name))


# ----------------------------------------------------------------------------- 3: bounds
def test_long_run_is_refused_with_a_memory_estimate(pegasus_robot):
    """3: --duration 1e6 would record 1e9 samples (hundreds of GB): refused, naming GB."""
    from pegasus import simulate
    from pegasus.errors import ParameterError

    with pytest.raises(ParameterError, match=r"GB"):
        simulate(pegasus_robot, q0=[0.3, 0.7, 0.7], duration=1e6, control_rate=1000.0)


@pytest.mark.parametrize("sweep, params", [
    ({"kind": "random", "samples": 10**400}, {"controller.beta": {"low": 0.5, "high": 2.0}}),
    ({}, {"controller.beta": {"low": 0.5, "high": 2.0, "num": 10**12}}),
    ({}, {"controller.beta": {"low": 0.5, "high": 2.0, "num": 2000},
          "wall.stiffness_N_m": {"low": 1e3, "high": 2e3, "num": 1000}}),
])
def test_huge_sweeps_are_refused_at_once(sweep, params):
    """3: 10^400 samples, num = 10^12, a 2-million-point grid: refused in well under a
    second (nothing is built), with the memory estimate."""
    import time

    from pegasus.errors import ParameterError
    from pegasus.study.sweep import SweepSpec

    t = time.perf_counter()
    with pytest.raises(ParameterError, match="memory"):
        SweepSpec.from_dict({"sweep": sweep, "parameters": params})
    assert time.perf_counter() - t < 2.0


def test_large_sweep_is_checked_per_axis_and_built_lazily():
    """3: a 250,000-point grid loads fast (each axis value checked, not every point), and
    its points come lazily."""
    import itertools
    import time

    from pegasus.study.sweep import SweepSpec

    t = time.perf_counter()
    spec = SweepSpec.from_dict({"parameters": {
        "controller.beta": {"low": 0.5, "high": 2.0, "num": 500},
        "wall.stiffness_N_m": {"low": 1e3, "high": 2e3, "num": 500}}})
    first = list(itertools.islice(spec.iter_points(), 3))
    assert time.perf_counter() - t < 5.0
    assert spec.count() == 250_000 and [p.index for p in first] == [0, 1, 2]


def test_worker_count_is_capped_unless_oversubscribed():
    """3: --workers 1000 is refused (a multiple of the cores), unless --oversubscribe."""
    from pegasus.errors import ParameterError
    from pegasus.study.sweep import WORKERS_PER_CORE, check_workers

    cap = WORKERS_PER_CORE * (os.cpu_count() or 1)
    check_workers(cap)
    with pytest.raises(ParameterError, match="--oversubscribe"):
        check_workers(1000)
    check_workers(1000, oversubscribe=True)


def test_tune_caps_its_workers_too(capsys):
    """3: ``pegasus tune --workers 1000`` is one line and exit 2, naming --oversubscribe."""
    from pegasus.cli import main

    spec = Path(__file__).parent.parent / "pegasus" / "study" / "specs" / "tune-fast-approach.toml"
    assert main(["tune", str(spec), "--workers", "1000"]) == 2
    err = stderr_lines(capsys.readouterr().err)
    assert len(err) == 1 and "--oversubscribe" in err[0]


def test_heatmap_bins_a_continuous_axis():
    """3: 6000 random rows give a 12 x 12 grid whose cell means are the means of the rows
    in each bin (checked against numpy's histogram2d)."""
    from pegasus.study.cli import MAX_CELLS, heatmap_grid

    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, 1, 6000), rng.uniform(10, 20, 6000)
    m = x + y
    rows = [{"x": float(a), "y": float(b), "m": float(c)} for a, b, c in zip(x, y, m, strict=True)]
    grid, xs, ys = heatmap_grid(rows, "x", "y", "m")
    assert len(xs) == len(ys) == MAX_CELLS
    ex = np.linspace(x.min(), x.max(), MAX_CELLS + 1)
    ey = np.linspace(y.min(), y.max(), MAX_CELLS + 1)
    s, _, _ = np.histogram2d(y, x, bins=[ey, ex], weights=m)
    c, _, _ = np.histogram2d(y, x, bins=[ey, ex])
    np.testing.assert_allclose(np.array(grid), s / c, rtol=1e-12)


def test_heatmap_bins_a_log_spaced_axis_in_decades():
    """3: a log-uniform axis over 1e2..1e5 gets log-spaced bins (centres at geometric
    means), so each bin holds about the same number of rows."""
    from pegasus.study.cli import MAX_CELLS, _axis

    rng = np.random.default_rng(4)
    k = np.exp(rng.uniform(np.log(1e2), np.log(1e5), 3000))
    labels, key = _axis([{"k": float(v)} for v in k], "k")
    ratios = np.array(labels[1:]) / np.array(labels[:-1])
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-9)  # equal ratios: log bins
    counts = np.bincount([labels.index(key(v)) for v in k], minlength=MAX_CELLS)
    assert counts.min() > 0.5 * len(k) / MAX_CELLS


# ----------------------------------------------------------------------------- 4-8: sweeps
def _spec(params: dict, **sweep):
    from pegasus.study.sweep import SweepSpec

    return SweepSpec.from_dict({"sweep": {"duration_s": 0.05, **sweep}, "parameters": params})


@pytest.fixture(scope="module")
def fresh_table(tmp_path_factory):
    """A 3-run sweep table written in one go (the reference for resumes)."""
    from pegasus.study.sweep import run_sweep

    out = tmp_path_factory.mktemp("sweep") / "fresh.csv"
    run_sweep(_spec({"controller.beta": [0.5, 1.0, 2.0]}), out, workers=1, progress=False)
    return out.read_bytes()


@pytest.mark.parametrize("cut", ["metrics", "run_id", "checksum"])
def test_torn_last_row_is_rerun(tmp_path, fresh_table, cut):
    """4: the last row cut inside its metrics, inside its run id, or inside its checksum
    cell is detected and re-run; the resumed table equals the fresh one."""
    from pegasus.study.sweep import run_sweep

    lines = fresh_table.decode().splitlines(keepends=True)
    last = lines[-1]
    col = last.index(last.split(",")[1]) + 5  # 5 characters into the run id
    at = {"metrics": len(last) // 2, "run_id": col, "checksum": len(last) - 4}[cut]
    out = tmp_path / "r.csv"
    out.write_text("".join(lines[:-1]) + last[:at])
    res = run_sweep(_spec({"controller.beta": [0.5, 1.0, 2.0]}), out, workers=1,
                    resume=True, progress=False)
    assert res.ran == 1 and res.skipped == 2 and res.torn == 1
    assert out.read_bytes() == fresh_table


def test_altered_cell_is_rerun(tmp_path, fresh_table):
    """4: a row whose metric was edited (a bit flip, a hand edit) fails its checksum."""
    from pegasus.study.sweep import run_sweep

    text = fresh_table.decode()
    lines = text.splitlines(keepends=True)
    cells = lines[2].split(",")
    cells[-3] = "999" if cells[-3] != "999" else "998"
    out = tmp_path / "r.csv"
    out.write_text("".join(lines[:2]) + ",".join(cells) + "".join(lines[3:]))
    res = run_sweep(_spec({"controller.beta": [0.5, 1.0, 2.0]}), out, workers=1,
                    resume=True, progress=False)
    assert res.torn == 1 and out.read_bytes() == fresh_table


def test_run_id_covers_urdf_contents_and_version(tmp_path, monkeypatch):
    """5: changing a link mass in the URDF, or the pegasus version, changes every run id
    (so --resume re-runs instead of keeping stale rows); an unchanged input keeps them."""
    import pegasus
    from pegasus.dynamics import pegasus_urdf_path
    from pegasus.scenario import paper_scenario
    from pegasus.study.sweep import SweepSpec

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(open(pegasus_urdf_path()).read())
    base = paper_scenario().replace(**{"robot.model": "urdf", "robot.urdf": str(urdf),
                                       "robot.tip_frame": "spring_tip"})

    def ids():
        return [p.run_id for p in SweepSpec(base, _spec({"controller.beta": [1.0, 2.0]})
                                           .parameters).expand()]

    a = ids()
    assert ids() == a
    text = urdf.read_text()
    i = text.index('<mass value="') + len('<mass value="')
    urdf.write_text(text[:i] + "9" + text[i:])  # a heavier first link
    b = ids()
    assert set(a).isdisjoint(b)
    monkeypatch.setattr(pegasus, "__version__", pegasus.__version__ + ".post1")
    assert set(ids()).isdisjoint(a + b)


def test_resume_with_an_extended_grid_equals_a_fresh_run(tmp_path):
    """6: resuming with a value added in the middle of a grid renumbers the old rows from
    the points: the table is byte-identical to a fresh run of the extended spec."""
    from pegasus.study.sweep import read_table, run_sweep

    out, ref = tmp_path / "r.csv", tmp_path / "fresh.csv"
    run_sweep(_spec({"controller.beta": [0.5, 2.0]}), out, workers=1, progress=False)
    ext = _spec({"controller.beta": [0.5, 1.0, 2.0]})
    res = run_sweep(ext, out, workers=1, resume=True, progress=False)
    assert res.ran == 1 and res.skipped == 2
    run_sweep(ext, ref, workers=1, progress=False)
    assert [r["run"] for r in read_table(out)] == [0, 1, 2]
    assert out.read_bytes() == ref.read_bytes()


def test_concurrent_sweep_on_one_output_fails(tmp_path):
    """7: while one sweep holds the output, a second (even --overwrite) fails at once with
    a one-line OSError and writes nothing."""
    from pegasus import _safe_io
    from pegasus.study.sweep import run_sweep

    out = tmp_path / "r.csv"
    with _safe_io.exclusive_lock(out):
        with pytest.raises(_safe_io.LockedError, match="another process"):
            run_sweep(_spec({"controller.beta": [1.0]}), out, workers=1, overwrite=True)
    assert not out.exists()


def test_failed_scheduler_leaves_no_file(tmp_path, monkeypatch):
    """7: an executor that cannot be made (a scheduler that does not answer) leaves no
    header-only table behind, so the next run is not blocked."""
    import pegasus.study.sweep as sw
    from pegasus.errors import ParameterError

    def refuse(*a, **k):
        raise ParameterError("cannot connect to the dask scheduler 'tcp://nowhere:1'")

    monkeypatch.setattr(sw, "make_executor", refuse)
    out = tmp_path / "r.csv"
    with pytest.raises(ParameterError):
        sw.run_sweep(_spec({"controller.beta": [1.0]}), out, scheduler="tcp://nowhere:1")
    assert not out.exists()


def test_unexpected_exception_is_one_error_row_with_a_logged_traceback(tmp_path, monkeypatch):
    """8: a bug in one run (an untyped exception) becomes that run's error row, its
    traceback goes to <out>.errors.log, and the other runs go on."""
    import pegasus.study.sweep as sw
    from pegasus.study.sweep import runner

    real = runner.evaluate

    def flaky(scenario, **kw):
        if scenario.controller.beta[0] == 1.0:
            raise ZeroDivisionError("planted bug")
        return real(scenario, **kw)

    monkeypatch.setattr(runner, "evaluate", flaky)
    out = tmp_path / "r.csv"
    res = sw.run_sweep(_spec({"controller.beta": [0.5, 1.0, 2.0]}), out, workers=1,
                       progress=False)
    rows = sw.read_table(out)
    assert [r["status"] for r in rows] == ["ok", "error", "ok"]
    assert "internal error ZeroDivisionError: planted bug" in rows[1]["error"]
    log = (tmp_path / "r.csv.errors.log").read_text()
    assert res.error_log is not None and "Traceback" in log and "planted bug" in log


@pytest.mark.parametrize("change, match", [
    ({"reference.posture_weight": -1.0}, "posture_weight"),
    ({"reference.contact_point_m": [0.45, 0.1]}, "contact_point_m"),
    ({"robot.locked_joints": ["waist", "waist"]}, "more than once"),
])
def test_inputs_that_raised_untyped_errors_are_scenario_errors(change, match):
    """8: a negative posture weight (math domain error), a 2-entry contact point and a
    joint locked twice (bare ValueErrors) are `ScenarioError`s naming the key."""
    from pegasus.errors import ScenarioError
    from pegasus.scenario import paper_scenario

    with pytest.raises(ScenarioError, match=match):
        paper_scenario().replace(**change)


def test_desired_configuration_checks_its_arguments(pegasus_robot):
    """8: the API below the scenario refuses the same inputs with typed errors."""
    from pegasus import Wall
    from pegasus.control.reference import desired_configuration
    from pegasus.errors import ParameterError, ShapeError

    wall = Wall.paper(0.45, 1000.0)
    q = [0.39, 0.79, 0.79]
    with pytest.raises(ParameterError, match="posture_weight"):
        desired_configuration(pegasus_robot, wall, 25.0, q_init=q, posture_weight=-1.0)
    with pytest.raises(ShapeError, match="contact_point"):
        desired_configuration(pegasus_robot, wall, 25.0, q_init=q, contact_point=[0.45, 0.1])


# ----------------------------------------------------------------------------- 9: TOML
def test_control_characters_in_the_name_survive_save_and_replay(tmp_path, capsys):
    """9: a name with a newline, quotes and an ANSI escape round-trips through the saved
    TOML; replay recomputes the same final force as the run (not default windows), and
    prints the name escaped, never the raw escape."""
    import json

    from pegasus.cli import main
    from pegasus.results import load_result, save_result
    from pegasus.scenario import Scenario, paper_scenario, run_scenario

    name = 'evil\nname "x" \x1b[31mred\x07'
    sc = paper_scenario().replace(name=name, **{"simulation.metrics_window_s": 0.05})
    run = run_scenario(sc, duration=0.3)
    path = tmp_path / "r.npz"
    save_result(run.result, path)
    back = load_result(path)
    assert Scenario.from_toml_text(back.metadata["scenario_toml"]) == sc
    assert main(["replay", str(path), "--json", "-"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["final_force_N"] == run.metrics["final_force_N"]
    assert main(["replay", str(path)]) == 0
    text = capsys.readouterr().out
    assert "\x1b" not in text and "\\x1b[31m" in text


def test_sweep_whose_every_run_failed_exits_non_zero(tmp_path, capsys):
    """9: every run failing (here: a force no posture reaches) is exit 2 with one line."""
    from pegasus.cli import main

    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nduration_s = 0.05\n[parameters]\n'
                    '"reference.force_N" = [1e4, 2e4]\n')
    status = main(["sweep", str(spec), "--out", str(tmp_path / "r.csv"), "--workers", "1",
                   "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2 and "every run of the sweep failed" in err
    assert len(stderr_lines(err)) == 1


# ----------------------------------------------------------------------------- 10: threads
def test_threads_sharing_a_robot_get_their_own_answers(pegasus_robot):
    """10: four threads calling tip_position on one RobotModel with different postures get
    exactly the single-threaded answers (each thread has its own Pinocchio data).

    With one shared data and a 1 us switch interval, 0.4-0.7 % of these 20,000 calls
    returned another thread's answer (measured: 21, 17, 20 and 27 per thread).
    """
    import sys
    import threading

    threads = 4
    rng = np.random.default_rng(10)
    qs = [rng.uniform(-1, 1, (500, 3)) for _ in range(threads)]
    want = [[pegasus_robot.tip_position(q) for q in qq] for qq in qs]
    bad = [0] * threads
    barrier = threading.Barrier(threads)

    def work(i):
        barrier.wait()
        for _ in range(10):
            for q, p in zip(qs[i], want[i], strict=True):
                if not np.array_equal(pegasus_robot.tip_position(q), p):
                    bad[i] += 1

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as possible
    try:
        ts = [threading.Thread(target=work, args=(i,)) for i in range(threads)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
    finally:
        sys.setswitchinterval(old)
    assert bad == [0] * threads


def test_robot_model_still_pickles(pegasus_robot):
    """10: the per-thread data is not state: a RobotModel pickles and works after."""
    import pickle

    r = pickle.loads(pickle.dumps(pegasus_robot))
    q = np.array([0.1, 0.2, 0.3])
    assert np.array_equal(r.tip_position(q), pegasus_robot.tip_position(q))


# ----------------------------------------------------------------------------- 11: diverged
def test_diverged_run_keeps_scenario_q_d_controller_and_seed(tmp_path):
    """11: a run that diverges (lambda = 1e6) is saved with its scenario, q_d, controller
    and noise seed, so the file says what produced it."""
    from pegasus.errors import SimulationDiverged
    from pegasus.results import load_result, save_result
    from pegasus.scenario import paper_scenario, run_scenario

    sc = paper_scenario().replace(**{"controller.lambda": [1e6, 1e6, 1e6],
                                     "disturbances.w0_std_rad": 1e-5,
                                     "disturbances.w0_seed": 11})
    with pytest.raises(SimulationDiverged) as info:
        run_scenario(sc, duration=0.2)
    res = info.value.result
    save_result(res, tmp_path / "d.npz")
    back = load_result(tmp_path / "d.npz")
    assert back.status == "diverged"
    md = back.metadata
    assert md["scenario_toml"] == sc.to_toml() and md["controller"] == "smc-hinf"
    assert md["q_d"].shape == (3,) and np.all(np.isfinite(md["q_d"]))
    assert md["result_file"]["seed"] == 11


# ----------------------------------------------------------------------------- 12: inputs
def _deep(x, depth):
    for _ in range(depth):
        x = [x]
    return x


@pytest.mark.parametrize("kw, match", [
    ({"q0": [0.0, -2.0, 0.0]}, "outside its limits"),
    ({"t0": float("nan")}, "t0"),
    ({"duration": True}, "duration"),
    ({"q0": np.array([0.3, 0.7, 0.7]) + 1e-3j}, "real numbers"),
    ({"q0": ["0.3", "0.7", "0.7"]}, "real numbers"),
    ({"q0": _deep([0.3, 0.7, 0.7], 5000)}, "real numbers"),
])
def test_simulate_refuses_silently_accepted_inputs(pegasus_robot, kw, match):
    """12: q0 outside the joint limits, t0 = nan, duration=True, complex or string arrays
    are typed errors (they used to be accepted, cast or ignored)."""
    from pegasus import simulate
    from pegasus.errors import PegasusError

    args = {"q0": [0.3, 0.7, 0.7], "duration": 0.01, "control_rate": 1000.0} | kw
    with pytest.raises(PegasusError, match=match):
        simulate(pegasus_robot, **args)


@pytest.mark.parametrize("kw", [{"max_rhs_evaluations": -5}, {"max_wall_time": float("nan")},
                                {"max_wall_time": -1.0}, {"max_step": float("nan")}])
def test_integrator_options_refuse_meaningless_budgets(kw):
    """12: a negative step budget or a NaN wall-clock budget is a ParameterError."""
    from pegasus import IntegratorOptions
    from pegasus.errors import ParameterError

    with pytest.raises(ParameterError, match=next(iter(kw))):
        IntegratorOptions(**kw)


def test_forward_dynamics_with_huge_finite_torques_is_an_error(pegasus_robot):
    """12: finite torques of 1e308 N m overflow ABA; that is a ParameterError, not NaN."""
    from pegasus.errors import ParameterError

    with pytest.raises(ParameterError, match="non-finite"):
        pegasus_robot.forward_dynamics([0.1, 0.2, 0.3], [0, 0, 0], [1e308, -1e308, 1e308])


def test_load_result_with_another_robot_is_refused(saved, tmp_path):
    """12: load_result(robot=...) with a robot of the same joint count but other joints."""
    from pegasus import RobotModel
    from pegasus.dynamics import pegasus_urdf_path
    from pegasus.errors import ResultError
    from pegasus.results import load_result

    text = open(pegasus_urdf_path()).read().replace('"elbow"', '"knee"')
    other = tmp_path / "other.urdf"
    other.write_text(text)
    robot = RobotModel.from_urdf(other, "spring_tip")
    with pytest.raises(ResultError, match="recorded with joints"):
        load_result(saved[1], robot=robot)


@pytest.mark.parametrize("change, match", [
    ({"control_rate": float("nan")}, "control rate"),
    ({"control_rate": 0.0}, "control rate"),
    ({"control_rate": -1000.0}, "control rate"),
    ({"status": "ok\x1b]0;pwned\x07"}, "status"),
])
def test_crafted_header_values_are_refused(saved, tmp_path, change, match):
    """12: NaN, zero or negative control rates and a status carrying terminal escapes."""
    from pegasus.errors import ResultError
    from pegasus.results import load_result

    bad = tmp_path / "bad.npz"
    _rewrite(saved[1], bad, header=lambda h: h.update(change))
    with pytest.raises(ResultError, match=match):
        load_result(bad)


def test_nan_times_are_refused(saved, tmp_path):
    """12: a result whose t holds a NaN (crafted) is refused."""
    import io
    import zipfile

    from pegasus.errors import ResultError
    from pegasus.results import load_result

    t = saved[0].result.t.copy()
    t[3] = np.nan
    buf = io.BytesIO()
    np.save(buf, t)
    bad = tmp_path / "nan.npz"
    with zipfile.ZipFile(saved[1]) as zin, zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as z:
        for info in zin.infolist():
            z.writestr(info.filename, buf.getvalue() if info.filename == "t.npy"
                       else zin.read(info))
    with pytest.raises(ResultError, match="times"):
        load_result(bad)


# ----------------------------------------------------------------------------- 13: end time
@pytest.mark.parametrize("method", ["compiled", "reference"])
def test_partial_last_period_is_recorded_to_the_requested_end(method):
    """13: 0.2999 s at 1 kHz ends at 0.2999 s (it used to stop at 0.299 s); up to 0.299 s
    it is the 0.3 s run bit for bit (same samples, same steps)."""
    from pegasus import IntegratorOptions
    from pegasus.scenario import paper_scenario, run_scenario

    opts = IntegratorOptions(method=method)
    a = run_scenario(paper_scenario(), duration=0.2999, options=opts).result
    b = run_scenario(paper_scenario(), duration=0.3, options=opts).result
    assert a.t[-1] == 0.2999 and b.t[-1] == 0.3
    k = int(np.searchsorted(b.t, 0.299, side="right"))
    np.testing.assert_array_equal(a.t[:k], b.t[:k])
    np.testing.assert_array_equal(a.q[:k], b.q[:k])
    assert np.all(np.isfinite(a.q[-1])) and not np.array_equal(a.q[-1], a.q[k - 1])


# ----------------------------------------------------------------------------- 14: messages
def test_400_digit_integer_names_the_key():
    """14: a 400-digit integer in a float field is one ScenarioError naming the key."""
    from pegasus.errors import ScenarioError
    from pegasus.scenario import Scenario, paper_scenario

    d = paper_scenario().to_dict()
    d["wall"]["stiffness_N_m"] = 10**400
    with pytest.raises(ScenarioError, match=r"stiffness_N_m is an integer of 401 digits"):
        Scenario.from_dict(d)


def test_deeply_nested_inputs_are_one_typed_error(tmp_path, saved):
    """14: 5000-deep arrays in a scenario or a spec, and 5000-deep JSON in a result
    header, are typed errors (they were RecursionErrors)."""
    import io
    import zipfile

    from pegasus.errors import ResultError, ScenarioError
    from pegasus.results import load_result
    from pegasus.scenario import load_scenario
    from pegasus.study.sweep import SpecError, load_sweep_spec

    deep = "[" * 5000 + "]" * 5000
    sc = tmp_path / "s.toml"
    sc.write_text(f"[wall]\nstiffness_N_m = {deep}\n")
    with pytest.raises(ScenarioError, match="too deeply"):
        load_scenario(sc)
    sp = tmp_path / "sp.toml"
    sp.write_text(f"[parameters]\n\"wall.stiffness_N_m\" = {deep}\n")
    with pytest.raises(SpecError, match="too deeply"):
        load_sweep_spec(sp)
    buf = io.BytesIO()
    np.save(buf, np.array('{"format": "pegasus-result", "x": ' + deep + "}"))
    bad = tmp_path / "deep.npz"
    with zipfile.ZipFile(saved[1]) as zin, zipfile.ZipFile(bad, "w") as z:
        for info in zin.infolist():
            data = buf.getvalue() if info.filename == "__pegasus_result__.npy" else zin.read(info)
            z.writestr(info.filename, data)
    with pytest.raises(ResultError, match="corrupted header"):
        load_result(bad)


def test_folder_given_as_a_file(tmp_path):
    """14: a folder where a scenario, a spec, a result or a sweep output is expected."""
    from pegasus.errors import PegasusError
    from pegasus.results import load_result
    from pegasus.scenario import load_scenario
    from pegasus.study.sweep import load_sweep_spec, run_sweep

    d = tmp_path / "d.toml"
    d.mkdir()
    for call in (lambda: load_scenario(d), lambda: load_sweep_spec(d), lambda: load_result(d),
                 lambda: run_sweep(_spec({"controller.beta": [1.0]}), d, workers=1)):
        with pytest.raises(PegasusError, match="is a folder"):
            call()


def test_zero_d_array_in_a_result_is_refused(saved, tmp_path):
    """14: a 0-d array where the header says (N,) is a ResultError naming the array."""
    from pegasus.errors import ResultError
    from pegasus.results import load_result

    bad = tmp_path / "zero.npz"
    _rewrite(saved[1], bad, replace={"gap": (_npy_header(()), 8)})
    with pytest.raises(ResultError, match="'gap' has shape"):
        load_result(bad)


def test_warnings_before_an_error_are_folded_into_its_line(tmp_path, capsys):
    """14: x0 = 0 warns about q_d2, then fails on the initial contact: one stderr line."""
    from pegasus.cli import main
    from pegasus.scenario import paper_scenario

    sc = tmp_path / "x0.toml"
    sc.write_text(paper_scenario().replace(**{"wall.x0_m": 0.0}).to_toml())
    assert main(["simulate", str(sc), "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert len(stderr_lines(err)) == 1
    assert stderr_lines(err)[0].startswith("pegasus: error:") and "(after warning: q_d2" in err


def test_broken_pipe_exits_quietly():
    """14: `pegasus model --json | head -c 0`: no traceback, exit 141 (as SIGPIPE)."""
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.getcwd())
    p = subprocess.Popen([sys.executable, "-m", "pegasus.cli", "model", "--json"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    assert p.stdout is not None and p.stderr is not None
    p.stdout.close()  # the reader is gone before the first write (the import takes ~1 s)
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 141 and "Traceback" not in err and err == ""


def test_numba_cache_dir_elsewhere_holds_no_pegasus_pickles(fresh_cache, chain_p, tmp_path,
                                                          monkeypatch):
    """1: with NUMBA_CACHE_DIR set (here to a world-writable folder), numba still keeps the
    chain's pickles beside the verified source, never there."""
    from numba.core import config

    P, _, key = chain_p
    shared = tmp_path / "numba"
    shared.mkdir()
    os.chmod(shared, 0o777)
    monkeypatch.setattr(config, "CACHE_DIR", str(shared))
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        fn = codegen.chain_dynamics(P)
    _works(fn, P)
    assert list(shared.iterdir()) == []
    assert list((fresh_cache / "chains" / "__pycache__").glob(f"chain_{key}*.nbi"))


def test_kernel_cache_folder_is_checked(fresh_cache, tmp_path, monkeypatch):
    """1: the kernels' numba folder (<cache>/numba/...) is created 0700 and used; if it or a
    file in it is writable by others, the kernels are compiled without a cache (warning)."""
    from pegasus.integration import _numba_cache

    assert _numba_cache.kernel_cache_ok()
    folder = _numba_cache.kernel_folder()
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    planted = folder / "kernels._k_rhs-1.py311.nbi"
    planted.write_bytes(b"pickle")
    os.chmod(planted, 0o666)
    with pytest.warns(CacheWarning, match="not caching the compiled kernels"):
        assert not _numba_cache.kernel_cache_ok()
    os.chmod(planted, 0o600)
    os.chmod(folder, 0o777)
    with pytest.warns(CacheWarning, match="writable by group or others"):
        assert not _numba_cache.kernel_cache_ok()


def test_numba_locator_puts_pegasus_files_in_the_private_folder(fresh_cache):
    """1: the locator maps a kernel to <cache>/numba, a chain to chains/__pycache__, and
    declines any other file (numba's own locators then apply)."""
    from pegasus.integration import _numba_cache, kernels

    def f():
        pass

    loc = _numba_cache.PrivateLocator.from_function(f, kernels.__file__)
    assert loc is not None and Path(loc.get_cache_path()) == _numba_cache.kernel_folder()
    chain = fresh_cache / "chains" / "chain_x.py"
    loc = _numba_cache.PrivateLocator.from_function(f, str(chain))
    assert loc is not None
    assert Path(loc.get_cache_path()) == (fresh_cache / "chains" / "__pycache__").resolve()
    assert _numba_cache.PrivateLocator.from_function(f, "/usr/lib/other.py") is None


def test_bad_header_value_names_the_file_and_the_key(saved, tmp_path):
    """14: 'could not convert string to float' now says which file and which header key."""
    from pegasus.errors import ResultError
    from pegasus.results import load_result

    bad = tmp_path / "abc.npz"
    _rewrite(saved[1], bad, header=lambda h: h["robot"].update(gravity="abc"))
    with pytest.raises(ResultError, match=r"abc\.npz.*robot\.gravity.*could not convert"):
        load_result(bad)
    _rewrite(saved[1], bad, header=lambda h: h.update(control_rate="abc"))
    with pytest.raises(ResultError, match=r"abc\.npz.*key control_rate"):
        load_result(bad)


def test_fresh_sweep_starts_without_building_every_point(tmp_path, monkeypatch):
    """3: a 250,000-point sweep runs its first points within seconds (they are built as
    they run; building all of them takes ~4 s, their validation minutes)."""
    import time

    import pegasus.study.sweep as sw
    from pegasus.study.sweep import runner

    calls = []

    def fake(task):
        calls.append(task["index"])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return {"run": task["index"], "run_id": task["run_id"], "status": "ok", "error": ""}

    monkeypatch.setattr(runner, "run_point", fake)
    spec = _spec({"controller.beta": {"low": 0.5, "high": 2.0, "num": 500},
                  "wall.stiffness_N_m": {"low": 1e3, "high": 2e3, "num": 500}})
    t = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(spec, tmp_path / "r.csv", workers=1, progress=False)
    assert calls == [0, 1, 2] and time.perf_counter() - t < 2.0
    assert len(sw.read_table(tmp_path / "r.csv")) == 2


def test_simulate_prints_a_hostile_name_escaped(tmp_path, capsys):
    """12: a scenario named with an ANSI escape is printed escaped by `simulate`."""
    from pegasus.cli import main
    from pegasus.scenario import paper_scenario

    sc = tmp_path / "ansi.toml"
    sc.write_text(paper_scenario().replace(name="x\x1b[2Jy").to_toml())
    assert main(["simulate", str(sc), "--duration", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "x\\x1b[2Jy" in out


@pytest.mark.slow
def test_corrupted_or_stale_kernel_file_is_compiled_again(tmp_path):
    """1: a kernel's numba index or data file that cannot be unpickled (truncated, or naming
    a type pegasus has moved) is treated as absent: one CacheWarning, the kernel compiled
    again, its files rewritten, and the next process loads them without a warning."""
    import shutil
    import subprocess
    import sys

    from pegasus.integration import _numba_cache
    from pegasus.scenario import paper_scenario, run_scenario

    run_scenario(paper_scenario(), duration=0.02)  # the kernels are in the disk cache now
    src = _numba_cache.kernel_folder()
    cache = tmp_path / "cache"
    dst = cache / src.relative_to(_numba_cache._cache_root())
    shutil.copytree(src, dst)
    cache.chmod(0o700)
    (cache / "numba").chmod(0o700)
    spoiled = sorted(dst.glob("kernels._k_sample_info-*"))
    assert spoiled
    for f in spoiled:
        f.write_bytes(f.read_bytes()[:20] + b"\x00garbage" * 4)
    code = ("from pegasus.scenario import paper_scenario, run_scenario\n"
            "r = run_scenario(paper_scenario(), duration=0.02)\n"
            "print(r.result.status)\n")
    import pegasus

    # the pegasus this process imported (the checkout, or an installed wheel): the kernel
    # folder's name depends on where its files are
    env = {**os.environ, "PEGASUS_CACHE_DIR": str(cache),
           "PYTHONPATH": str(Path(pegasus.__file__).resolve().parents[1])}

    def run() -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              env=env, cwd=tmp_path, timeout=600)

    first = run()
    assert first.returncode == 0 and first.stdout.strip() == "ok", first.stderr[-2000:]
    assert first.stderr.count("could not be loaded") == 1
    second = run()
    assert second.returncode == 0 and "could not be loaded" not in second.stderr
