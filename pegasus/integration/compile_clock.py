"""Time spent compiling numba kernels, kept out of a run's wall time and real-time factor.

The first compiled run after an install has numba compile the kernels (about 30 s on a
2-core machine, `benchmarks/bench_startup.py --cold`); later runs load them from numba's
disk cache (well under a second). `measure` counts, while a run executes, the time numba
holds its compiler lock (compiling, or loading compiled code from the cache), so the
simulator can report that time separately (``info["compile_time_s"]``) and subtract it from
``info["wall_time_s"]``. When numba really compiles (a cache miss, numba's
``numba:compile`` event), the first time in a process it says so once on stderr:
``pegasus: compiling kernels once (about 30 s) ...`` (not for the functions registered
with `quiet`: a user's compiled law and its sample loop, compiled in every process).

`measure` imports numba if it is not imported yet (it used to measure nothing then, and the
first run of a process, which imports numba inside the block, reported 0 s of compile time
and counted the whole compilation as wall time). Without numba installed it measures
nothing (0 s).
"""

from __future__ import annotations

import contextlib
import importlib
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

#: Measured cold start of the paper run on 2 cores: 27.9 s of CPU (docs/notes-perf.md,
#: sixth pass, `benchmarks/bench_compile.py`); the message rounds it up, since a generated
#: chain for a new robot adds 0.7-4.3 s.
COLD_COMPILE_ESTIMATE_S = 30

_announced = threading.Event()
# numba functions compiled in every process (a user's compiled law and the sample loop made
# for it): their compilation is not the once-per-install one the message speaks of
_QUIET: set[int] = set()


def quiet(dispatcher: Any) -> None:
    """Do not announce the compilation of ``dispatcher`` (compiled anew in every process)."""
    _QUIET.add(id(dispatcher))


class CompileTime:
    """Seconds spent in numba's compiler lock while `measure` was active (this thread)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._depth = 0
        self._t0 = 0.0
        self._thread = threading.get_ident()

    def _start(self) -> None:
        if threading.get_ident() != self._thread:
            return
        if self._depth == 0:
            self._t0 = time.perf_counter()
        self._depth += 1

    def _end(self) -> None:
        if threading.get_ident() != self._thread or self._depth == 0:
            return
        self._depth -= 1
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._t0


def announce(stream: Any = None) -> None:
    """Print, once per process, that the kernels are being compiled (stderr by default)."""
    if _announced.is_set():
        return
    _announced.set()
    out = sys.stderr if stream is None else stream
    if out is None:
        return
    print(
        f"pegasus: compiling kernels once (about {COLD_COMPILE_ESTIMATE_S} s); later runs "
        "load them from the cache",
        file=out,
        flush=True,
    )


@contextlib.contextmanager
def measure() -> Iterator[CompileTime]:
    """Count compile (and compiled-code load) time of numba inside the block."""
    clock = CompileTime()
    ev = sys.modules.get("numba.core.event")
    if ev is None:
        try:
            ev = importlib.import_module("numba.core.event")
        except ImportError:
            ev = None
    if ev is None:
        yield clock
        return

    class _Lock(ev.Listener):  # type: ignore[name-defined]
        def on_start(self, event: Any) -> None:
            clock._start()

        def on_end(self, event: Any) -> None:
            clock._end()

    class _Compile(ev.Listener):  # type: ignore[name-defined]
        def on_start(self, event: Any) -> None:
            data = getattr(event, "data", None)
            disp = data.get("dispatcher") if isinstance(data, dict) else None
            if id(disp) not in _QUIET:
                announce()

        def on_end(self, event: Any) -> None:
            pass

    with ev.install_listener("numba:compiler_lock", _Lock()), \
            ev.install_listener("numba:compile", _Compile()):
        yield clock
