"""Task-space terms inside a compiled law: tip position, tip Jacobian J(q), gravity G(q).

The three contact baselines (`pegasus.control.impedance`, `admittance`, `parallel`) are
compiled laws (`pegasus.control.compiled`) that need the arm's kinematics and gravity at the
measured q at every sample, not a linearisation frozen at q_d. They get them from the same
recursive kernels the paper's law uses (`pegasus.integration.kernels`: `_k_fk`, `_k_tip`,
`_k_tip_jacobian`, and `_k_bodies` + `_k_nle` at zero velocity for G), on the controller's own
packed model (`pegasus.integration.kernel_params._kernel_params`, scratch not shared with
the plant). Those kernels are module globals that `kernels._compiled_kernels()` replaces by
their numba versions, so the laws here are compiled by `compile_law` with those compiled
kernels bound as globals (the same technique as `kernels.samples_loop`). pegasus' own laws
(the three baselines) are cached on disk like the kernels, in the same checked private
folder (`pegasus.integration._numba_cache`, whose stamp covers these files and the kernels);
a user's law is compiled in memory, once per process (see `compile_law`).

Coordinates: the kernels work in URDF coordinates qu = T q; J = J_u T [m/rad] and
G = T^T G_u [N m] are in pegasus' joint coordinates (world axes for J).
"""

from __future__ import annotations

import math
import types
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import ParameterError
from pegasus.integration.kernels import (  # the Python versions; compiled ones in `_ENV`
    _k_bodies,
    _k_fk,
    _k_nle,
    _k_tip,
    _k_tip_jacobian,
    _mm_into,
    _mtv_into,
    _mv_into,
)

FloatArray = NDArray[np.float64]

_KERNEL_DEPS = ("_k_fk", "_k_tip", "_k_tip_jacobian", "_k_bodies", "_k_nle", "_mv_into",
                "_mm_into", "_mtv_into")
_HELPERS = ("_task_terms", "_velocity", "_add_jt", "_add_null_space", "_approach",
            "_arm_terms", "_apply_wrench", "_normal_force", "_force_reference")
_PUBLIC = {"task_terms": "_task_terms", "velocity": "_velocity", "add_jt": "_add_jt",
           "add_null_space": "_add_null_space"}  # the names `pegasus.control.task_space` gives
_COMPILED: dict[str, Any] = {}
_ENV: dict[str, Any] = {}


def _task_terms(plant: Any, q: Any, qu: Any, zero: Any, hu: Any, tip: Any, Ju: Any, J: Any,
                g: Any) -> None:
    """Tip position [m] into tip (3,), J(q) [m/rad] into J (3, n), G(q) [N m] into g (n,)."""
    n = q.shape[0]
    if plant.identity:
        for i in range(n):
            qu[i] = q[i]
    else:
        _mv_into(plant.T, q, qu)
    _k_fk(plant, qu)
    _k_tip(plant, tip)
    _k_tip_jacobian(plant, tip, Ju)
    _k_bodies(plant, zero)
    _k_nle(plant, hu)
    if plant.identity:
        for m in range(3):
            for j in range(n):
                J[m, j] = Ju[m, j]
        for i in range(n):
            g[i] = hu[i]
    else:
        _mm_into(Ju, plant.T, J)
        _mtv_into(plant.T, hu, g)


def _velocity(output_mode: bool, bandwidth: float, ts: float, q: Any, v_true: Any,
              state: Any, out: Any) -> None:
    """Joint velocity [rad/s] into out: true (full state) or filtered difference of q.

    state[0:n] the previous q, state[n:2n] the filtered velocity (as
    `pegasus.observer.velocity.FilteredDifferentiator`: v = a v + (1 - a) (q - q_prev) / Ts).
    """
    n = q.shape[0]
    if output_mode:
        pole = math.exp(-bandwidth * ts)
        for i in range(n):
            diff = (q[i] - state[i]) / ts
            state[n + i] = pole * state[n + i] + (1.0 - pole) * diff
            state[i] = q[i]
            out[i] = state[n + i]
    else:
        for i in range(n):
            out[i] = v_true[i]


def _add_jt(J: Any, f: Any, tau: Any) -> None:
    """Tau += J^T f (J (3, n), f (3,))."""
    for j in range(tau.shape[0]):
        tau[j] += J[0, j] * f[0] + J[1, j] * f[1] + J[2, j] * f[2]


def _approach(path: Any, speed: float, ts: float, state: Any, i: int, x_d: Any, x_r: Any,
              v_r: Any) -> None:
    """The reference x_r [m] and its velocity v_r [m/s] (3,) of a bounded-speed approach.

    path (8,): the start x_s (the tip at reset), the unit direction u toward x_d, the
    length L [m] and the speed scale c = L / |n . (x_d - x_s)| (1 for a path along the wall);
    state[i] the distance s [m] covered, advanced by c speed Ts up to L: x_r = x_s + s u,
    v_r = c speed u while s < L, so the reference nears the wall at ``speed``.
    speed = 0: x_r = x_d, v_r = 0 at once.
    """
    length = path[6]
    rate = speed * path[7]
    s = state[i]
    moving = False
    if speed > 0.0:
        if s < length:
            s = min(s + rate * ts, length)
            state[i] = s
        moving = s < length
    for m in range(3):
        x_r[m] = path[m] + s * path[3 + m] if speed > 0.0 else x_d[m]
        v_r[m] = rate * path[3 + m] if moving else 0.0


def _arm_terms(p: Any, sample: Any, state: Any) -> None:
    """The arm at this sample, for a law whose parameters carry `scratch`'s fields.

    `_task_terms` (tip into p.tip, J into p.J, G into p.g), `_velocity` (joint velocity into
    p.v, its estimate in state[0:2n]) and the tip velocity xdot = J v [m/s] into p.xdot.
    """
    q = sample.q
    n = q.shape[0]
    _task_terms(p.plant, q, p.qu, p.zero, p.hu, p.tip, p.Ju, p.J, p.g)
    _velocity(p.output_mode, p.bandwidth, sample.sample_time, q, sample.v, state, p.v)
    for m in range(3):
        acc = 0.0
        for j in range(n):
            acc += p.J[m, j] * p.v[j]
        p.xdot[m] = acc


def _apply_wrench(p: Any, q: Any, tau: Any) -> None:
    """The torque G(q) + J^T p.f + the null-space posture term into tau [N m]."""
    for i in range(tau.shape[0]):
        tau[i] = p.g[i]
    _add_jt(p.J, p.f, tau)
    _add_null_space(p.J, q, p.q_d, p.v, p.kq, p.dq, p.null_damping, p.A, p.w, p.y, tau)


def _normal_force(measured_force: Any, normal: Any) -> float:
    """The measured force along the model's wall normal [N]: f_meas . n."""
    F = 0.0
    for m in range(3):
        F += measured_force[m] * normal[m]
    return F


def _force_reference(p: Any, state: Any, i: int, ts: float) -> float:
    """F_r [N], the force feed-forward of a bounded-speed approach (impedance, parallel).

    F_d at once without an approach (p.speed = 0); else the model wall's spring at the
    reference's depth, k_model n . (wall point - x_r), at most F_d, rising by at most
    F_d Ts / p.force_ramp per sample from its last value state[i], which it updates.
    """
    if p.speed <= 0.0:
        return p.force_ref
    depth = 0.0
    for m in range(3):
        depth += p.normal[m] * (p.wall_point[m] - p.x_r[m])
    f_r = min(p.force_ref, max(0.0, p.model_stiffness * depth),
              state[i] + p.force_ref * ts / p.force_ramp)
    state[i] = f_r
    return f_r


def set_path(path: FloatArray, start: FloatArray, x_d: FloatArray, normal: FloatArray) -> None:
    """Fill the (8,) path of `_approach`: from ``start`` to ``x_d`` [m] (normal: unit (3,))."""
    d = np.asarray(x_d, dtype=float) - np.asarray(start, dtype=float)
    length = float(np.linalg.norm(d))
    across = abs(float(np.dot(normal, d)))
    path[:3] = start
    path[3:6] = d / length if length > 0 else 0.0
    path[6] = length
    path[7] = length / across if across > 1e-3 * length else 1.0


def path_at(x_d: FloatArray, normal: FloatArray) -> FloatArray:
    """The (8,) path of `_approach` that stays at ``x_d`` [m] (until a reset sets it)."""
    path = np.zeros(8)
    set_path(path, x_d, x_d, normal)
    return path


def _add_null_space(J: Any, q: Any, q_d: Any, v: Any, kq: Any, dq: Any, damping: float,
                    A: Any, w: Any, y: Any, tau: Any) -> None:
    """Tau += (I - J^T (J J^T + damping I)^-1 J) (kq (q_d - q) - dq v): the posture term.

    The projector keeps the posture torque out of the tip's force (zero for a non-redundant
    arm away from singularities); damping [m^2] regularises the 3 x 3 inverse near them.
    A (3, 3), w (n,), y (3,) are scratch.
    """
    n = q.shape[0]
    for i in range(n):
        w[i] = kq[i] * (q_d[i] - q[i]) - dq[i] * v[i]
    for a in range(3):
        for b in range(3):
            acc = damping if a == b else 0.0
            for j in range(n):
                acc += J[a, j] * J[b, j]
            A[a, b] = acc
    det = (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
           - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
           + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))
    r0, r1, r2 = 0.0, 0.0, 0.0  # r = J w
    for j in range(n):
        r0 += J[0, j] * w[j]
        r1 += J[1, j] * w[j]
        r2 += J[2, j] * w[j]
    # y = A^-1 r (Cramer's rule; A is symmetric positive definite)
    y[0] = (r0 * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
            - A[0, 1] * (r1 * A[2, 2] - A[1, 2] * r2)
            + A[0, 2] * (r1 * A[2, 1] - A[1, 1] * r2)) / det
    y[1] = (A[0, 0] * (r1 * A[2, 2] - A[1, 2] * r2)
            - r0 * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
            + A[0, 2] * (A[1, 0] * r2 - r1 * A[2, 0])) / det
    y[2] = (A[0, 0] * (A[1, 1] * r2 - r1 * A[2, 1])
            - A[0, 1] * (A[1, 0] * r2 - r1 * A[2, 0])
            + r0 * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])) / det
    for j in range(n):
        tau[j] += w[j] - (J[0, j] * y[0] + J[1, j] * y[1] + J[2, j] * y[2])


def compile_law(law: Any) -> Any:
    """``law`` compiled with numba, the compiled kernels and the helpers above as globals.

    A law of pegasus (a function of a file in `_numba_cache.LAW_FILES`: the impedance,
    admittance and parallel baselines) is cached on disk, and so is the sample loop made
    for it (`kernels.samples_loop`). A user's law is compiled in memory: the disk cache
    would key it by its file's stamp, which does not cover the pegasus kernels compiled
    into it, and its loop by argument types, which another law may share.
    """
    key = law.__module__ + "." + law.__name__
    fn = _COMPILED.get(key)
    if fn is not None:
        return fn
    import numba

    from pegasus.integration import _numba_cache
    from pegasus.integration.kernels import _compiled_kernels, mark_cached_law

    if not _ENV:
        kern = _compiled_kernels()
        _ENV.update(globals())
        _ENV.update({name: kern[name] for name in _KERNEL_DEPS})
        for name in _HELPERS:
            src = globals()[name]
            _ENV[name] = numba.njit(nogil=True)(
                types.FunctionType(src.__code__, _ENV, name))
    env = dict(_ENV)
    env.update({k: v for k, v in law.__globals__.items() if k not in env})
    env.update({public: _ENV[name] for public, name in _PUBLIC.items()
                if law.__globals__.get(public) is globals()[name]})  # imported helpers only
    cache = _numba_cache.cache_ok(Path(law.__code__.co_filename))  # False: not pegasus'
    fn = numba.njit(nogil=True, cache=cache)(types.FunctionType(law.__code__, env, law.__name__))
    fn.__doc__ = law.__doc__
    if cache:
        mark_cached_law(fn)
    _COMPILED[key] = fn
    return fn


def packed_model(robot: Any) -> Any:
    """The robot packed for the kernels (`PlantArrays`), or a `ParameterError` if it cannot be."""
    from pegasus.integration.kernel_params import _kernel_params
    from pegasus.integration.plant import _Plant

    P = _kernel_params(_Plant(robot, None, None, None, None))
    if P is None:
        raise ParameterError(
            "this robot's joints are outside what the compiled kernels implement (revolute "
            "or prismatic on one axis each); the task-space controllers need them for J(q), G(q)"
        )
    return P


def nonneg(name: str, value: float) -> float:
    """``value`` as a float if finite and >= 0, else a `ParameterError` naming ``name``."""
    v = float(value)
    if not math.isfinite(v) or v < 0:
        raise ParameterError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def positive(name: str, value: float) -> float:
    """``value`` as a float if finite and > 0, else a `ParameterError` naming ``name``."""
    v = nonneg(name, value)
    if v <= 0:
        raise ParameterError(f"{name} must be > 0, got {value!r}")
    return v


def per_joint(name: str, value: float | Sequence[float], n: int) -> FloatArray:
    """A per-joint gain (one value or n) >= 0 as an array (n,)."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ParameterError(
            f"{name} must be one finite value >= 0 or one per joint ({n}), got "
            f"{np.asarray(value).tolist()}")
    return np.array(arr)


def unit_normal(normal: Any) -> FloatArray:
    """The wall normal as a unit vector (3,)."""
    nv = np.asarray(normal, dtype=float).reshape(3)
    return np.array(nv / np.linalg.norm(nv))


class TaskSpaceController:
    """Mixin of the three task-space baselines: the velocity estimate restarts at `reset`.

    The law's state starts [q_prev = measured q, v_hat = 0, law's own entries...], as
    `pegasus.observer.velocity.FilteredDifferentiator` starts.
    """

    n: int
    state: FloatArray
    initial_state: FloatArray

    def reset(self, measurement: Any) -> None:
        """Restore the initial state with q_prev = the first measured q."""
        self.state[:] = self.initial_state
        self.state[: self.n] = np.asarray(measurement.q, dtype=float)


def scratch(n: int) -> dict[str, FloatArray]:
    """The scratch arrays every task-space law's parameters carry (see `_task_terms`)."""
    return dict(qu=np.zeros(n), zero=np.zeros(n), hu=np.zeros(n), tip=np.zeros(3),
                Ju=np.zeros((3, n)), J=np.zeros((3, n)), g=np.zeros(n), v=np.zeros(n),
                xdot=np.zeros(3), f=np.zeros(3), A=np.zeros((3, 3)), w=np.zeros(n),
                y=np.zeros(3))



def check_mode(mode: str, bandwidth: float) -> bool:
    """True for "output" (filtered difference of q), False for "full" (true velocity)."""
    if mode not in ("full", "output"):
        raise ParameterError(f"mode must be 'full' or 'output', got {mode!r}")
    positive("velocity_bandwidth [rad/s]", bandwidth)
    return mode == "output"
