"""pegasus' compiled task-space laws are disk-cached like the kernels; a user's law is not."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import warnings

import pytest
from numba.core.caching import NullCache

from pegasus.control import _task_space
from pegasus.control.impedance import _impedance_law
from pegasus.errors import CacheWarning
from pegasus.integration import _numba_cache, kernels


def _user_law(p, state, sample, tau):  # a law of this file: not pegasus'
    for i in range(tau.shape[0]):
        tau[i] = -p.kp * sample.q[i]


def test_builtin_law_and_its_loop_are_cached_a_users_law_is_not():
    """The impedance law and the sample loop made for it write to the private numba folder
    of their files; a law defined outside pegasus compiles in memory (NullCache), and so
    does its loop (a cached loop is keyed by argument types, which another law may share)."""
    law = _task_space.compile_law(_impedance_law)
    assert not isinstance(law._cache, NullCache)
    assert law._cache._cache_path == str(
        _numba_cache.cache_folder(_numba_cache._PACKAGE / "control" / "impedance.py"))
    assert not isinstance(kernels.samples_loop(law)._cache, NullCache)
    user = _task_space.compile_law(_user_law)
    assert isinstance(user._cache, NullCache)
    assert isinstance(kernels.samples_loop(user)._cache, NullCache)


def test_law_files_share_the_kernels_stamp():
    """A change to a task-space law file, or to a kernel the laws call, invalidates both:
    they are in one stamp (`kernel_files`)."""
    files = _numba_cache.kernel_files()
    for name in ("impedance.py", "admittance.py", "parallel.py", "_task_space.py",
                 "kernels.py", "kernels_rigid_body.py"):
        assert any(f.name == name for f in files)
    assert not _numba_cache.cache_ok(_numba_cache._PACKAGE / "scenario" / "runner.py")


def test_law_cache_folder_is_checked(tmp_path, monkeypatch):
    """The laws' folder is created 0700; writable by others, it is refused with a warning."""
    monkeypatch.setenv("PEGASUS_CACHE_DIR", str(tmp_path / "cache"))
    src = _numba_cache._PACKAGE / "control" / "impedance.py"
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        assert _numba_cache.cache_ok(src)
    folder = _numba_cache.cache_folder(src)
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    os.chmod(folder, 0o770)
    with pytest.warns(CacheWarning, match="writable by group or others"):
        assert not _numba_cache.cache_ok(src)


@pytest.mark.slow
def test_a_new_process_loads_the_task_space_laws_instead_of_compiling():
    """After one run in this process (which fills the cache), a new process running each
    task-space baseline compiles nothing (numba's compile event never fires): before, each
    compiled its law and loop in memory, 10-15 s per process."""
    from pegasus.scenario import paper_scenario, run_scenario

    kinds = ("impedance", "admittance", "parallel")
    for kind in kinds:
        run_scenario(paper_scenario().replace(**{"controller.kind": kind}), duration=0.01)
    code = (
        "import sys\n"
        "from numba.core import event as ev\n"
        "from pegasus.scenario import paper_scenario, run_scenario\n"
        "seen = []\n"
        "class L(ev.Listener):\n"
        "    def on_start(self, e): seen.append(str(e.data.get('dispatcher')))\n"
        "    def on_end(self, e): pass\n"
        "ev.register('numba:compile', L())\n"
        "for kind in sys.argv[1:]:\n"
        "    run_scenario(paper_scenario().replace(**{'controller.kind': kind}), duration=0.01)\n"
        "print(len(seen), seen[:3])\n"
    )
    out = subprocess.run([sys.executable, "-c", code, *kinds], capture_output=True, text=True,
                         env=dict(os.environ), check=True).stdout
    assert out.split()[0] == "0", out
