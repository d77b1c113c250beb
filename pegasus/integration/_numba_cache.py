"""numba's on-disk cache of pegasus code: only inside the verified private cache folder.

What: `install` puts `PrivateLocator` first in numba's list of cache locators. For a file of
the pegasus package (the kernels) it keeps the compiled code in ``<cache>/numba/``; for a
generated chain (``<cache>/chains/chain_<hash>.py``) in ``<cache>/chains/__pycache__``; for
any other file it declines and numba's own locators apply. `kernel_cache_ok` checks that
folder (`pegasus._safe_io.private_dir`) and the files in it before the kernels are compiled.

Why: numba's index (``.nbi``) and data (``.nbc``) files are pickles, loaded with
`pickle.loads`: whoever can write them runs code in the next simulation. By default numba
keeps them beside the module (``pegasus/integration/__pycache__``, which another user of a
shared, group-writable environment may have created), in ``NUMBA_CACHE_DIR`` or in a
per-user folder, none of them checked. Here they live only where pegasus has checked that
nobody else can write; if that folder is refused, the kernels are compiled without a cache
(about 30 s per process) and a `CacheWarning` says so.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from numba.core import caching
from numba.core.caching import _CacheLocator, _SourceFileBackedLocatorMixin

from pegasus import _safe_io
from pegasus.errors import CacheWarning

_PACKAGE = Path(__file__).resolve().parents[1]  # the pegasus package folder


def _cache_root() -> Path:
    from pegasus.integration.codegen import cache_dir

    return cache_dir()


class PrivateLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """numba cache locator for pegasus files: the private cache folder, or decline."""

    def __init__(self, py_func: Any, py_file: str, cache_path: Path) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(cache_path)

    def get_cache_path(self) -> str:
        """The folder of this function's index and data files."""
        return self._cache_path

    def get_source_stamp(self) -> Any:
        """The stamp numba compares with a cached entry's: the source file's (mtime, size).

        A kernel file's stamp covers every kernel file (`kernel_files`): the kernels are
        split over several files and inline each other, and numba's own stamp (one file)
        would reload a kernel whose inlined callee, in another file, has changed.
        """
        path = Path(self._py_file).resolve()
        files = kernel_files()
        if path in files:
            return tuple((f.name, f.stat().st_mtime, f.stat().st_size) for f in files)
        st = Path(self._py_file).stat()
        return st.st_mtime, st.st_size

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> PrivateLocator | None:
        """A locator for a pegasus kernel or generated chain, else None (numba's own)."""
        path = Path(py_file).resolve()
        root = _cache_root().resolve()
        if path.parent == root / "chains":
            where = root / "chains" / "__pycache__"
        elif _PACKAGE in path.parents:
            where = root / "numba" / cls.get_suitable_cache_subpath(str(path))
        else:
            return None
        return cls(py_func, py_file, where)


def install() -> None:
    """Put `PrivateLocator` first in numba's locators, loading made tolerant (once per process).

    numba unpickles an index before it compares its stamp, and it lets any error of a data
    file through (only a missing file is handled): a file truncated by a full disk, or an
    index that names a type pegasus has since moved, would stop every later run. Inside
    pegasus' private folder such a file is treated as absent instead: the function is
    compiled again and its files rewritten, with one `CacheWarning` per process. Files
    elsewhere keep numba's behaviour.
    """
    impl: Any = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    locators = impl._locator_classes
    if PrivateLocator not in locators:
        locators.insert(0, PrivateLocator)
    cls: Any = caching.IndexDataCacheFile
    if not getattr(cls._load_index, "_pegasus_tolerant", False):
        cls._load_index = _tolerant(cls._load_index, {})
        cls.load = _tolerant(cls.load, None)


_WARNED: list[bool] = []


def _tolerant(method: Any, absent: Any) -> Any:
    """``method`` of numba's cache file, returning ``absent`` when a private file is bad."""

    def load(self: Any, *args: Any) -> Any:
        try:
            return method(self, *args)
        except Exception as exc:  # noqa: BLE001 - any unpickling failure: rebuild
            root = (_cache_root() / "numba").resolve()
            here = Path(self._cache_path).resolve()
            if here != root and root not in here.parents:
                raise
            if not _WARNED:
                _WARNED.append(True)
                warnings.warn(
                    f"pegasus: a compiled-code file in {here} could not be loaded "
                    f"({type(exc).__name__}: {exc}); compiling it again", CacheWarning,
                    stacklevel=2)
            return absent

    load._pegasus_tolerant = True  # type: ignore[attr-defined]
    return load


#: pegasus' compiled laws outside the kernel files (the task-space baselines, compiled by
#: `pegasus.control._task_space.compile_law`, and the helpers they call)
LAW_FILES = ("control/_task_space.py", "control/impedance.py", "control/admittance.py",
             "control/parallel.py")


#: files whose definitions are in the compiled code without being kernels: the compile
#: options (kernel_build.py, not in numba's key), the layouts' constants (frozen into the
#: code) and the named tuples of the kernels' signatures (a cached entry pickles their
#: types by module and name, so moving one must invalidate the cache, not break loading it)
TYPE_FILES = ("integration/kernel_build.py", "integration/layouts.py",
              "integration/kernel_params.py", "integration/controller_params.py",
              "integration/baseline_params.py", "control/compiled.py")


def kernel_files() -> tuple[Path, ...]:
    """The files of pegasus' compiled code (one cache stamp covers them all).

    The kernels (``integration/kernels*.py``), the compiled task-space laws (`LAW_FILES`)
    and `TYPE_FILES` (compile options, layouts, the signatures' named tuples): a cached law
    or sample loop has the code of the kernels it calls in it, so a change to any of these
    files must make every one of them compile again.
    """
    folder = _PACKAGE / "integration"
    others = [(_PACKAGE / f).resolve() for f in (*LAW_FILES, *TYPE_FILES)]
    return tuple(sorted([p.resolve() for p in folder.glob("kernels*.py")] + others))


def cache_folder(source: Path) -> Path:
    """Where the compiled code of the functions of the pegasus file ``source`` is kept."""
    return _cache_root() / "numba" / PrivateLocator.get_suitable_cache_subpath(
        str(Path(source).resolve()))


def kernel_folder() -> Path:
    """Where the kernels' compiled code is kept."""
    return cache_folder(_PACKAGE / "integration" / "kernels.py")


def kernel_cache_ok() -> bool:
    """True if the kernels may be cached on disk (the folder and its files are private).

    Otherwise a `CacheWarning` names the path and the reason, and the caller compiles the
    kernels with ``cache=False``.
    """
    return cache_ok(_PACKAGE / "integration" / "kernels.py")


def cache_ok(source: Path) -> bool:
    """True if the compiled code of the pegasus file ``source`` may be cached on disk.

    Its folder (`cache_folder`) is created 0700 if missing and checked, with the cache root
    and every file in it, as for the kernels (`kernel_cache_ok`). Only files of the pegasus
    package (`kernel_files`) are cached there; any other file is refused (False, no warning).
    """
    src = Path(source).resolve()
    if src not in kernel_files():
        return False
    folder = cache_folder(src)
    reason = (_safe_io.private_dir(_cache_root()) or _safe_io.private_dir(folder.parent)
              or _safe_io.private_dir(folder) or _safe_io.unsafe_files(folder, ""))
    if reason is None:
        install()
        return True
    warnings.warn(
        f"pegasus: not caching the compiled kernels: {reason}; they are compiled in memory "
        "(about 30 s per process). Fix: make the folder yours alone (chmod 700, chown) or set "
        "PEGASUS_CACHE_DIR to a private folder",
        CacheWarning,
        stacklevel=4,
    )
    return False
