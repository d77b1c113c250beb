"""Compiling the kernels of `pegasus.integration.kernels` with numba (on first use).

What: `_compiled_kernels` replaces every kernel (`_KERNEL_NAMES`) in the kernel modules by
its ``numba.njit(cache=True, _nrt=False)`` version (cached on disk in
``$PEGASUS_CACHE_DIR/numba``, see `pegasus.integration._numba_cache`) and keeps the Python
ones under ``name + "_py"``; `_compiled` gives them as Python may call them;
`samples_loop` makes the compiled sample loop for a law other than the paper's. Every name
here also imports from `pegasus.integration.kernels`.

Why a module of its own: the kernels are the equations; this is how numba is asked to
compile them (wrappers, inlining, caching), which is tuned for compile time
(docs/notes-perf.md, sixth pass).
"""

from __future__ import annotations

import importlib
import types
from collections.abc import Iterator, Mapping
from typing import Any

from pegasus.integration import kernels

_KERNEL_NAMES = (
    "_mm_into", "_mv_into", "_mtv_into", "_dot", "_k_force_act", "_k_motion_inv",
    "_k_rot_block", "_k_add_congruence", "_k_base_acceleration",
    "_k_rot", "_k_fk", "_k_tip",
    "_k_tip_jacobian", "_k_contact_u", "_k_bodies", "_k_aba", "_k_nle", "_k_crba", "_k_sign",
    "_k_filtered_difference", "_k_dahl_estimate", "_k_attenuator",
    "_k_estimate", "_k_model_terms", "_k_force_set_point", "_k_force_feedforward",
    "_k_smc", "_k_ct", "_k_pd", "_k_rhs", "_k_sample_info",
    "_k_gap", "_k_dp", "_hermite_root", "_k_reversal", "_k_advance", "_k_interval",
    "_k_force_sensor", "_k_samples",

    "_k_check",
)
_KERNELS: dict[str, Any] = {}
#: the modules the kernels are split into (`kernels` itself: rhs, step, interval, sample loop)
_KERNEL_MODULES = ("pegasus.integration.kernels_spatial", "pegasus.integration.kernels_rigid_body",
                   "pegasus.integration.kernels_laws", "pegasus.integration.kernels_sensor")
_INLINE = ("_mm_into", "_mv_into", "_mtv_into", "_dot", "_k_force_act", "_k_motion_inv",
           "_k_rot_block", "_k_add_congruence",
           "_k_base_acceleration", "_k_rot", "_k_tip", "_k_rhs", "_k_gap", "_k_estimate",
           "_k_model_terms", "_k_filtered_difference", "_k_dahl_estimate", "_k_attenuator",
           "_k_force_set_point", "_k_force_feedforward")


#: kernels that Python calls in a run (the loop, the Python controller objects, the
#: observers); the others are called from compiled code only and get no Python wrapper
_PYTHON_CALLED = ("_k_samples", "_k_interval", "_k_advance", "_k_dp", "_k_sample_info",
                  "_k_smc", "_k_ct", "_k_pd", "_k_attenuator", "_k_filtered_difference",
                  "_k_dahl_estimate", "_k_force_sensor")


def numba_available() -> bool:
    """True if numba can be imported (the "compiled" method is then available)."""
    try:
        importlib.import_module("numba")
    except ImportError:
        return False
    return True


def _no_nrt() -> dict[str, bool]:
    """``{"_nrt": False}`` where numba has that (private, long-standing) option, else {}.

    Without it the kernels are the same code with reference counting: correct, ~2x slower.
    """
    cpu = importlib.import_module("numba.core.cpu")
    return {"_nrt": False} if hasattr(getattr(cpu, "CPUTargetOptions", None), "_nrt") else {}


def _compiled() -> Mapping[str, Any]:
    """The numba-compiled kernels, callable from Python (compiled once, cached on disk).

    ``_compiled()[name]`` is the kernel ``name`` compiled, ``name + "_py"`` its Python
    version. A kernel that pegasus calls from Python (`_PYTHON_CALLED`) is the disk-cached
    dispatcher itself; any other is compiled without a Python wrapper (calling it from
    Python would crash the process), so here it is a copy with the wrapper, compiled in
    memory on first access (for tests and benchmarks). Compiled code composes the kernels
    of `_compiled_kernels`.
    """
    _compiled_kernels()
    return _PYTHON_KERNELS


class _PythonKernels(Mapping[str, Any]):
    """`_KERNELS` as Python may call them (see `_compiled`)."""

    def __init__(self) -> None:
        self._copies: dict[str, Any] = {}

    def __getitem__(self, name: str) -> Any:
        kern = _KERNELS[name]
        if name.endswith("_py") or name in _PYTHON_CALLED:
            return kern
        copy = self._copies.get(name)
        if copy is None:
            numba = importlib.import_module("numba")
            py = _KERNELS[name + "_py"]  # its module's globals hold the compiled kernels
            fn = types.FunctionType(py.__code__, py.__globals__, name)
            copy = self._copies[name] = numba.njit(nogil=True, **_no_nrt())(fn)
        return copy

    def __iter__(self) -> Iterator[str]:
        return iter(_KERNELS)

    def __len__(self) -> int:
        return len(_KERNELS)


_PYTHON_KERNELS = _PythonKernels()


def _compiled_kernels() -> dict[str, Any]:
    """The numba-compiled kernels for compiled callers (compiled once, cached on disk).

    Compiled without numba's reference-counting runtime (``_nrt=False``): the kernels
    allocate nothing (every array they touch is an argument, a view of one, or in P), so
    they need no reference counts, and numba's increments and decrements of the meminfo of
    each of P's ~27 arrays at every non-inlined call cost ~0.4 us per call (the 10 s paper
    run: 0.226 s -> 0.092 s). A kernel that allocated would not compile.

    Compile time (the first run after an install, docs/notes-perf.md, sixth pass): numba
    builds a Python wrapper for every dispatcher, which unboxes each of the ~70 fields of
    `PlantArrays` (0.4-0.6 s per kernel that takes P), so only the kernels of
    `_PYTHON_CALLED` get one; and the small kernels of `_INLINE` are inlined by LLVM
    (``forceinline``) instead of numba's IR inliner, which copies and re-types the callee
    at every call site.
    """
    if not _KERNELS:
        numba = importlib.import_module("numba")
        from pegasus.integration._numba_cache import kernel_cache_ok

        cache = kernel_cache_ok()  # numba's pickles only in the verified private folder
        g = vars(kernels)
        g["_call_chain"] = importlib.import_module(
            "pegasus.integration._chain_call"
        ).call_chain
        for name in _KERNEL_NAMES:
            _KERNELS[name + "_py"] = g[name]
        mods = [g] + [vars(importlib.import_module(m)) for m in _KERNEL_MODULES]
        for name in _KERNEL_NAMES:
            # inlined by LLVM, not numba's IR inliner (which re-types the callee at every
            # call site); no cfunc wrapper (no kernel is a first-class function value) and
            # no Python wrapper for a kernel that only compiled code calls
            opts: dict[str, Any] = {"no_cfunc_wrapper": True}
            if name in _INLINE:
                opts["forceinline"] = True
            if name not in _PYTHON_CALLED:
                opts["no_cpython_wrapper"] = True
            jitted = numba.njit(cache=cache, nogil=True, **_no_nrt(), **opts)(g[name])
            for mg in mods:  # every kernel module resolves its globals to the compiled one
                if name in mg:
                    mg[name] = jitted
        g["_law"] = g["_k_smc"]  # the law of the cached `_k_samples`, resolved when compiled
        for name in _KERNEL_NAMES:
            _KERNELS[name] = g[name]
    return _KERNELS


_LOOPS: dict[Any, Any] = {}
_BUILTIN_LAWS = ("_k_pd", "_k_ct")  # laws of pegasus besides `_k_smc` whose loops are disk-cached
_CACHED_LAWS: list[Any] = []  # pegasus' task-space laws, disk-cached (`mark_cached_law`)


def mark_cached_law(law: Any) -> None:
    """Cache the loop of ``law``, a compiled law of pegasus with a parameter type of its own.

    For `pegasus.control._task_space.compile_law` (the task-space baselines): their
    parameter types key their loops' entries in the shared disk cache, as `_k_pd`'s do.
    """
    _CACHED_LAWS.append(law)


def samples_loop(law: Any) -> Any:
    """`_k_samples` calling ``law`` (a numba function): compiled once per law and process.

    The paper's law gets the module's own, disk-cached `_k_samples`. For any other law the
    loop is the same code with ``_law`` bound to it. pegasus' own laws (`_BUILTIN_LAWS`, with
    parameter types of their own, which key their entries of the shared disk cache) are
    cached; a user's law is compiled in memory: numba's cache keys a loop by its argument
    types, not by the law it calls, so a cached loop could run another law of the same
    parameter type.
    """
    kern = _compiled_kernels()
    if law is kern["_k_smc"]:
        return kern["_k_samples"]
    loop = _LOOPS.get(law)
    if loop is None:
        numba = importlib.import_module("numba")
        from pegasus.integration._numba_cache import kernel_cache_ok

        builtin = (any(law is kern[name] for name in _BUILTIN_LAWS)
                   or any(law is c for c in _CACHED_LAWS))
        src = kern["_k_samples_py"]
        fn = types.FunctionType(src.__code__, {**vars(kernels), "_law": law}, "_k_samples")
        fn.__doc__ = src.__doc__
        cache = builtin and kernel_cache_ok()
        loop = numba.njit(cache=cache, nogil=True, **_no_nrt())(fn)
        if not builtin:
            from pegasus.integration import compile_clock

            compile_clock.quiet(loop)
            compile_clock.quiet(law)
        _LOOPS[law] = loop
    return loop
