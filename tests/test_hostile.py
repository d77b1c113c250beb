"""Hostile and careless input: one test (or a few) per numbered item of the security review.

Each test states what an attacker or a careless user does and what pegasus must do instead
(see docs/reliability.md, "Threat model"). Item numbers refer to that review.
"""

from __future__ import annotations

import os
import stat
import warnings

import numpy as np
import pytest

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


def test_heatmap_bins_a_continuous_axis():
    """3: 6000 random rows give a 12 x 12 grid whose cell means are the means of the rows
    in each bin (checked against numpy's histogram2d)."""
    from pegasus.study.cli import MAX_CELLS, heatmap_grid

    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, 1, 6000), rng.uniform(10, 20, 6000)
    m = x + y
    rows = [{"x": float(a), "y": float(b), "m": float(c)} for a, b, c in zip(x, y, m)]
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
