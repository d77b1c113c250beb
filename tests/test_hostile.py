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
