"""Generated chain dynamics: kinematics, wall contact and ABA as straight-line code per robot.

The code is generated for one robot's chain and compiled by numba.

What: `chain_dynamics(P)` returns a numba ``cfunc`` of signature
``void(q*, v*, tau*, mf*, mode*, a*, info*)`` for the chain in P
(`pegasus.integration.kernel_params`), all arrays float64 in URDF coordinates and SI units:

* q, v, tau (n,): joint positions [rad or m], velocities, torques [N m or N] (the torque that
  drives the joints before the wall: motors, friction and disturbances);
* mf (11,): the packed model parameters (P.chain_constants, layout in
  `pegasus.integration.layouts`): gravity, wall normal, point on the wall [m],
  stiffness k [N/m], damping c [N s/m]; without a wall the normal is zero, so the gap is 0
  and there is no force;
* mode (1,): 1 for the dynamics, 0 for the kinematics only (``a`` untouched);
* a (n,): joint accelerations (written only when the dynamics flag is set);
* info (5,): gap [m], wall force [N] (eq. 6), tip position in the world [m] (3).

The equations are those of the generic kernels (`_k_fk`, `_k_tip`, `_k_tip_jacobian`,
`_k_contact_u`, `_k_bodies`, `_k_aba`): forward kinematics of the chain, the tip and its
linear Jacobian, the spring-damper wall F = max(0, -k g - c n.J v) applied as J^T n F, and
Featherstone's articulated-body algorithm in Pinocchio's spatial conventions (motion [v; w],
force [f; n]).

Why: the generic kernels loop over joints and multiply dense 6x6 and 3x3 matrices; for a
given robot most of those products are by constants that are 0 or 1 (joint axes along a
coordinate axis, identity joint placements, diagonal inertias, a centre of mass on a link's
axis). Here every product with a model constant is folded while the code is generated, so
what is left is the arithmetic the robot really needs. Measured in the compiled loop
(`benchmarks/bench_rhs.py`): kinematics + contact + ABA 2.08 -> 0.051 us on the Pegasus arm
(41x), 2.93 -> 0.24 us on the UR5 (12x), 3.25 -> 0.45 us on the Panda (7x); generating and
compiling takes 0.5 / 2.2 / 4.3 s once per robot.

How: an `_Emitter` (`pegasus.integration.chain_emitter`, which writes the text) builds the body
line by line from expressions that are Python floats (model constants, folded: 0 and 1 vanish)
or strings (runtime values); each runtime value is named once (``t123 = ...``). The source is
written to a file in the cache directory (``$PEGASUS_CACHE_DIR``, else
``$XDG_CACHE_HOME/pegasus`` or ``~/.cache/pegasus``) named by the hash of its text, so that
numba caches the machine code next to it and a second process (a sweep worker, the next run)
loads it instead of compiling. The cache is trusted only if it is the user's alone (0700, see
`pegasus._safe_io` and docs/reliability.md "Threat model"); otherwise, with a `CacheWarning`,
the chain is compiled in memory without a cache. The text that runs is always the one generated
in this process; the file is only compared with it (and rewritten if it differs) so that
numba's cache, keyed by the file's hash, is sound. `tests/test_codegen.py` checks it against
Pinocchio on the Pegasus arm, the UR5, the Panda and a prismatic slider, and the closed loop
against the generic kernels.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import threading
import types
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from pegasus import _safe_io
from pegasus.errors import CacheWarning
from pegasus.integration.chain_emitter import chain_source
from pegasus.integration.layouts import GRAVITY

__all__ = [
    "cache_dir",
    "chain_dynamics",
    "chain_source",
]


_SOURCE_VERSION = "1"  # part of the cache key: bump to invalidate every cached chain
_FUNCTIONS: dict[str | bytes, Any] = {}  # by source hash and by model constants
_LOCK = threading.Lock()


def cache_dir() -> Path:
    """Where generated sources and their compiled code are kept (checked by `_cache_folder`)."""
    env = os.environ.get("PEGASUS_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pegasus"


def _numba_dir(chains: Path) -> Path:
    """The folder numba keeps a chain's compiled code in (`_numba_cache.PrivateLocator`)."""
    return chains / "__pycache__"


def _cache_folder(key: str) -> Path | None:
    """The verified chains folder, or None (with a `CacheWarning`) if it cannot be trusted.

    The cache root, ``chains/`` and numba's folder are created 0700; each must belong to the
    user and be writable by nobody else, and so must every file of this chain in them (the
    source is imported and numba unpickles its index and data files).
    """
    chains = cache_dir() / "chains"
    reason = (_safe_io.private_dir(cache_dir()) or _safe_io.private_dir(chains)
              or _safe_io.private_dir(_numba_dir(chains)))
    if reason is None:
        reason = _safe_io.unsafe_files(chains, f"chain_{key}") or _safe_io.unsafe_files(
            _numba_dir(chains), f"chain_{key}")
    if reason is None:
        return chains
    warnings.warn(
        f"pegasus: not using the code cache: {reason}; the chain is compiled in memory "
        "(about 1-4 s per process). Fix: make the folder yours alone (chmod 700, chown) or "
        "set PEGASUS_CACHE_DIR to a private folder",
        CacheWarning,
        stacklevel=4,
    )
    return None


def _write_source(d: Path, key: str, src: str) -> Path:
    """Write src as d/chain_<key>.py unless it is there (atomic: workers may race).

    A file of that name whose text is not ``src`` (so not of hash ``key``) is a corrupted
    entry: it is replaced, its compiled code removed, with a `CacheWarning`.
    """
    path = d / f"chain_{key}.py"
    text: str | None = None
    if path.exists() or path.is_symlink():
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError):
            text = ""
    if text != src:
        if text is not None:
            warnings.warn(f"pegasus: the cached chain {path} was corrupted (its text does not "
                          "match its hash); rebuilt", CacheWarning, stacklevel=4)
            _drop_compiled(d, key)
        _safe_io.atomic_write(path, src.encode(), mode=0o600)
    return path


def _drop_compiled(chains: Path, key: str) -> None:
    """Remove numba's index and data files of chain ``key`` (a corrupted entry)."""
    nd = _numba_dir(chains)
    for p in nd.glob(f"chain_{key}*") if nd.is_dir() else ():
        with contextlib.suppress(OSError):
            p.unlink()


def _compile(src: str, key: str, path: Path | None) -> Any:
    """Execute the generated source (text in memory, never re-read from the disk).

    With ``path`` (the verified cache file holding exactly ``src``), numba caches its machine
    code beside it; without, the function is compiled with ``cache=False``.
    """
    if path is None:
        src = src.replace("cache=True", "cache=False", 1)
    if path is not None:
        from pegasus.integration import _numba_cache

        _numba_cache.install()  # numba's files beside the verified source, nowhere else
    filename = str(path) if path is not None else f"<pegasus chain {key}>"
    name = f"_pegasus_chain_{key}"
    mod = types.ModuleType(name)
    mod.__file__ = filename
    sys.modules[name] = mod
    exec(compile(src, filename, "exec"), mod.__dict__)  # noqa: S102 - our own generated text
    fn = mod.chain_dynamics
    return fn


def _model_key(P: Any) -> bytes:
    """A digest of every model constant the generated source depends on (shapes included)."""
    h = hashlib.sha256()
    for a in (P.parent, np.asarray(P.prismatic, dtype=np.int64), P.axis, P.inertia,
              P.placement_R, P.placement_p, np.array([P.tip_joint], dtype=np.int64),
              P.tip_offset, P.supports_tip, P.chain_constants[GRAVITY : GRAVITY + 3]):
        arr = np.ascontiguousarray(a)
        h.update(f"{arr.dtype.str}{arr.shape}".encode())
        h.update(arr.tobytes())
    return h.digest()


def chain_dynamics(P: Any) -> Any:
    """The compiled ``cfunc`` of the chain in P (generated, cached by source hash).

    P: a `pegasus.integration.kernel_params.ChainModel` or `PlantArrays` (read by name).

    In one process a chain already seen (equal model constants) costs a dictionary lookup;
    otherwise the source is generated (~4 ms for the Pegasus arm) and loaded from the disk
    cache, or compiled there on first use.
    """
    model_key = _model_key(P)
    fn = _FUNCTIONS.get(model_key)
    if fn is not None:
        return fn
    with _LOCK:  # threads (dask workers) compile a chain once
        return _chain_dynamics_locked(P, model_key)


def _chain_dynamics_locked(P: Any, model_key: bytes) -> Any:
    fn = _FUNCTIONS.get(model_key)
    if fn is not None:
        return fn
    src = chain_source(P)
    key = hashlib.sha256((_SOURCE_VERSION + src).encode()).hexdigest()[:20]
    fn = _FUNCTIONS.get(key)
    if fn is not None:
        _FUNCTIONS[model_key] = fn
        return fn
    folder = _cache_folder(key)
    path = None
    if folder is not None:
        try:
            path = _write_source(folder, key, src)
        except OSError as exc:  # a full disk, a folder where the file should be, ...
            warnings.warn(f"pegasus: not using the code cache: {exc}", CacheWarning,
                          stacklevel=3)
    try:
        fn = _compile(src, key, path)
    except Exception as exc:  # a corrupted numba index or data file: unpickling failed
        if path is None or folder is None:
            raise
        warnings.warn(f"pegasus: the compiled code of cached chain {path} could not be "
                      f"loaded ({type(exc).__name__}: {exc}); rebuilt", CacheWarning,
                      stacklevel=3)
        _drop_compiled(folder, key)
        fn = _compile(src, key, path)
    _FUNCTIONS[key] = fn
    _FUNCTIONS[model_key] = fn
    return fn
