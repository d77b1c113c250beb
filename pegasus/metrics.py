"""Figures of merit of a simulation result: contacts, rebounds, impact, forces.

Definitions:

* contacts: the number of contact onsets, plus one if the run starts in contact
  (``simulate(..., allow_initial_penetration=True)``): that initial contact is the first.
* rebounds: releases after the first contact whose separation reaches more than
  ``rebound_threshold`` (default 1e-6 m = 1 um) before the next onset or the end of the run,
  so numerical grazing at the wall does not count.
* first_impact_time_s: time of the first onset (None if no contact); the start time if the
  run starts in contact.
* impact_velocity_m_s: approach speed -n . v_tip at the first onset [m/s]; None if the run
  starts in contact (there is no impact to measure).
* initial_contact: True if the run starts with the tip inside the wall.
* peak_force_N: the largest wall force over the run [N].
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from pegasus.simulation_result import SimulationResult

REBOUND_THRESHOLD_M = 1e-6
FloatArray = NDArray[np.float64]


def count_rebounds(result: SimulationResult, threshold: float = REBOUND_THRESHOLD_M) -> int:
    """Releases that separate by more than ``threshold`` [m] before the next onset."""
    return sum(
        1
        for e in result.events
        if e.kind == "release" and (np.isnan(e.max_gap_after) or e.max_gap_after > threshold)
    )


def basic_metrics(
    result: SimulationResult, rebound_threshold: float = REBOUND_THRESHOLD_M
) -> dict[str, Any]:
    """Contacts, rebounds, first impact, peak force and run statistics (JSON-ready)."""
    onsets = result.onsets
    first = onsets[0] if onsets else None
    F = result.contact_force
    initial = bool(result.info.get("initial_contact", False))
    if initial:
        first_time: float | None = float(result.t[0]) if len(result.t) else None
        impact_v: float | None = None
    else:
        first_time = None if first is None else float(first.time)
        impact_v = None if first is None else float(-first.normal_velocity)
    return {
        "contacts": len(onsets) + int(initial),
        "rebounds": count_rebounds(result, rebound_threshold),
        "first_impact_time_s": first_time,
        "impact_velocity_m_s": impact_v,
        "initial_contact": initial,
        "peak_force_N": float(F.max()) if F.size else 0.0,
        "duration_s": result.duration,
        "control_rate_hz": float(result.control_rate),
        "wall_time_s": result.wall_time,
        "real_time_factor": result.real_time_factor,
        "compile_time_s": float(result.info.get("compile_time_s", 0.0)),
        "rhs_evaluations": int(result.info.get("rhs_evaluations", 0)),
        "status": result.status,
    }


def settling_time(result: SimulationResult, force_ref: float, band: float) -> float | None:
    """Earliest time [s] after which |F - F_d| <= band [N] for the rest of the run.

    None if the force is outside the band at the end of the run.
    """
    err = np.abs(result.contact_force - force_ref)
    outside = np.nonzero(err > band)[0]
    if outside.size == 0:
        return float(result.t[0])
    last = int(outside[-1])
    if last == len(err) - 1:
        return None
    return float(result.t[last + 1])


def closed_loop_metrics(
    result: SimulationResult,
    q_d: np.ndarray,
    force_ref: float,
    *,
    window: float = 1.0,
    settling_band: float = 0.5,
) -> dict[str, Any]:
    """`basic_metrics` plus the regulation figures of a closed-loop run.

    * final_force_N: mean wall force over the last ``window`` seconds [N].
    * force_error_N: final_force_N - F_d [N].
    * joint_error_rad: per joint, max |q - q_d| over the last ``window`` seconds [rad].
    * settling_time_s: see `settling_time` (band ``settling_band`` N, default 0.5 N = 2 % of
      the paper's 25 N).
    """
    out = basic_metrics(result)
    tail = result.t >= result.t[-1] - window - 1e-12
    F = result.contact_force[tail]
    final = float(F.mean()) if F.size else float("nan")
    out.update(
        {
            "force_ref_N": float(force_ref),
            "final_force_N": final,
            "force_error_N": final - float(force_ref),
            "force_ripple_N": [float(F.min()), float(F.max())] if F.size else None,
            "joint_error_rad": np.abs(result.q[tail] - q_d).max(axis=0).tolist(),
            "joint_error_deg": np.degrees(np.abs(result.q[tail] - q_d).max(axis=0)).tolist(),
            "settling_time_s": settling_time(result, force_ref, settling_band),
        }
    )
    return out


# ------------------------------------------------------------------------------ rebound study
#: Metrics of `rebound_metrics` that depend on the machine, not on the run (left out of
#: reproducible tables such as sweep results).
TIMING_KEYS = ("wall_time_s", "real_time_factor", "compile_time_s")


def permanent_contact_time(result: SimulationResult) -> float | None:
    """Time [s] of the last contact onset if the tip is in contact at the end, else None."""
    if not result.events or result.events[-1].kind != "onset":
        return None
    return float(result.events[-1].time)


def torque_chatter_rms(result: SimulationResult, t_from: float | None = None) -> FloatArray:
    """RMS over control samples of the torque's sample-to-sample change, per joint [N m].

    Uses the rows where ``is_sample`` is True (event rows repeat the held torque); with
    ``t_from`` only samples at t >= t_from count. Zeros if fewer than two samples.
    """
    keep = result.is_sample.copy()
    if t_from is not None:
        keep &= result.t >= t_from - 1e-12
    tau = result.tau[keep]
    if len(tau) < 2:
        return np.zeros(result.tau.shape[1])
    d = np.diff(tau, axis=0)
    return np.asarray(np.sqrt(np.mean(d * d, axis=0)))


def dissipated_energy(
    result: SimulationResult,
    friction: Any = None,
    t0: float | None = None,
    t1: float | None = None,
) -> float:
    """Work [J] of joint friction and wall damping over [t0, t1] (default: the whole run).

    Power = (sigma0 v + z) . v (the friction torque of eq 4 with the recorded Dahl state z;
    ``friction`` supplies sigma0, None means no friction) plus the wall's dissipation (only
    when ``result.wall.damping`` > 0), integrated by the trapezoidal rule over
    the recorded rows. The Dahl part includes the small energy stored in presliding (bounded by
    Fc^2 / (2 sigma1) per joint), so it is the work done against friction. The wall part is
    (k max(0, -gap) - F) dgap/dt with F the recorded wall force: c (dgap/dt)^2 while the
    damped force pushes, and the spring energy that is lost when the force is clipped at 0.
    """
    t = result.t
    lo = t[0] if t0 is None else t0
    hi = t[-1] if t1 is None else t1
    sel = (t >= lo - 1e-12) & (t <= hi + 1e-12)
    if sel.sum() < 2:
        return 0.0
    v = result.v[sel]
    power = np.zeros(int(sel.sum()))
    if friction is not None:
        torque = v * np.asarray(friction.sigma0) + result.friction_state[sel]
        power += np.einsum("ij,ij->i", torque, v)
    wall = result.wall
    if wall is not None and float(wall.damping) > 0:
        q = result.q[sel]
        gap = result.gap[sel]
        tipv = [result.robot.tip_velocity(qi, vi) for qi, vi in zip(q, v, strict=True)]
        rate = np.array([float(np.dot(wall.n, x)) for x in tipv])
        spring = float(wall.stiffness) * np.maximum(0.0, -gap)
        power += (spring - result.contact_force[sel]) * rate
    tt = t[sel]
    return float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(tt)))


def _at_samples(signal: Any, ts: np.ndarray, n: int) -> np.ndarray:
    """A signal's values at the times ts, shape (len(ts), n); zeros for None."""
    if not signal:
        return np.zeros((len(ts), n))
    if hasattr(signal, "sample"):  # `Sinusoid`: all times at once
        return np.asarray(signal.sample(ts), dtype=float).reshape(len(ts), -1)
    return np.array([np.asarray(signal(t)) for t in ts])


def empirical_l2_gain(
    result: SimulationResult,
    q_d: np.ndarray,
    rho: float,
    torque_disturbance: Any = None,
    sensor_noise: Any = None,
    t_from: float | None = None,
) -> float | None:
    """||z||_2 / ||w||_2 over control samples (eq 24), from t_from (default: the start).

    z = [u_inf; rho x2] with u_inf from ``result.telemetry["u_inf"]`` [rad/s^2] (zeros if the
    controller has no attenuator) and x2 = q - q_d at the samples; w = [w0; w1] with w0 the
    sensor noise [rad] and w1 the joint-torque disturbance [N m], both evaluated at the
    sample times (None: zero). Rectangle rule at the sample period. None if ||w|| = 0.
    The H-infinity bound ||z|| <= gamma ||w|| holds from zero initial state on the linear
    design model; a run starting away from q_d adds the initial transient to z, so the
    value over the whole run is an upper estimate.
    """
    tel = result.telemetry
    if "t" in tel and len(tel["t"]):
        ts = np.asarray(tel["t"], dtype=float)
        u = np.asarray(tel.get("u_inf", np.zeros((len(ts), result.q.shape[1]))), dtype=float)
    else:
        ts = result.t[result.is_sample]
        u = np.zeros((len(ts), result.q.shape[1]))
    # q at the sample rows (same times as the telemetry)
    idx = np.searchsorted(result.t, ts)
    idx = np.clip(idx, 0, len(result.t) - 1)
    x2 = result.q[idx] - np.asarray(q_d)
    keep = np.ones(len(ts), dtype=bool) if t_from is None else ts >= t_from - 1e-12
    if keep.sum() == 0:
        return None
    w1 = _at_samples(torque_disturbance, ts, result.q.shape[1])
    w0 = _at_samples(sensor_noise, ts, result.q.shape[1])
    z2 = np.sum(u[keep] ** 2) + rho**2 * np.sum(x2[keep] ** 2)
    w2 = np.sum(w0[keep] ** 2) + np.sum(w1[keep] ** 2)
    if w2 <= 0:
        return None
    return float(np.sqrt(z2 / w2))


def rebound_metrics(
    result: SimulationResult,
    q_d: np.ndarray,
    force_ref: float,
    *,
    setup: Any = None,
    friction: Any = None,
    torque_disturbance: Any = None,
    sensor_noise: Any = None,
    gamma: float | None = None,
    rho: float | None = None,
    window: float | None = None,
    settling_band: float | None = None,
    rebound_threshold: float = REBOUND_THRESHOLD_M,
) -> dict[str, Any]:
    """`closed_loop_metrics` plus the figures of the rebound study (JSON-ready dict).

    Pass ``setup`` (a `pegasus.scenario.ScenarioSetup`) to take friction, w1, w0, gamma, rho,
    the metric window and the settling band from the scenario; or give them one by one
    (explicit arguments win). Added keys:

    * rebounds: releases separating more than ``rebound_threshold`` (`count_rebounds`).
    * in_contact_at_end, permanent_contact_time_s: time of the last onset if the tip is in
      contact at the end, else None.
    * peak_force_N, force_overshoot_N = max(0, peak - F_d), force_overshoot_pct (of F_d).
    * impact_velocity_m_s (approach speed at the first onset), impact_kinetic_energy_J.
    * energy_dissipated_J: `dissipated_energy` (friction + wall damping work) from the first
      onset to the settling time (the end of the run if the force does not settle): the
      energy the impact and the rebounds lose on the way to steady pressing; None without
      contact.
    * ss_force_error_N (= force_error_N, mean over the last window), ss_joint_error_rad
      (max |q - q_d| per joint over the last window).
    * torque_chatter_rms_N_m: `torque_chatter_rms` per joint over the run;
      torque_chatter_rms_ss_N_m: the same over the last window, RMS over the joints.
    * l2_gain: `empirical_l2_gain` over the run, l2_gain_contact: from the permanent contact
      on; gamma, l2_gain_over_gamma (None without an attenuator or without disturbance).
    """
    if setup is not None:
        sim = setup.scenario.simulation
        friction = friction if friction is not None else setup.friction
        torque_disturbance = (
            torque_disturbance if torque_disturbance is not None else setup.torque_disturbance
        )
        sensor_noise = sensor_noise if sensor_noise is not None else setup.sensor_noise
        if gamma is None and setup.synthesis is not None:
            gamma = float(setup.synthesis.gamma)
        rho = rho if rho is not None else float(setup.scenario.hinf.rho)
        window = window if window is not None else sim.metrics_window_s
        settling_band = settling_band if settling_band is not None else sim.settling_band_N
    window = 1.0 if window is None else window
    settling_band = 0.5 if settling_band is None else settling_band
    out = closed_loop_metrics(result, q_d, force_ref, window=window, settling_band=settling_band)
    out["rebounds"] = count_rebounds(result, rebound_threshold)
    onsets = result.onsets
    first = onsets[0] if onsets else None
    t_perm = permanent_contact_time(result)
    peak = out["peak_force_N"]
    fd = float(force_ref)
    ke = None
    if first is not None:
        ke = float(result.robot.kinetic_energy(first.q, _v_at(result, first.time)))
    t_end = float(result.t[-1])
    st = out["settling_time_s"]
    t_settle = t_end if st is None else float(st)
    tail_from = t_end - window
    chatter = torque_chatter_rms(result)
    chatter_ss = torque_chatter_rms(result, tail_from)
    gain = gain_c = None
    if rho is not None:
        gain = empirical_l2_gain(result, q_d, rho, torque_disturbance, sensor_noise)
        if t_perm is not None:
            gain_c = empirical_l2_gain(result, q_d, rho, torque_disturbance, sensor_noise, t_perm)
    out.update(
        {
            "in_contact_at_end": t_perm is not None,
            "permanent_contact_time_s": t_perm,
            "force_overshoot_N": max(0.0, peak - fd),
            "force_overshoot_pct": (100.0 * max(0.0, peak - fd) / fd) if fd > 0 else None,
            "impact_kinetic_energy_J": ke,
            "energy_dissipated_J": None
            if first is None
            else dissipated_energy(result, friction, first.time, max(first.time, t_settle)),
            "ss_force_error_N": out["force_error_N"],
            "ss_joint_error_rad": out["joint_error_rad"],
            "torque_chatter_rms_N_m": chatter.tolist(),
            "torque_chatter_rms_ss_N_m": float(np.sqrt(np.mean(chatter_ss**2))),
            "gamma": gamma,
            "l2_gain": gain,
            "l2_gain_contact": gain_c,
            "l2_gain_over_gamma": None if gain is None or gamma is None else gain / gamma,
        }
    )
    return out


def _v_at(result: SimulationResult, t: float) -> FloatArray:
    i = int(np.argmin(np.abs(result.t - t)))
    return np.asarray(result.v[i])
