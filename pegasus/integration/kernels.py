"""The compiled path: plant and integrator as scalar-loop kernels that numba compiles.

What: the plant's right-hand side of eqs 1-6 (`pegasus.integration.plant` for the
equations), one Dormand-Prince 5(4) step (`pegasus.integration.dopri`) and the integration of
one control interval with its accept/reject, velocity-reversal and wall-crossing logic
(`_k_advance`, the same step logic as the Python loop of `pegasus.simulator.simulate`), for
method "compiled". The rigid-body dynamics are Featherstone's articulated-body algorithm on
the chain extracted from the Pinocchio model (revolute and prismatic joints, Pinocchio's
spatial conventions: motion [v; w], force [f; n]). Units as everywhere: SI, rad, world axes.

Why: a Python-level right-hand side costs ~100 us (Pinocchio calls and small numpy arrays,
~17 calls per control sample); here the whole control interval is one call.

How: every function here is also valid (slow) Python; `_compiled()`
(`pegasus.integration.kernel_build`) imports numba on first
use (never at ``import pegasus``), replaces these module globals by their ``numba.njit(
cache=True, _nrt=False)`` versions (cached on disk in ``$PEGASUS_CACHE_DIR/numba``, see
`pegasus.integration._numba_cache`; no reference
counting, since nothing here allocates) and keeps the Python ones under ``name + "_py"`` in
`_KERNELS`. The kernels read the plant's parameters from the tuple P that
`pegasus.integration.kernel_params._kernel_params` packs (its docstring gives the layout).
When P carries a generated chain function (`pegasus.integration.codegen`, P.generated), the
right-hand side and the sample information call it by address (`_call_chain`) for the
kinematics, the wall and the articulated-body algorithm; the recursive kernels below are the
generic path and the controller's model. `tests/test_fast_path.py` and
`tests/test_codegen.py` check both against Pinocchio and the reference integrator.
"""

from __future__ import annotations

import importlib
import math
from typing import Any

from pegasus.control.compiled import Sample

# the kernels of the other files, re-exported: `_compiled` compiles every name in
# `_KERNEL_NAMES` from this module's globals (and rebinds it in every kernel module)
from pegasus.integration.kernels_laws import (  # noqa: F401
    _k_attenuator,
    _k_ct,
    _k_dahl_estimate,
    _k_estimate,
    _k_filtered_difference,
    _k_force_feedforward,
    _k_force_set_point,
    _k_model_terms,
    _k_pd,
    _k_sign,
    _k_smc,
)
from pegasus.integration.kernels_rigid_body import (  # noqa: F401
    _k_aba,
    _k_base_acceleration,
    _k_bodies,
    _k_contact_u,
    _k_crba,
    _k_fk,
    _k_nle,
    _k_rot,
    _k_tip,
    _k_tip_jacobian,
)
from pegasus.integration.kernels_sensor import _k_force_sensor  # noqa: F401
from pegasus.integration.kernels_spatial import (  # noqa: F401
    _dot,
    _k_add_congruence,
    _k_force_act,
    _k_motion_inv,
    _k_rot_block,
    _mm_into,
    _mtv_into,
    _mv_into,
)
from pegasus.integration.layouts import (
    FORCE,
    GAP,
    MODE,
    MODE_DYNAMICS,
    MODE_SAMPLE_INFO,
    REJECTED_STEPS,
    RHS_EVALUATIONS,
    SAMPLE_INFO_SIZE,
    STEPS,
    TIP,
    VELOCITY_REVERSALS,
)
from pegasus.integration.tableau import _B, _C, _DP_A, _E

_ST_DONE, _ST_CROSS, _ST_UNDERFLOW, _ST_NONFINITE, _ST_SPEED, _ST_BUDGET = 0, 1, 2, 3, 4, 5
_ST_SLICE = 6  # max_steps accepted/rejected steps done: return so Python can check the clock
# `_k_samples` only: every sample done / non-finite torque at sample k / paused at a sample
# boundary (max_steps done or the output arrays full) so Python can check the clock
_ST_ALL_SAMPLES, _ST_TORQUE, _ST_PAUSE = 7, 8, 9


def _k_rhs(P: Any, t: float, y: Any, tau: Any, out: Any) -> None:
    """The plant's right-hand side (same equations as `_Plant.rhs`) into ``out``."""
    qu, vu, tm, dz, au, tauu = P.q_urdf, P.v_urdf, P.tau_total, P.z_rate, P.a_urdf, P.tau_urdf
    n = qu.shape[0]
    for m in range(n):
        tm[m] = tau[m]
        dz[m] = 0.0
    if P.has_w1:
        for m in range(n):
            tm[m] += P.w1_amplitude[m] * math.sin(P.w1_omega[m] * t + P.w1_phase[m]) \
                + P.w1_offset[m]
    if P.has_friction:
        for m in range(n):
            vm = y[n + m]
            tm[m] -= P.sigma0[m] * vm + y[2 * n + m]
            dz[m] = P.sigma1[m] * vm - P.sigma1_fc[m] * abs(vm) * y[2 * n + m]
        if P.has_w2:
            for m in range(n):
                dz[m] += P.w2_amplitude[m] * math.sin(P.w2_omega[m] * t + P.w2_phase[m]) \
                    + P.w2_offset[m]
    if P.identity:
        for m in range(n):
            qu[m] = y[m]
            vu[m] = y[n + m]
            tauu[m] = tm[m]
    else:
        _mv_into(P.T, y[0:n], qu)
        _mv_into(P.T, y[n : 2 * n], vu)
        _mv_into(P.T_inv_T, tm, tauu)
    if P.generated:
        # the chain's generated kinematics, contact and ABA (`pegasus.integration.codegen`)
        mode = P.chain_mode
        mode[MODE] = MODE_DYNAMICS
        _call_chain(P.chain_address, qu, vu, tauu, P.chain_constants, mode, au,
                    P.sample_info)  # info: scratch here
    else:
        _k_fk(P, qu)
        if P.has_wall:
            _k_contact_u(P, qu, vu, tauu)
        _k_aba(P, qu, vu, tauu, au)
    for m in range(n):
        out[m] = y[n + m]
        out[2 * n + m] = dz[m]
    if P.identity:
        for m in range(n):
            out[n + m] = au[m]
    else:
        _mv_into(P.T_inv, au, out[n : 2 * n])


def _k_sample_info(P: Any, y: Any, out: Any) -> None:
    """The sample information at the state y into out (`pegasus.integration.layouts`)."""
    qu, vu, tc = P.q_urdf, P.v_urdf, P.tau_contact
    n = qu.shape[0]
    if P.identity:
        for m in range(n):
            qu[m] = y[m]
            vu[m] = y[n + m]
    else:
        _mv_into(P.T, y[0:n], qu)
        _mv_into(P.T, y[n : 2 * n], vu)
    if P.generated:
        mode = P.chain_mode
        mode[MODE] = MODE_SAMPLE_INFO
        _call_chain(P.chain_address, qu, vu, tc, P.chain_constants, mode, P.a_urdf, out)
        g, F = out[GAP], out[FORCE]
    else:
        _k_fk(P, qu)
        for m in range(n):
            tc[m] = 0.0
        g, F = _k_contact_u(P, qu, vu, tc)
        _k_tip(P, out[TIP : TIP + 3])
    out[GAP] = g if P.has_wall else math.inf
    out[FORCE] = F if P.has_wall else 0.0


def _k_gap(P: Any, y: Any) -> float:
    info = P.sample_info
    _k_sample_info(P, y, info)
    return float(info[GAP])


def _k_dp(P: Any, t: float, y: Any, f0: Any, h: float, tau: Any, rtol: float, atol: float,
          ynew: Any, fnew: Any, K: Any) -> float:
    """One Dormand-Prince 5(4) step into ynew, fnew; returns the scaled error norm."""
    N = y.shape[0]
    for m in range(N):
        K[0, m] = f0[m]
    yi = P.stage_state
    for i in range(1, 7):
        for m in range(N):
            s = 0.0
            for j in range(i):
                s += _DP_A[i, j] * K[j, m]
            yi[m] = y[m] + h * s
        _k_rhs(P, t + _C[i] * h, yi, tau, K[i])
    acc = 0.0
    for m in range(N):
        s = 0.0
        e = 0.0
        for j in range(7):
            s += _B[j] * K[j, m]
            e += _E[j] * K[j, m]
        yn = y[m] + h * s
        ynew[m] = yn
        sc = atol + rtol * max(abs(y[m]), abs(yn))
        r = h * e / sc
        acc += r * r
        fnew[m] = K[6, m]
    return math.sqrt(acc / N)


def _hermite_root(p0: float, p1: float, m0: float, m1: float) -> float:
    """Smallest root in (0, 1) of the cubic Hermite p(s) with p(0)=p0, p(1)=p1 (p0 p1 < 0)."""
    c3 = 2 * p0 + m0 - 2 * p1 + m1
    c2 = -3 * p0 - 2 * m0 + 3 * p1 - m1
    lo = 0.0
    flo = p0
    hi = 1.0
    # the first sign change on a 16-point grid, then bisection to ~1e-16
    for k in range(1, 17):
        s = k / 16.0
        fs = ((c3 * s + c2) * s + m0) * s + p0
        if fs == 0.0:
            return s
        if (fs > 0.0) != (flo > 0.0):
            hi = s
            break
        lo = s
        flo = fs
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        fm = ((c3 * mid + c2) * mid + m0) * mid + p0
        if (fm > 0.0) == (flo > 0.0):
            lo = mid
            flo = fm
        else:
            hi = mid
    return hi


def _k_reversal(y: Any, ynew: Any, f0: Any, fnew: Any, h: float, n: int) -> float:
    """Step length just past the earliest velocity reversal of a step, or -1 (none)."""
    best = 2.0
    for i in range(n):
        v0 = y[n + i]
        v1 = ynew[n + i]
        if (v0 > 0.0 and v1 < 0.0) or (v0 < 0.0 and v1 > 0.0):
            s = _hermite_root(v0, v1, h * f0[n + i], h * fnew[n + i])
            if 0.0 < s < best:
                best = s
    if best > 1.0:
        return -1.0
    return h * min(1.0, best * (1.0 + 1e-7) + 1e-12)


def _k_advance(P: Any, t: float, y: Any, f0: Any, h: float, h_max: float, t_next: float,
               tau: Any, rtol: float, atol: float, max_speed: float, in_contact: bool,
               max_gap: float, ctr: Any, max_evals: int, ws: Any, max_steps: int) -> Any:
    """Integrate from t towards t_next (same step logic as the Python loop of `simulate`).

    After ``max_steps`` steps (if >= 0) it returns _ST_SLICE with the state so far, so that
    the caller can check its wall-clock budget (numba code cannot read the clock).

    y and f0 are updated in place. Returns (status, t, h, g_end, h_step, max_gap, bad):
    for _ST_CROSS, y/f0 are the state at the start of the crossing step of length h_step
    whose end has gap g_end; for a failure, bad is the time of the offending state.
    ctr: the step counters (`pegasus.integration.layouts`: STEPS, ...), advanced here;
    ws: the step's scratch, a `StepWorkspace`.
    """
    n = y.shape[0] // 3
    has_wall, has_friction = P.has_wall, P.has_friction
    ynew, fnew, K = ws.y_new, ws.f_new, ws.stages
    retrying = False
    h_resume = h
    steps = 0
    while t < t_next - 1e-15:
        if max_steps >= 0 and steps >= max_steps and not retrying:
            return _ST_SLICE, t, h, 0.0, h, max_gap, t
        steps += 1
        h = min(h, h_max, t_next - t)
        if t_next - t - h < 1e-14:
            h = t_next - t
        err = _k_dp(P, t, y, f0, h, tau, rtol, atol, ynew, fnew, K)
        ctr[STEPS] += 1
        ctr[RHS_EVALUATIONS] += 6
        if not math.isfinite(err):
            err = 1e10
        if err > 1.0:
            ctr[REJECTED_STEPS] += 1
            if has_friction and not retrying:
                hk = _k_reversal(y, ynew, f0, fnew, h, n)
                if hk > 0.0:
                    h_resume = h - hk
                    h = hk
                    retrying = True
                    ctr[VELOCITY_REVERSALS] += 1
                    continue
            retrying = False
            h *= max(0.2, 0.9 * err**-0.2)
            if h < 1e-14:
                return _ST_UNDERFLOW, t, h, 0.0, h, max_gap, t
            st = _k_check(y, n, max_speed, ctr, max_evals)
            if st != _ST_DONE:
                return st, t, h, 0.0, h, max_gap, t
            continue
        st = _k_check(ynew, n, max_speed, ctr, max_evals)
        if st != _ST_DONE:
            return st, t, h, 0.0, h, max_gap, t + h
        if has_wall:
            g_new = _k_gap(P, ynew)
            crossed = (g_new > 0.0) if in_contact else (g_new < 0.0)
            if crossed:
                return _ST_CROSS, t, h, g_new, h, max_gap, t
            if not in_contact:
                max_gap = max(max_gap, g_new)
        t = t + h
        for m in range(y.shape[0]):
            y[m] = ynew[m]
            f0[m] = fnew[m]
        if retrying:
            h = max(h_resume, h)
        else:
            h *= min(5.0, max(0.2, 0.9 * max(err, 1e-10) ** -0.2))
        retrying = False
    return _ST_DONE, t, h, 0.0, h, max_gap, t


def _k_interval(P: Any, t: float, y: Any, f0: Any, h: float, h_max: float, t_next: float,
                tau: Any, rtol: float, atol: float, max_speed: float, in_contact: bool,
                max_gap: float, ctr: Any, max_evals: int, ws: Any, max_steps: int,
                sinfo: Any) -> Any:
    """One control interval for a controller in Python, in one call instead of three.

    The right-hand side at the sample into f0, `_k_advance`, and when that is done the sample
    information at the interval's end into sinfo. Returns what `_k_advance` returns.
    """
    _k_rhs(P, t, y, tau, f0)
    ctr[RHS_EVALUATIONS] += 1
    status, t_end, h_end, g_end, h_step, mg, t_bad = _k_advance(
        P, t, y, f0, h, h_max, t_next, tau, rtol, atol, max_speed, in_contact, max_gap, ctr,
        max_evals, ws, max_steps)
    if status == _ST_DONE:
        _k_sample_info(P, y, sinfo)
    return status, t_end, h_end, g_end, h_step, mg, t_bad


def _k_samples(lp: Any, ls: Any, tele: Any, P: Any, y: Any, f0: Any, sinfo: Any,
               tau: Any, qm: Any, t0: float, Ts: float, k: int, n_samples: int, t_end: float,
               h: float, h_max: float, rtol: float, atol: float, max_speed: float,
               in_contact: bool, max_gap: float, ctr: Any, max_evals: int, ws: Any,
               max_steps: int, noise: Any, has_noise: bool, fs_p: Any, fs_state: Any,
               fs_noise: Any, f_true: Any, f_meas: Any, out_t: Any, out_y: Any, out_tau: Any,
               out_info: Any, out_tele: Any, out_fm: Any) -> Any:
    """Control samples k, k+1, ... of the closed loop with a compiled law, in one call.

    The door of `pegasus.control.compiled`: the law ``_law(lp, ls, sample, tau)`` is a
    compiled (numba) function, lp its parameters (a named tuple), ls its state array, tele
    the array it leaves its telemetry in (length 0: none). ``_law`` is a global of this
    function: the paper's `_k_smc` here (so that this loop is cached on disk like every
    kernel), a user's law in the copy `samples_loop` makes. Per sample the same sequence
    as the Python loop of `simulate`: measure (q + w0 from ``noise[k]``; the contact force
    F n of the sample information into ``f_true`` and, through the force sensor
    `_k_force_sensor` (constants ``fs_p``, state ``fs_state``, noise ``fs_noise[k]``), into
    ``f_meas`` (3,), zeros without a sensor), the law into
    ``tau``, a record row (t, y, tau, sample info, telemetry, f_meas) into the ``out_*`` arrays,
    then the interval (`_k_interval`: the right-hand side at the sample, `_k_advance`,
    the sample information at its end). It returns to Python, which does the rest, when an
    interval needs it (a wall crossing to locate, a step-count slice, a failure: the status
    of `_k_advance` with k the interval's sample), when the torque is not finite
    (_ST_TORQUE, not recorded), after ``max_steps`` steps at a sample boundary or with the
    output arrays full (_ST_PAUSE, resume at k), or at the end (_ST_ALL_SAMPLES).

    Returns (status, k, t, h, g_end, h_step, max_gap, t_bad, rows written).
    """
    n = y.shape[0] // 3
    rows = 0
    cap = out_t.shape[0]
    steps0 = ctr[STEPS]
    t = t0
    while k <= n_samples:
        if rows >= cap or (max_steps >= 0 and ctr[STEPS] - steps0 >= max_steps):
            return _ST_PAUSE, k, t, h, 0.0, h, max_gap, t, rows
        t = t0 + k * Ts
        if k == n_samples and t_end - t < 1e-12:
            t = t_end
        for i in range(n):
            qm[i] = y[i] + noise[k, i] if has_noise else y[i]
        if fs_p.on:
            for m in range(3):
                f_true[m] = sinfo[FORCE] * P.wall_normal[m] if P.has_wall else 0.0
            _k_force_sensor(fs_p, fs_state, f_true, fs_noise[k] if fs_p.noisy else fs_noise[0],
                            f_meas)
        _law(lp, ls, Sample(t, qm, y[n : 2 * n], y[2 * n : 3 * n], f_meas, Ts), tau)
        for i in range(n):
            if not math.isfinite(tau[i]):
                return _ST_TORQUE, k, t, h, 0.0, h, max_gap, t, rows
        out_t[rows] = t
        for m in range(3 * n):
            out_y[rows, m] = y[m]
        for i in range(n):
            out_tau[rows, i] = tau[i]
        for m in range(SAMPLE_INFO_SIZE):
            out_info[rows, m] = sinfo[m]
        for m in range(tele.shape[0]):
            out_tele[rows, m] = tele[m]
        for m in range(3):
            out_fm[rows, m] = f_meas[m]
        rows += 1
        t_next = min(t0 + (k + 1) * Ts, t_end)
        if t_next <= t + 1e-15:
            return _ST_ALL_SAMPLES, k, t, h, 0.0, h, max_gap, t, rows
        status, t, h, g_end, h_c, mg, t_bad = _k_interval(
            P, t, y, f0, h, h_max, t_next, tau, rtol, atol, max_speed, in_contact, max_gap,
            ctr, max_evals, ws, max_steps, sinfo,
        )
        if not in_contact:
            max_gap = mg
        if status != _ST_DONE:
            return status, k, t, h, g_end, h_c, max_gap, t_bad, rows
        t = t_next
        k += 1
    return _ST_ALL_SAMPLES, k, t, h, 0.0, h, max_gap, t, rows


_law = _k_smc  # the law `_k_samples` calls (see `samples_loop`)


def _k_check(y: Any, n: int, max_speed: float, ctr: Any, max_evals: int) -> int:
    for m in range(y.shape[0]):
        if not math.isfinite(y[m]):
            return _ST_NONFINITE
    for m in range(n, 2 * n):
        if abs(y[m]) > max_speed:
            return _ST_SPEED
    if max_evals >= 0 and ctr[RHS_EVALUATIONS] > max_evals:
        return _ST_BUDGET
    return _ST_DONE


def _call_chain(addr: int, q: Any, v: Any, tau: Any, mf: Any, mode: Any, a: Any,
                info: Any) -> None:
    """Call the generated chain function at addr (`_compiled` puts numba's intrinsic here)."""
    raise RuntimeError("generated chain dynamics need the compiled kernels")



# the compilation of the kernels (`_compiled`, `_compiled_kernels`, `samples_loop`,
# `numba_available`, ...) lives in `pegasus.integration.kernel_build`; its names still
# import from here
_BUILD_NAMES = ("_KERNEL_NAMES", "_KERNELS", "_KERNEL_MODULES", "_INLINE", "_PYTHON_CALLED",
                "numba_available", "_no_nrt", "_compiled", "_PythonKernels", "_compiled_kernels",
                "_LOOPS", "_BUILTIN_LAWS", "_CACHED_LAWS", "mark_cached_law", "samples_loop")


def __getattr__(name: str) -> Any:
    if name in _BUILD_NAMES:
        return getattr(importlib.import_module("pegasus.integration.kernel_build"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
