"""The impedance, admittance and parallel baselines of a scenario: gains and their rate check.

Each law's Cartesian stiffness K and damping D (`pegasus.control.cartesian_gains`) come from
its ``[controller]`` keys with this precedence:

* stiffness: the N/m key(s) when set (impedance: ``impedance_stiffness_normal_N_m`` and
  ``impedance_stiffness_tangent_N_m``, both; admittance: ``admittance_inner_stiffness_N_m``;
  parallel: ``parallel_stiffness_N_m``), else K = omega^2 Lambda(q_d) with omega the law's
  ``*_bandwidth_rad_s`` and Lambda(q_d) the arm's apparent mass at the set point;
* damping: the N s/m key(s) when set, else D = 2 zeta Lambda^1/2 (Lambda^-1/2 K
  Lambda^-1/2)^1/2 Lambda^1/2 with zeta the law's ``*_damping_ratio`` (2 zeta omega Lambda
  for the bandwidth's K);
* both without their coupling between the wall normal and the tangent plane
  (`cartesian_gains.decouple`; raw split gains have none).

Then the sampled damping is checked at q_d and at the initial posture:
max eig(Ts Lambda^-1(q) D) >= 2 diverges there (`cartesian_gains.SAMPLED_DAMPING_LIMIT`): a
`ScenarioError` at q_d, a `SampledDampingWarning` at the initial posture only, each naming
the key and the factor that brings the damping inside the limit.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.control import cartesian_gains as cg
from pegasus.errors import ParameterError, SampledDampingWarning, ScenarioError
from pegasus.scenario.sections import ControllerSpec

FloatArray = NDArray[np.float64]

__all__ = ["task_space_controller", "task_space_gains"]

#: per law: (stiffness keys, damping keys, bandwidth key, ratio key)
_KEYS = {
    "impedance": (("impedance_stiffness_normal_N_m", "impedance_stiffness_tangent_N_m"),
                  ("impedance_damping_normal_N_s_m", "impedance_damping_tangent_N_s_m"),
                  "impedance_bandwidth_rad_s", "impedance_damping_ratio"),
    "admittance": (("admittance_inner_stiffness_N_m",), ("admittance_inner_damping_N_s_m",),
                   "admittance_inner_bandwidth_rad_s", "admittance_inner_damping_ratio"),
    "parallel": (("parallel_stiffness_N_m",), ("parallel_damping_N_s_m",),
                 "parallel_bandwidth_rad_s", "parallel_damping_ratio"),
}


def _raw(cs: ControllerSpec, keys: tuple[str, ...]) -> list[float] | None:
    """The values of ``keys`` if all are set, None if none is; a `ScenarioError` otherwise."""
    values = [getattr(cs, k) for k in keys]
    if all(v is None for v in values):
        return None
    missing = [k for k, v in zip(keys, values, strict=True) if v is None]
    if missing:
        given = [k for k in keys if k not in missing]
        raise ScenarioError(
            f"controller.{given[0]} is set but controller.{missing[0]} is not: set both (N/m "
            "or N s/m) or neither (then the bandwidth and damping ratio give them)")
    return [float(v) for v in values]


def _mass(robot: Any, q_d: FloatArray, key: str) -> FloatArray:
    try:
        return cg.apparent_mass(robot, q_d)
    except ParameterError as exc:
        raise ScenarioError(f"controller.{key}: {exc}") from None


def task_space_gains(kind: str, cs: ControllerSpec, robot: Any, q_d: FloatArray,
                     normal: FloatArray) -> tuple[cg.CartesianGains, str]:
    """K and D of the ``kind`` baseline, and the key(s) that set D (for the messages).

    Args:
        kind: "impedance", "admittance" or "parallel".
        cs: the scenario's [controller].
        robot: the controller's model.
        q_d: the set point [rad], (n,).
        normal: the model wall's unit normal (3,).
    """
    k_keys, d_keys, w_key, z_key = _KEYS[kind]
    k_raw, d_raw = _raw(cs, k_keys), _raw(cs, d_keys)
    nn = np.outer(normal, normal)
    tt = np.eye(3) - nn
    mass = None
    if k_raw is None:
        mass = _mass(robot, q_d, w_key)
        K = getattr(cs, w_key) ** 2 * mass
    else:
        K = k_raw[0] * nn + k_raw[-1] * tt
    if d_raw is None:
        mass = _mass(robot, q_d, z_key) if mass is None else mass
        D = cg.damping_for_ratio(mass, K, getattr(cs, z_key))
        d_name = f"controller.{z_key} = {getattr(cs, z_key):g}"
        if k_raw is None:
            d_name += f" with controller.{w_key} = {getattr(cs, w_key):g} rad/s"
    else:
        D = d_raw[0] * nn + d_raw[-1] * tt
        d_name = " and ".join(f"controller.{k} = {v:g} N s/m"
                              for k, v in zip(d_keys, d_raw, strict=True))
    return cg.CartesianGains(cg.decouple(K, normal), cg.decouple(D, normal)), d_name


def check_sampled_damping(robot: Any, gains: cg.CartesianGains, d_name: str, q0: FloatArray,
                          q_d: FloatArray, sample_time: float) -> None:
    """Refuse a damping with max eig(Ts Lambda^-1 D) >= 2 at q_d, warn at q0 only.

    At q_d the arm stays, so the loop diverges there: a `ScenarioError`. At the initial
    posture alone the loop is unstable only while the arm is near it (the old 60 N s/m
    defaults survived Table 2's start at 500 Hz, 2.6 there, by leaving it within a few
    samples): a `SampledDampingWarning`.
    """
    for where, q in (("q_d", q_d), ("the initial posture", q0)):
        number = cg.sampled_damping_number(robot, q, gains.damping, sample_time)
        if number < cg.SAMPLED_DAMPING_LIMIT:
            continue
        message = (
            f"{d_name}: beyond the sampled damping limit at {1 / sample_time:g} Hz, "
            f"max eig(Ts J M^-1 J^T D) = {number:.3g} >= 2 at {where} (the tip is that light "
            f"there), where the loop diverges; scale the damping below "
            f"{cg.SAMPLED_DAMPING_LIMIT / number:.3g} times this value, or lower the "
            "bandwidth or the ratio, or raise simulation.control_rate_hz")
        if where == "q_d":
            raise ScenarioError(message)
        warnings.warn(message, SampledDampingWarning, stacklevel=3)


def task_space_controller(kind: str, cs: ControllerSpec, robot: Any, q_d: FloatArray,
                          q0: FloatArray, sample_time: float, wall: Any, force: float,
                          mode: str) -> Any:
    """The impedance, admittance or parallel baseline of ``cs`` (module docstring).

    Args:
        kind: "impedance", "admittance" or "parallel".
        cs: the scenario's [controller].
        robot: the controller's model.
        q_d: the set point [rad], (n,).
        q0: the initial posture [rad], (n,) (checked with q_d for the sampled limit).
        sample_time: Ts [s].
        wall: the controller's wall model.
        force: F_d [N].
        mode: "output" or "full".

    Raises:
        ScenarioError: half of a raw gain pair, a singular q_d with a bandwidth, a damping
            beyond the sampled limit at q_d.
    """
    normal = np.asarray(wall.n, dtype=float)
    gains, d_name = task_space_gains(kind, cs, robot, q_d, normal)
    check_sampled_damping(robot, gains, d_name, q0, q_d, sample_time)
    common: dict[str, Any] = dict(gains=gains, posture_stiffness=cs.posture_stiffness_N_m_rad,
                                  posture_damping=cs.posture_damping_N_m_s_rad, mode=mode,
                                  velocity_bandwidth=cs.velocity_bandwidth_rad_s)
    if kind == "impedance":
        from pegasus.control.impedance import ImpedanceController

        return ImpedanceController(robot, q_d, normal, force_ref=force,
                                   approach_speed=cs.impedance_approach_speed_m_s,
                                   force_ramp=cs.impedance_force_ramp_s,
                                   model_wall=wall, **common)
    if kind == "admittance":
        from pegasus.control.admittance import AdmittanceController

        return AdmittanceController(
            robot, q_d, normal, mass=cs.admittance_mass_kg, damping=cs.admittance_damping_N_s_m,
            stiffness=cs.admittance_stiffness_N_m, force_ref=force, **common)
    from pegasus.control.parallel import ParallelForcePositionController

    return ParallelForcePositionController(
        robot, q_d, normal, force_ref=force, force_gain=cs.parallel_force_gain,
        force_integral_gain=cs.parallel_force_integral_gain_1_s,
        approach_speed=cs.parallel_approach_speed_m_s, force_ramp=cs.parallel_force_ramp_s,
        model_wall=wall, **common)
