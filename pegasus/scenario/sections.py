"""The sections of a scenario file, one frozen dataclass per TOML table.

``[simulation]``, ``[robot]``, ``[wall]``, ``[initial]``, ``[reference]``, ``[friction]``,
``[controller]``, ``[hinf]``, ``[disturbances]`` and ``[force_sensor]`` (optional: a
scenario without it has no force sensor); each field is a key of the file (its unit
in the name; angles in degrees in the file, radians inside once parsed).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pegasus.dynamics.force_sensor import FC2231_RANGE_N

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass

FloatArray = NDArray[np.float64]

__all__ = [
    "CONTROLLERS",
    "MODES",
    "SimulationSpec",
    "RobotSpec",
    "WallSpec",
    "InitialSpec",
    "ReferenceSpec",
    "FrictionSpec",
    "ControllerSpec",
    "HinfSpec",
    "DisturbanceSpec",
    "ForceSensorSection",
]


#: the task-space baselines' gain keys of [controller] (each >= 0 or unset; unit in the name)
TASK_SPACE_GAINS = (
    "impedance_stiffness_normal_N_m", "impedance_stiffness_tangent_N_m",
    "impedance_damping_normal_N_s_m", "impedance_damping_tangent_N_s_m",
    "impedance_bandwidth_rad_s", "impedance_damping_ratio", "impedance_approach_speed_m_s",
    "impedance_force_ramp_s",
    "admittance_mass_kg", "admittance_damping_N_s_m", "admittance_stiffness_N_m",
    "admittance_inner_stiffness_N_m", "admittance_inner_damping_N_s_m",
    "admittance_inner_bandwidth_rad_s", "admittance_inner_damping_ratio",
    "parallel_stiffness_N_m", "parallel_damping_N_s_m", "parallel_bandwidth_rad_s",
    "parallel_damping_ratio", "parallel_approach_speed_m_s", "parallel_force_ramp_s",
    "parallel_force_gain",
    "parallel_force_integral_gain_1_s", "posture_stiffness_N_m_rad",
    "posture_damping_N_m_s_rad",
)
#: of those, the keys that must be > 0 when set
TASK_SPACE_POSITIVE = ("impedance_bandwidth_rad_s", "impedance_force_ramp_s",
                       "parallel_force_ramp_s", "admittance_mass_kg",
                       "admittance_damping_N_s_m", "admittance_inner_stiffness_N_m",
                       "admittance_inner_bandwidth_rad_s", "parallel_bandwidth_rad_s")
CONTROLLERS = ("smc-hinf", "smc", "computed-torque", "pd", "impedance", "admittance", "parallel")
MODES = ("output", "full")


@dataclass(frozen=True)
class SimulationSpec:
    """[simulation]: horizon, control rate, integrator tolerances, metric window."""

    duration_s: float = 10.0
    control_rate_hz: float = 1000.0
    rtol: float = 1e-8
    atol: float = 1e-10
    metrics_window_s: float = 1.0
    settling_band_N: float = 0.5


@dataclass(frozen=True)
class RobotSpec:
    """[robot]: "pegasus", an example-robot-data name, or "urdf" with a path."""

    model: str = "pegasus"
    urdf: str | None = None
    tip_frame: str | None = None
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[str, ...] = ()
    lock_grippers: bool = True
    fixed_base: bool = False


@dataclass(frozen=True)
class WallSpec:
    """[wall]: the paper's plane x = x0_m, or a general plane point_m/normal."""

    stiffness_N_m: float = 1000.0
    damping_N_s_m: float = 0.0
    x0_m: float | None = 0.45
    point_m: tuple[float, ...] | None = None
    normal: tuple[float, ...] | None = None


@dataclass(frozen=True)
class InitialSpec:
    """[initial]: joint positions and velocities at t = 0 (degrees at the edge)."""

    q_deg: tuple[float, ...] = (22.5, 45.0, 45.0)
    v_deg_s: tuple[float, ...] | None = None


@dataclass(frozen=True)
class ReferenceSpec:
    """[reference]: the desired force and how q_d is found.

    q_d comes from eq (9) for the Pegasus, from inverse kinematics for other robots (the tip
    pressed F_d / k into the wall at contact_point_m, by default the projection of the
    initial tip position), or is given directly as q_d_deg.
    """

    force_N: float = 25.0
    q_d1_deg: float = 0.0
    q_d3_deg: float = 0.0
    q_d_deg: tuple[float, ...] | None = None
    contact_point_m: tuple[float, ...] | None = None
    posture_weight: float = 1e-4
    allow_initial_contact: bool = False


@dataclass(frozen=True)
class FrictionSpec:
    """[friction]: Dahl + viscous per joint (eqs 2-5), or enabled = false."""

    enabled: bool = True
    sigma0: tuple[float, ...] = (0.05, 0.05, 0.02)
    sigma1: tuple[float, ...] = (10.0, 10.0, 5.0)
    coulomb: tuple[float, ...] = (0.1, 0.1, 0.05)


@dataclass(frozen=True)
class ControllerSpec:
    """[controller]: which law, which mode, its gains, and its model of the wall.

    ``model_stiffness_scale`` and ``model_wall_offset_m`` make the controller's wall model
    wrong (k_model = scale k, plane moved by the offset along -n, into the wall): the set
    point q_d and the feed-forward -tau_c use the model, the plant uses the true wall.

    ``force_feedback`` = "none" (the paper) or "integral" (smc-hinf and smc only; an
    extension beyond the paper, docs/force-feedback.md): an outer loop on the measured
    force moves the set point until the force is F_d. ``force_integral_gain`` is its k_I
    [1/s] (the force loop's pole with the exact stiffness), ``force_contact_threshold_N``
    its force resolution F_on (out of contact below it; anti-windup window F_on / k_model),
    ``force_feedforward`` the contact
    feed-forward under force feedback ("measured" force or the "model" wall's spring).
    """

    kind: str = "smc-hinf"
    mode: str = "output"
    lambda_: tuple[float, ...] = (40.0, 30.0, 30.0)
    mu: tuple[float, ...] = (7.0, 9.0, 9.0)
    nu: tuple[float, ...] = (9.0, 16.0, 16.0)
    beta: tuple[float, ...] = (1.0, 1.0, 1.0)
    beta_mode: str = "torque"
    switching: str = "sign"
    boundary_layer: tuple[float, ...] = (0.0,)
    printed_law: bool = False
    contact_feedforward: str = "jacobian"
    velocity_bandwidth_rad_s: float = 300.0
    pd_kp: tuple[float, ...] = (20.0, 20.0, 20.0)
    pd_kd: tuple[float, ...] = (1.24, 1.23, 0.54)
    ct_kp: tuple[float, ...] = (289.0, 286.0, 286.0)
    ct_kd: tuple[float, ...] = (47.0, 39.0, 39.0)
    model_stiffness_scale: float = 1.0
    model_wall_offset_m: float = 0.0
    # the task-space baselines: a stiffness or damping in N/m, N s/m, when set, takes
    # precedence over the bandwidth and damping ratio on the apparent mass at q_d
    # (pegasus.control.cartesian_gains; README "The contact baselines ...")
    impedance_stiffness_normal_N_m: float | None = None
    impedance_stiffness_tangent_N_m: float | None = None
    impedance_damping_normal_N_s_m: float | None = None
    impedance_damping_tangent_N_s_m: float | None = None
    impedance_bandwidth_rad_s: float = 30.0
    impedance_damping_ratio: float = 1.0
    impedance_approach_speed_m_s: float = 0.05
    impedance_force_ramp_s: float = 0.05
    admittance_mass_kg: float = 1.0
    admittance_damping_N_s_m: float = 500.0
    admittance_stiffness_N_m: float = 0.0
    admittance_inner_stiffness_N_m: float | None = None
    admittance_inner_damping_N_s_m: float | None = None
    admittance_inner_bandwidth_rad_s: float = 30.0
    admittance_inner_damping_ratio: float = 1.0
    parallel_stiffness_N_m: float | None = None
    parallel_damping_N_s_m: float | None = None
    parallel_bandwidth_rad_s: float = 30.0
    parallel_damping_ratio: float = 1.0
    parallel_approach_speed_m_s: float = 0.05
    parallel_force_ramp_s: float = 0.05
    parallel_force_gain: float = 0.0
    parallel_force_integral_gain_1_s: float = 5.0
    posture_stiffness_N_m_rad: float = 2.0
    posture_damping_N_m_s_rad: float = 0.5
    force_feedback: str = "none"
    force_integral_gain: float = 10.0
    force_contact_threshold_N: float = 1.0
    force_feedforward: str = "measured"


@dataclass(frozen=True)
class HinfSpec:
    """[hinf]: the H-infinity design of eqs (31)-(36) on the (x2, x3) model (E32)."""

    rho: float = 100.0
    gamma: float | None = None
    gamma_factor: float = 1.2
    epsilon: float = 0.0
    g1: str = "linear"
    xi0: str = "zero"


@dataclass(frozen=True)
class DisturbanceSpec:
    """[disturbances]: w1 torque sinusoids (Table 2), w0 sensor noise, w2 friction error."""

    w1_amplitude_N_m: tuple[float, ...] = (0.1, 0.1, 0.1)
    w1_omega_rad_s: float = 1.0
    w1_phase_deg: tuple[float, ...] = (0.0, 90.0, 90.0)
    w0_std_rad: float = 0.0
    w0_seed: int = 0
    w2_amplitude_N_m_s: tuple[float, ...] = (0.0,)
    w2_omega_rad_s: float = 1.0


@dataclass(frozen=True)
class ForceSensorSection:
    """[force_sensor]: the tip force sensor (`pegasus.dynamics.force_sensor.ForceSensorSpec`).

    The keys are the spec's fields. The defaults are the rig's load cell where the paper
    gives it (range: the FC2231's 50 lbf = 222.41 N) and an ideal sensor otherwise (no
    noise, no bias, no filter). Without the section the run has no sensor (measured force
    zeros), and a controller that reads the force is refused.

    Attributes:
        noise_std_N: white Gaussian noise std per axis, >= 0 [N].
        bias_N: offset [N], one value or three (world x, y, z).
        range_N: saturation per axis, > 0 [N].
        cutoff_hz: first-order low-pass cut-off, > 0 and below simulation.control_rate_hz / 2
            [Hz]; leave it out for no filter.
        seed: seed of the noise, an integer >= 0.
    """

    noise_std_N: float = 0.0
    bias_N: float | tuple[float, ...] = 0.0
    range_N: float = FC2231_RANGE_N
    cutoff_hz: float | None = None
    seed: int = 0


def _section_types() -> dict[str, type]:
    return {
        "simulation": SimulationSpec,
        "robot": RobotSpec,
        "wall": WallSpec,
        "initial": InitialSpec,
        "reference": ReferenceSpec,
        "friction": FrictionSpec,
        "controller": ControllerSpec,
        "hinf": HinfSpec,
        "disturbances": DisturbanceSpec,
        "force_sensor": ForceSensorSection,
    }


def _toml_key(field_name: str) -> str:
    return field_name.rstrip("_")
