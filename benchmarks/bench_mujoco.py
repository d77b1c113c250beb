"""(c) The paper's closed loop in MuJoCo vs pegasus, in the same run: wall times and results.

Run: python benchmarks/bench_mujoco.py [--repeat 5] [--duration 10] [--steps 1e-4 1e-3]
     [--controller compiled|python] [--rtol R --atol A]

Plant: benchmarks/pegasus_mjcf.py (Table 1 arm, relative hinges as urdf/pegasus.urdf, contacts
disabled), integrator implicitfast. Each MuJoCo step, in Python, between mj_step1 (kinematics
and velocities at the current state) and mj_step2 (accelerations and the implicitfast update):

* wall spring: site position p, F = k max(0, -n.(p - p_W)), tau_urdf += J_site^T (F n)
  (mj_jacSite);
* Dahl + viscous friction per PAPER joint: v = T^-1 v_urdf, tau -= sigma0 v + z, the Dahl state
  z advanced over the step with v held (exact solution of eq 3 for constant v);
* w1(t) (Table 2) and the controller's held torque, in paper coordinates;
* qfrc_applied = T^-T tau_paper + J^T f.

Controller: a fresh ``build(paper_scenario()).controller`` (SMC + H-inf, output feedback)
called at 1 kHz with a Measurement of MuJoCo's state in paper coordinates (q = T^-1 q_urdf),
torque held between samples (ZOH). The same controller code drives both loops: by default
pegasus's compiled law (`_SmcKernel`, what `simulate` runs), with ``--controller
python`` the SlidingModeController object. Pegasus: ``run_scenario(paper_scenario())``
(``--rtol``/``--atol`` change its tolerances), interleaved with the MuJoCo runs so machine
load hits both alike.

Why implicitfast and not RK4: the spring, friction, disturbance and control forces are applied
from Python through qfrc_applied, held over a step. With RK4 they would be frozen over the four
stages (no gain in order), the mj_step1/mj_step2 split (needed to read the kinematics of the
current state without a second forward pass) does not support RK4, and RK4 costs 4 forward
passes per step. implicitfast (here equal to semi-implicit Euler, as the model has no damping
or actuators) is one forward pass per step and symplectic for the held spring force, so the
wall neither gains nor loses energy numerically (rebounds are what the paper is about).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import pegasus_mjcf  # noqa: E402

from pegasus import IntegratorOptions  # noqa: E402
from pegasus.control.base import Measurement  # noqa: E402
from pegasus.control.compiled import Sample  # noqa: E402
from pegasus.dynamics import load_pegasus  # noqa: E402
from pegasus.integration.controller_params import _SmcKernel  # noqa: E402
from pegasus.metrics import REBOUND_THRESHOLD_M  # noqa: E402
from pegasus.scenario import build, paper_scenario, run_scenario  # noqa: E402


# ------------------------------------------------------------------------------ equivalence
def equivalence(samples: int = 200, seed: int = 0) -> dict[str, float]:
    """Max |difference| MuJoCo vs Pinocchio (URDF coordinates) at random states."""
    m = mujoco.MjModel.from_xml_string(pegasus_mjcf.pegasus_mjcf())
    d = mujoco.MjData(m)
    ru = load_pegasus().in_urdf_coordinates()
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "spring_tip")
    rng = np.random.default_rng(seed)
    M = np.zeros((3, 3))
    jac = np.zeros((3, 3))
    out = {"M": 0.0, "M_rel": 0.0, "bias": 0.0, "gravity": 0.0, "tip": 0.0, "jac": 0.0}
    for _ in range(samples):
        q = rng.uniform(-np.pi, np.pi, 3)
        v = rng.uniform(-5.0, 5.0, 3)
        d.qpos[:] = q
        d.qvel[:] = v
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)  # MuJoCo >= 3.3 signature (m, d, dst)
        mujoco.mj_jacSite(m, d, jac, None, sid)
        Mp = ru.mass_matrix(q)
        out["M"] = max(out["M"], float(np.abs(M - Mp).max()))
        out["M_rel"] = max(out["M_rel"], float(np.abs(M - Mp).max() / np.abs(Mp).max()))
        h = ru.nonlinear_effects(q, v)
        out["bias"] = max(out["bias"], float(np.abs(d.qfrc_bias - h).max()))
        out["tip"] = max(out["tip"], float(np.abs(d.site_xpos[sid] - ru.tip_position(q)).max()))
        out["jac"] = max(out["jac"], float(np.abs(jac - ru.tip_jacobian(q)).max()))
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        out["gravity"] = max(
            out["gravity"], float(np.abs(d.qfrc_bias - ru.gravity_torque(q)).max())
        )
    return out


# ------------------------------------------------------------------------------ closed loop
def run_mujoco(dt: float, duration: float, glue: str = "scalar",
               controller: str = "compiled") -> dict[str, Any]:
    """The paper's closed loop in MuJoCo at step dt [s]; returns timings and metrics.

    glue: "scalar" (per-step forces on Python floats) or "numpy" (on 3-vectors, ~1 us per op).
    controller: "compiled" (pegasus's compiled law, as pegasus runs it by default) or
    "python" (the SlidingModeController object).
    """
    t_build = time.perf_counter()
    setup = build(paper_scenario())
    ctrl = setup.controller
    wall, fr, w1 = setup.wall, setup.friction, setup.torque_disturbance
    sc = setup.scenario.simulation
    Ts = 1.0 / sc.control_rate_hz
    nsub = round(Ts / dt)
    if abs(nsub * dt - Ts) > 1e-12:
        raise SystemExit(f"step {dt} does not divide the control period {Ts}")
    n_samples = round(duration / Ts)
    m = mujoco.MjModel.from_xml_string(pegasus_mjcf.pegasus_mjcf(dt, "implicitfast"))
    d = mujoco.MjData(m)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "spring_tip")
    cm = setup.robot.coordinates
    T, Tinv, TinvT = cm.T, cm.T_inv, np.ascontiguousarray(cm.T_inv.T)
    s0 = np.asarray(fr.sigma0)
    fc = np.asarray(fr.coulomb)
    s1_fc_dt = np.asarray(fr.sigma1) / fc * dt
    wn, wp, k = wall.n, wall.p, wall.stiffness
    a1, om1, ph1, off1 = (np.asarray(x) for x in (w1.amplitude, w1.omega, w1.phase, w1.offset))
    jac = np.zeros((3, 3))
    d.qpos[:] = T @ setup.q0
    d.qvel[:] = T @ setup.v0
    z = np.zeros(3)
    t_s = np.empty(n_samples + 1)
    q_s = np.empty((n_samples + 1, 3))
    F_s = np.empty(n_samples + 1)
    events: list[tuple[str, float]] = []
    max_gap_after: list[float] = []  # per release
    g_prev = None
    F_peak = 0.0
    tau = np.zeros(3)
    build_time = time.perf_counter() - t_build

    if glue == "scalar":  # the same arithmetic on Python floats (3 joints written out)
        (A00, A01, A02), (A10, A11, A12), (A20, A21, A22) = Tinv.tolist()
        (B00, B01, B02), (B10, B11, B12), (B20, B21, B22) = TinvT.tolist()
        n0, n1, n2 = wn.tolist()
        p0, p1, p2 = wp.tolist()
        (c0, c1, c2), (fc0, fc1, fc2), (r0, r1, r2) = s0.tolist(), fc.tolist(), s1_fc_dt.tolist()
        (wa0, wa1, wa2), (wo0, wo1, wo2) = a1.tolist(), om1.tolist()
        (wph0, wph1, wph2), (wf0, wf1, wf2) = ph1.tolist(), off1.tolist()
        z0 = z1 = z2 = 0.0
        u0 = u1 = u2 = 0.0
        site_xpos, qvel, qfrc = d.site_xpos, d.qvel, d.qfrc_applied
        exp, sin = math.exp, math.sin

    t0 = time.perf_counter()
    step = 0
    for kk in range(n_samples + 1):
        for j in range(nsub):
            t = step * dt
            mujoco.mj_step1(m, d)
            if glue == "scalar":
                x0, x1, x2 = site_xpos[sid].tolist()
                g = n0 * (x0 - p0) + n1 * (x1 - p1) + n2 * (x2 - p2)
                u0, u1, u2 = qvel.tolist()
            else:
                g = float(wn @ (d.site_xpos[sid] - wp))
            F = -k * g if g < 0.0 else 0.0
            vp = Tinv @ d.qvel if glue != "scalar" or j == 0 else None
            if j == 0:  # control sample: measure, compute, hold
                zc = np.array([z0, z1, z2]) if glue == "scalar" else z.copy()
                meas = Measurement(t, Tinv @ d.qpos, vp, zc, F * wn, Ts)
                if kk == 0:
                    ctrl.reset(meas)
                    ck = _SmcKernel.pack(ctrl) if controller == "compiled" else None
                if ck is not None:
                    vm = meas.q if meas.v is None else meas.v  # output mode: v unread
                    ck.step(Sample(t, meas.q, vm, meas.friction_state, F, Ts))
                    tau = ck.u
                else:
                    tau = np.asarray(ctrl.torque(meas), dtype=float)
                tau0, tau1, tau2 = tau.tolist()
                t_s[kk] = t
                q_s[kk] = meas.q
                F_s[kk] = F
                if kk == n_samples:
                    break
            # events (onset/release located by linear interpolation of the gap)
            if g_prev is not None:
                if g_prev >= 0.0 > g or g_prev < 0.0 <= g:
                    tc = t - dt + dt * g_prev / (g_prev - g)
                    kind = "onset" if g < 0.0 else "release"
                    events.append((kind, tc))
                    if kind == "release":
                        max_gap_after.append(g)
                elif g >= 0.0 and max_gap_after and events[-1][0] == "release":
                    max_gap_after[-1] = max(max_gap_after[-1], g)
            g_prev = g
            if F > F_peak:
                F_peak = F
            if glue == "scalar":
                v0 = A00 * u0 + A01 * u1 + A02 * u2
                v1 = A10 * u0 + A11 * u1 + A12 * u2
                v2 = A20 * u0 + A21 * u1 + A22 * u2
                e0 = tau0 + wa0 * sin(wo0 * t + wph0) + wf0 - c0 * v0 - z0
                e1 = tau1 + wa1 * sin(wo1 * t + wph1) + wf1 - c1 * v1 - z1
                e2 = tau2 + wa2 * sin(wo2 * t + wph2) + wf2 - c2 * v2 - z2
                qf0 = B00 * e0 + B01 * e1 + B02 * e2
                qf1 = B10 * e0 + B11 * e1 + B12 * e2
                qf2 = B20 * e0 + B21 * e1 + B22 * e2
                if F > 0.0:
                    mujoco.mj_jacSite(m, d, jac, None, sid)
                    (J00, J01, J02), (J10, J11, J12), (J20, J21, J22) = jac.tolist()
                    f0, f1, f2 = F * n0, F * n1, F * n2
                    qf0 += J00 * f0 + J10 * f1 + J20 * f2
                    qf1 += J01 * f0 + J11 * f1 + J21 * f2
                    qf2 += J02 * f0 + J12 * f1 + J22 * f2
                qfrc[:] = (qf0, qf1, qf2)
                # Dahl, exact for v held: z -> Fc sgn(v) + (z - Fc sgn(v)) exp(-s1 |v| dt / Fc)
                if v0 != 0.0:
                    zi = fc0 if v0 > 0.0 else -fc0
                    z0 = zi + (z0 - zi) * exp(-r0 * abs(v0))
                if v1 != 0.0:
                    zi = fc1 if v1 > 0.0 else -fc1
                    z1 = zi + (z1 - zi) * exp(-r1 * abs(v1))
                if v2 != 0.0:
                    zi = fc2 if v2 > 0.0 else -fc2
                    z2 = zi + (z2 - zi) * exp(-r2 * abs(v2))
            else:
                tp = tau + a1 * np.sin(om1 * t + ph1) + off1 - s0 * vp - z
                qf = TinvT @ tp
                if F > 0.0:
                    mujoco.mj_jacSite(m, d, jac, None, sid)
                    qf += jac.T @ (F * wn)
                d.qfrc_applied[:] = qf
                zinf = fc * np.sign(vp)
                z = zinf + (z - zinf) * np.exp(-s1_fc_dt * np.abs(vp))
            mujoco.mj_step2(m, d)
            step += 1
    wall_time = time.perf_counter() - t0

    tail = t_s >= t_s[-1] - sc.metrics_window_s - 1e-12
    onsets = [tc for kind, tc in events if kind == "onset"]
    return {
        "dt": dt,
        "build_s": build_time,
        "wall_s": wall_time,
        "steps": step,
        "contacts": len(onsets),
        "first_impact_time_s": onsets[0] if onsets else None,
        "rebounds": sum(1 for gmax in max_gap_after if gmax > REBOUND_THRESHOLD_M),
        "final_force_N": float(F_s[tail].mean()),
        "final_force_last_N": float(F_s[-1]),
        "peak_force_N": float(F_s.max()),  # at control samples, as pegasus's record
        "peak_force_steps_N": F_peak,  # over every MuJoCo step
        "joint_error_deg": np.degrees(np.abs(q_s[tail] - setup.q_d).max(axis=0)).tolist(),
        "q_final": q_s[-1].copy(),
    }


def run_pegasus(duration: float, controller: str = "compiled", rtol: float | None = None,
                atol: float | None = None) -> dict[str, Any]:
    """pegasus's own simulation of the paper scenario via run_scenario."""
    t0 = time.perf_counter()
    sim = paper_scenario().simulation
    opts = IntegratorOptions(rtol=rtol or sim.rtol, atol=atol or sim.atol,
                             compiled_controller=controller == "compiled")
    r = run_scenario(paper_scenario(), duration=duration, options=opts)
    total = time.perf_counter() - t0
    mt = r.metrics
    return {
        "wall_s": r.result.wall_time,  # simulate() only, as timed by pegasus
        "total_s": total,  # run_scenario: build (H-inf synthesis) + simulate + metrics
        "contacts": mt["contacts"],
        "first_impact_time_s": mt["first_impact_time_s"],
        "rebounds": mt["rebounds"],
        "final_force_N": mt["final_force_N"],
        "final_force_last_N": float(r.result.contact_force[-1]),
        "peak_force_N": mt["peak_force_N"],
        "joint_error_deg": mt["joint_error_deg"],
        "q_final": r.result.q[-1].copy(),
        "rhs": r.result.info.get("rhs_evaluations"),
        "method": r.result.info.get("method"),
    }


def mujoco_alone(dt: float, duration: float) -> tuple[float, float]:
    """Wall time of zero-torque MuJoCo stepping: a Python loop of mj_step, and one C call."""
    m = mujoco.MjModel.from_xml_string(pegasus_mjcf.pegasus_mjcf(dt, "implicitfast"))
    d = mujoco.MjData(m)
    d.qpos[:] = [0.3927, 0.7854, 0.0]
    n = round(duration / dt)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    loop = time.perf_counter() - t0
    mujoco.mj_resetData(m, d)
    d.qpos[:] = [0.3927, 0.7854, 0.0]
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=n)
    return loop, time.perf_counter() - t0


def _fmt(r: dict[str, Any]) -> str:
    je = ", ".join(f"{x:.4f}" for x in r["joint_error_deg"])
    fi = r["first_impact_time_s"]
    return (
        f"final force {r['final_force_N']:.4f} N (last sample {r['final_force_last_N']:.4f} N), "
        f"peak {r['peak_force_N']:.3f} N (at samples), contacts {r['contacts']}, "
        f"rebounds {r['rebounds']}, "
        f"first impact {'-' if fi is None else f'{fi:.6f}'} s, joint errors [{je}] deg"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--steps", type=float, nargs="+", default=[1e-4, 1e-3])
    ap.add_argument("--glue", choices=("scalar", "numpy"), default="scalar",
                    help="per-step force code on Python floats or on numpy 3-vectors")
    ap.add_argument("--controller", choices=("compiled", "python"), default="compiled",
                    help="the controller in both loops: pegasus's compiled law or the Python "
                         "SlidingModeController object")
    ap.add_argument("--rtol", type=float, default=None,
                    help="pegasus's integrator rtol (default: the scenario's, 1e-8)")
    ap.add_argument("--atol", type=float, default=None,
                    help="pegasus's integrator atol (default: the scenario's, 1e-10)")
    a = ap.parse_args()
    cmd = (f"python benchmarks/bench_mujoco.py --repeat {a.repeat} --duration {a.duration} "
           f"--steps {' '.join(repr(s) for s in a.steps)} --glue {a.glue} "
           f"--controller {a.controller}"
           + (f" --rtol {a.rtol:g}" if a.rtol else "") + (f" --atol {a.atol:g}" if a.atol else ""))
    print(f"command: {cmd}")
    print(f"mujoco {mujoco.__version__}, integrator implicitfast, contacts disabled, glue "
          f"{a.glue}, controller {a.controller} in both loops")

    eq = equivalence()
    print("equivalence MuJoCo vs pegasus (URDF coordinates, 200 random states), max |diff|:")
    print(f"  M(q) {eq['M']:.3e} kg m^2 (relative {eq['M_rel']:.3e}), bias C v + G "
          f"{eq['bias']:.3e} N m, gravity {eq['gravity']:.3e} N m, tip {eq['tip']:.3e} m, "
          f"tip Jacobian {eq['jac']:.3e} m")

    run_pegasus(0.01, a.controller, a.rtol, a.atol)  # warm-up: numba cache load / JIT
    for dt in a.steps:
        run_mujoco(dt, 0.01, a.glue, a.controller)
    peg: list[dict[str, Any]] = []
    mj: dict[float, list[dict[str, Any]]] = {dt: [] for dt in a.steps}
    for i in range(a.repeat):
        peg.append(run_pegasus(a.duration, a.controller, a.rtol, a.atol))
        for dt in a.steps:
            mj[dt].append(run_mujoco(dt, a.duration, a.glue, a.controller))
        print(f"  repeat {i + 1}: pegasus {peg[-1]['wall_s']:.3f} s, " + ", ".join(
            f"mujoco {dt:g} {mj[dt][-1]['wall_s']:.3f} s" for dt in a.steps), flush=True)

    wp = statistics.median(r["wall_s"] for r in peg)
    wpt = statistics.median(r["total_s"] for r in peg)
    print(f"\npegasus ({peg[-1]['method']}, {peg[-1]['rhs']} RHS): simulate median {wp:.3f} s "
          f"({a.duration / wp:.2f}x RT), run_scenario incl. build {wpt:.3f} s; runs "
          f"{[round(r['wall_s'], 3) for r in peg]}")
    print(f"  {_fmt(peg[-1])}")
    for dt in a.steps:
        w = statistics.median(r["wall_s"] for r in mj[dt])
        wb = statistics.median(r["build_s"] for r in mj[dt])
        r = mj[dt][-1]
        print(f"mujoco dt={dt:g} ({r['steps']} steps): loop median {w:.3f} s "
              f"({a.duration / w:.2f}x RT, {1e6 * w / r['steps']:.1f} us/step incl. controller), "
              f"build {wb:.3f} s; runs {[round(x['wall_s'], 3) for x in mj[dt]]}")
        print(f"  ratio pegasus / mujoco-{dt:g}: {wp / w:.2f} (simulate vs loop), "
              f"{wpt / (w + wb):.2f} (incl. build)")
        print(f"  {_fmt(r)}; peak over all steps {r['peak_force_steps_N']:.3f} N")
        p = peg[-1]
        dje = np.abs(np.subtract(r["joint_error_deg"], p["joint_error_deg"]))
        dfi = (math.nan if r["first_impact_time_s"] is None or p["first_impact_time_s"] is None
               else r["first_impact_time_s"] - p["first_impact_time_s"])
        dq = np.degrees(np.abs(r["q_final"] - p["q_final"])).max()
        print(f"  vs pegasus: final force {r['final_force_N'] - p['final_force_N']:+.4f} N, "
              f"peak {r['peak_force_N'] - p['peak_force_N']:+.3f} N, first impact "
              f"{dfi:+.2e} s, rebounds {r['rebounds'] - p['rebounds']:+d}, joint errors "
              f"max |diff| {dje.max():.4f} deg, final q max |diff| {dq:.4f} deg")

    for dt in a.steps:
        loops, calls = zip(*(mujoco_alone(dt, a.duration) for _ in range(a.repeat)), strict=True)
        lw, cw = statistics.median(loops), statistics.median(calls)
        n = round(a.duration / dt)
        print(f"mujoco alone dt={dt:g}, zero torque, {n} steps: Python loop of mj_step "
              f"{lw:.3f} s ({a.duration / lw:.0f}x RT, {1e6 * lw / n:.2f} us/step); "
              f"mj_step(nstep) {cw:.3f} s ({a.duration / cw:.0f}x RT)")


if __name__ == "__main__":
    main()
