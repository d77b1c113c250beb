"""Where sweep runs execute: in process, on a local process pool, or on a Dask cluster.

:func:`make_executor` returns an :class:`ExecutorHandle` around a
`concurrent.futures.Executor` (:class:`InlineExecutor` for one worker, a fork-server process
pool warmed by `pegasus.study._warm_worker`, or a Dask ``distributed`` client), and
:func:`check_workers` refuses worker counts above :data:`WORKERS_PER_CORE` per core.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from pegasus.errors import (
    OptionalDependencyMissing,
    ParameterError,
    PegasusError,
)

__all__ = [
    "WORKERS_PER_CORE",
    "ExecutorHandle",
    "InlineExecutor",
    "check_workers",
    "make_executor",
]


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


class InlineExecutor(cf.Executor):
    """Runs each task at submit time in this process (``workers = 1``; for debugging)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        """Run ``fn`` now and return a finished future."""
        fut: cf.Future[Any] = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller via the future
            fut.set_exception(exc)
        return fut


@dataclass
class ExecutorHandle:
    """An executor plus how to close it (the dask client, if any)."""

    executor: cf.Executor
    description: str
    closers: list[Callable[[], Any]] = field(default_factory=list)
    lazy: bool = False

    def close(self, cancel: bool = False) -> None:
        """Shut the executor down (cancelling pending work if ``cancel``) and close clients."""
        try:
            self.executor.shutdown(wait=not cancel, cancel_futures=cancel)
        except TypeError:  # dask's ClientExecutor.shutdown(wait=True) only
            self.executor.shutdown(wait=not cancel)
        for c in self.closers:
            c()


WORKERS_PER_CORE = 4  # local worker processes per core, at most, without oversubscribe


def check_workers(workers: int | None, oversubscribe: bool = False) -> None:
    """Raise `ParameterError` unless ``workers`` is None or a valid worker count.

    Valid: an integer in 1 .. `WORKERS_PER_CORE` x cores (any integer >= 1 with
    ``oversubscribe``).
    """
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"the worker count must be an integer >= 1, got {workers!r}")
    cap = WORKERS_PER_CORE * (os.cpu_count() or 1)
    if workers > cap and not oversubscribe:
        raise ParameterError(
            f"--workers {workers} is more than {WORKERS_PER_CORE} per core ({cap} on this "
            f"machine): each worker is a process of ~150 MB; pass --oversubscribe to start "
            "them anyway"
        )


def make_executor(
    workers: int | None = None, scheduler: str | None = None, oversubscribe: bool = False
) -> ExecutorHandle:
    """The executor of a sweep or a tuning run.

    A local process pool (``workers`` processes, default os.cpu_count()), an in-process
    executor for ``workers = 1``, or a dask.distributed executor for a scheduler address.
    """
    check_workers(workers, oversubscribe)
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise OptionalDependencyMissing(
                "--scheduler needs dask.distributed: pip install 'pegasus[dask]'"
            ) from None
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(
                f"cannot connect to the dask scheduler {scheduler!r}: {_one_line(exc)}"
            ) from None
        return ExecutorHandle(client.get_executor(), f"dask {scheduler}", [client.close])
    n = workers or os.cpu_count() or 1
    if n == 1:
        return ExecutorHandle(InlineExecutor(), "in-process", lazy=True)
    import multiprocessing

    # Workers never fork the caller (no inherited threads from tqdm, dask or BLAS): they fork
    # from a single-threaded fork server that has imported and warmed pegasus once
    # (`pegasus.study._warm_worker`), so a worker starts in milliseconds instead of ~1 s;
    # spawn where there is no fork server (Windows).
    ctx: multiprocessing.context.BaseContext
    if "forkserver" in multiprocessing.get_all_start_methods():
        fs = multiprocessing.get_context("forkserver")
        fs.set_forkserver_preload(["pegasus.study._warm_worker"])
        ctx = fs
    else:  # pragma: no cover - Windows
        ctx = multiprocessing.get_context("spawn")
    return ExecutorHandle(
        cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx), f"{n} local processes"
    )


def _result(fut: cf.Future[Any]) -> Any:
    try:
        return fut.result()
    except BrokenProcessPool as exc:
        raise PegasusError(
            f"a worker process died ({_one_line(exc)}); a script that starts a sweep must guard "
            "its entry point with `if __name__ == '__main__':` (workers are spawned)"
        ) from None


def _map(ex: cf.Executor, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
    """``[fn(x) for x in items]`` on the executor, in order."""
    return [_result(f) for f in [ex.submit(fn, x) for x in items]]
