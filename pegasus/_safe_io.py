"""Files and folders that other users cannot tamper with.

What: checks that a folder (and the files in it) belongs to the current user and that nobody
else can write it, creation of such folders (mode 0700), atomic writes (a temporary file in
the same folder, flushed, fsynced and renamed) and an exclusive lock on an output file.

Why: pegasus imports generated code and numba unpickles its compiled code from the chain
cache, and sweeps append rows to tables that a later ``--resume`` trusts. On a shared machine
(a cluster's login node, a shared /tmp) anything another user can write there runs with our
rights or changes our results. The rule is the one ssh applies to ``~/.ssh`` (StrictModes):
the folder, each of its ancestors and each file we read must be owned by us (or root, for the
ancestors) and must not be writable by group or others (a sticky ancestor, such as /tmp, is
fine: others cannot rename or delete what is ours in it). See docs/reliability.md, "Threat
model".
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

_GW = stat.S_IWGRP | stat.S_IWOTH


def _uid() -> int:
    return os.getuid() if hasattr(os, "getuid") else -1


def unsafe_reason(path: Path, *, ancestor: bool = False) -> str | None:
    """Why ``path`` cannot be trusted, or None if it is ours and only we can write it.

    Args:
        path: an existing file or folder (symbolic links are followed, their target is
            checked).
        ancestor: check it as an ancestor of a trusted folder: root may own it, and a sticky
            group- or world-writable folder (such as /tmp) is allowed.

    Returns:
        None, or a short reason (``"owned by uid 1001"``, ``"writable by group or others
        (mode 0777)"``).
    """
    if _uid() < 0:  # no ownership on this platform (Windows): nothing to check
        return None
    st = path.stat()
    if st.st_uid != _uid() and not (ancestor and st.st_uid == 0):
        return f"owned by uid {st.st_uid}, not by you (uid {_uid()})"
    if st.st_mode & _GW and not (ancestor and st.st_mode & stat.S_ISVTX):
        return f"writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def private_dir(path: Path) -> str | None:
    """Create ``path`` (mode 0700, missing parents too) if needed and check it can be trusted.

    The existing ancestors are checked first, so nothing is created inside a folder that
    others can write.

    Returns:
        None if the folder now exists, belongs to the user and nobody else can write it or
        any of its ancestors (sticky ones excepted); otherwise the reason, naming the path.
    """
    path = Path(path).absolute()
    missing: list[Path] = []
    top = path
    while not top.exists() and top != top.parent:
        missing.append(top)
        top = top.parent
    real = top.resolve()
    for anc in ([real] if missing else []) + list(real.parents):
        reason = unsafe_reason(anc, ancestor=True)
        if reason:
            return f"{path}: its parent {anc} is {reason}"
    for d in reversed(missing):
        try:
            d.mkdir(mode=0o700)
        except FileExistsError:  # another process (a sweep worker) made it first
            pass
        except OSError as exc:
            return f"{path} cannot be created ({exc.strerror or exc})"
    if not path.is_dir():
        return f"{path} is not a folder"
    reason = unsafe_reason(path.resolve())
    return f"{path} is {reason}" if reason else None


def unsafe_files(folder: Path, prefix: str) -> str | None:
    """The first file in ``folder`` whose name starts with ``prefix`` that is not ours alone."""
    try:
        entries = sorted(folder.iterdir())
    except FileNotFoundError:
        return None
    for p in entries:
        if p.name.startswith(prefix):
            if p.is_symlink():
                return f"{p} is a symbolic link"
            reason = unsafe_reason(p)
            if reason:
                return f"{p} is {reason}"
    return None


def atomic_write(path: Path, data: bytes, *, mode: int = 0o644) -> None:
    """Write ``data`` to ``path`` atomically: a temporary file beside it, fsynced, renamed.

    A reader sees the old file or the new one, never a part of it; a crash leaves at most
    a ``*.tmp`` file.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class LockedError(OSError):
    """The output is locked by another process (see `exclusive_lock`)."""


@contextlib.contextmanager
def exclusive_lock(target: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``target`` (a ``.lock`` file beside it).

    Raises:
        LockedError: another process holds it (a sweep already writing that output).
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no locking
        yield
        return
    lock = Path(target).with_name(Path(target).name + ".lock")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise LockedError(
                f"{target} is being written by another process (lock {lock}); wait for it "
                "to finish or write to another output"
            ) from None
        yield
    finally:
        os.close(fd)  # closing releases the lock; the file stays (unlinking it would race)
