"""From a scenario to what a run needs (SI units, radians).

`build` makes the robot, wall, friction, set point (eq 9), H-infinity design, controller and
disturbances of a scenario: a `ScenarioSetup`.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import ScenarioError
from pegasus.scenario_tools import resolve_per_joint

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass
from pegasus.scenario.definition import Scenario
from pegasus.scenario.parsing import _choice, _positive
from pegasus.scenario.sections import CONTROLLERS, MODES, ControllerSpec

FloatArray = NDArray[np.float64]

__all__ = [
    "ScenarioSetup",
    "build",
]


@dataclass
class ScenarioSetup:
    """Everything a run needs, built from a scenario (SI units, radians)."""

    scenario: Scenario
    robot: Any
    wall: Any
    friction: Any
    q0: FloatArray
    v0: FloatArray
    q_d: FloatArray
    force_ref: float
    controller: Any
    synthesis: Any
    kind: str
    mode: str
    torque_disturbance: Any
    friction_disturbance: Any
    sensor_noise: Any
    force_sensor: Any = None  # the ForceSensorSpec of [force_sensor], None without it


def build(
    scenario: Scenario, *, controller: str | None = None, mode: str | None = None
) -> ScenarioSetup:
    """Build robot, wall, friction, set point, H-infinity design and controller.

    Args:
        scenario: the scenario.
        controller: override of ``controller.kind`` (smc-hinf, smc, computed-torque, pd).
        mode: override of ``controller.mode`` (output, full).
    """
    from pegasus.control.baselines import ComputedTorqueController, PDGravityController
    from pegasus.control.hinf import hinf_synthesis, reduced_design_model
    from pegasus.control.reference import (
        check_initial_clearance,
        desired_configuration,
        pegasus_desired_configuration,
    )
    from pegasus.control.sliding_mode import SlidingModeController, SlidingModeGains
    from pegasus.disturbances import Sinusoid, WhiteNoise
    from pegasus.dynamics import DahlFriction, RobotModel, Wall, load_pegasus
    from pegasus.observer.hinf_observer import HinfObserver

    kind = controller or scenario.controller.kind
    _choice("--controller", kind, CONTROLLERS)
    _choice("--mode", mode or scenario.controller.mode, MODES)
    md = cast(Literal["full", "output"], mode or scenario.controller.mode)
    rs = scenario.robot
    if rs.model == "pegasus":
        robot = load_pegasus()
        if rs.tip_frame is not None:
            robot = robot.with_tip_frame(rs.tip_frame)
    elif rs.model == "urdf":
        robot = RobotModel.from_urdf(
            str(rs.urdf),
            str(rs.tip_frame),
            package_dirs=rs.package_dirs,
            locked_joints=rs.locked_joints,
            lock_grippers=rs.lock_grippers,
            fixed_base=rs.fixed_base,
        )
    else:
        robot = RobotModel.from_example_robot_data(
            rs.model, str(rs.tip_frame), locked_joints=rs.locked_joints,
            lock_grippers=rs.lock_grippers, fixed_base=rs.fixed_base,
        )
    n = robot.n
    neutral = None if rs.model == "pegasus" else np.degrees(robot.neutral()).tolist()
    lists = resolve_per_joint(scenario, n, neutral_deg=neutral)

    def per_joint(key: str, values: tuple[float, ...]) -> tuple[float, ...]:
        return lists[key]  # checked (every problem at once) by resolve_per_joint

    ws = scenario.wall
    if ws.point_m is not None and ws.normal is not None:
        wall = Wall(
            point=ws.point_m, normal=ws.normal, stiffness=ws.stiffness_N_m, damping=ws.damping_N_s_m
        )
    else:
        wall = Wall.paper(float(ws.x0_m), ws.stiffness_N_m, ws.damping_N_s_m)  # type: ignore[arg-type]
    cs0 = scenario.controller
    _positive("controller.model_stiffness_scale", cs0.model_stiffness_scale)
    model_wall = wall
    if cs0.model_stiffness_scale != 1.0 or cs0.model_wall_offset_m != 0.0:
        model_wall = Wall(point=wall.p - cs0.model_wall_offset_m * wall.n, normal=wall.n,
                          stiffness=wall.stiffness * cs0.model_stiffness_scale,
                          damping=wall.damping)
    fs = scenario.friction
    friction = None
    if fs.enabled:
        friction = DahlFriction(
            per_joint("friction.sigma0", fs.sigma0),
            per_joint("friction.sigma1", fs.sigma1),
            per_joint("friction.coulomb", fs.coulomb),
        )
    q0 = np.radians(per_joint("initial.q_deg", scenario.initial.q_deg))
    v0 = (
        np.zeros(n)
        if scenario.initial.v_deg_s is None
        else np.radians(per_joint("initial.v_deg_s", scenario.initial.v_deg_s))
    )
    ref = scenario.reference
    if ref.q_d_deg is not None:
        q_d = np.radians(per_joint("reference.q_d_deg", ref.q_d_deg))
    elif rs.model == "pegasus":
        q_d = pegasus_desired_configuration(
            ref.force_N, model_wall, q_d1=math.radians(ref.q_d1_deg),
            q_d3=math.radians(ref.q_d3_deg),
        )
    else:
        q_d = desired_configuration(robot, model_wall, ref.force_N, q_init=q0,
                                    contact_point=ref.contact_point_m,
                                    posture_weight=ref.posture_weight)
    if not ref.allow_initial_contact:
        check_initial_clearance(robot, q0, wall)

    Ts = 1.0 / scenario.simulation.control_rate_hz
    cs = scenario.controller
    synthesis = None
    ctrl: Any
    if kind in ("smc-hinf", "smc"):
        gains = SlidingModeGains(
            per_joint("controller.lambda", cs.lambda_),
            per_joint("controller.mu", cs.mu),
            per_joint("controller.nu", cs.nu),
            per_joint("controller.beta", cs.beta),
        )
        attenuator = None
        if kind == "smc-hinf":
            hs = scenario.hinf
            plant = reduced_design_model(
                gains.nu, gains.mu, np.linalg.inv(robot.mass_matrix(q_d)), hs.rho
            )
            synthesis = hinf_synthesis(
                plant, hs.gamma, gamma_factor=hs.gamma_factor, epsilon=hs.epsilon
            )
            minv = (lambda q: np.linalg.inv(robot.mass_matrix(q))) if hs.g1 == "nonlinear" else None
            attenuator = HinfObserver(
                synthesis,
                q_d,
                Ts,
                g1=hs.g1,  # type: ignore[arg-type]
                inverse_mass_matrix=minv,
                xi0=hs.xi0,  # type: ignore[arg-type]
            )
        ctrl = SlidingModeController(
            robot,
            q_d,
            gains,
            wall=model_wall,
            friction=friction,
            mode=md,
            attenuator=attenuator,
            beta_mode=cs.beta_mode,  # type: ignore[arg-type]
            switching=cs.switching,  # type: ignore[arg-type]
            boundary_layer=per_joint("controller.boundary_layer", cs.boundary_layer),
            velocity_bandwidth=cs.velocity_bandwidth_rad_s,
            contact_feedforward=cs.contact_feedforward,  # type: ignore[arg-type]
            printed_law=cs.printed_law,
            force_feedback=cs.force_feedback,  # type: ignore[arg-type]
            force_integral_gain=cs.force_integral_gain,
            force_ref=ref.force_N,
            force_contact_threshold=cs.force_contact_threshold_N,
            force_feedforward=cs.force_feedforward,  # type: ignore[arg-type]
        )
    elif kind == "computed-torque":
        ctrl = ComputedTorqueController(
            robot,
            q_d,
            per_joint("controller.ct_kp", cs.ct_kp),
            per_joint("controller.ct_kd", cs.ct_kd),
            wall=model_wall,
            friction=friction,
            mode=md,
            velocity_bandwidth=cs.velocity_bandwidth_rad_s,
        )
    elif kind in ("impedance", "admittance", "parallel"):
        from pegasus.scenario.task_space import task_space_controller

        ctrl = task_space_controller(kind, cs, robot, q_d, q0, Ts, model_wall, ref.force_N, md)
    else:
        ctrl = PDGravityController(
            robot,
            q_d,
            per_joint("controller.pd_kp", cs.pd_kp),
            per_joint("controller.pd_kd", cs.pd_kd),
            wall=model_wall,
            force_ref=ref.force_N,
            mode=md,
            velocity_bandwidth=cs.velocity_bandwidth_rad_s,
        )

    force_sensor = scenario.force_sensor_spec()
    if force_sensor is None and getattr(ctrl, "reads_force", False):
        raise ScenarioError(_needs_sensor(kind, controller is not None, cs))
    ds = scenario.disturbances
    w1 = w2 = w0 = None
    amp1 = per_joint("disturbances.w1_amplitude_N_m", ds.w1_amplitude_N_m)
    if any(a != 0 for a in amp1):
        w1 = Sinusoid(
            amp1,
            ds.w1_omega_rad_s,
            np.radians(per_joint("disturbances.w1_phase_deg", ds.w1_phase_deg)),
        )
    amp2 = per_joint("disturbances.w2_amplitude_N_m_s", ds.w2_amplitude_N_m_s)
    if any(a != 0 for a in amp2):
        w2 = Sinusoid(amp2, ds.w2_omega_rad_s)
    if ds.w0_std_rad > 0:
        w0 = WhiteNoise(ds.w0_std_rad, Ts, seed=ds.w0_seed, n=n)
    return ScenarioSetup(
        scenario,
        robot,
        wall,
        friction,
        q0,
        v0,
        q_d,
        ref.force_N,
        ctrl,
        synthesis,
        kind,
        md,
        w1,
        w2,
        w0,
        force_sensor,
    )


def _needs_sensor(kind: str, from_flag: bool, cs: ControllerSpec) -> str:
    """The message for a controller that reads the force in a scenario without a sensor."""
    which = f"--controller {kind}" if from_flag else f"controller.kind = {kind!r}"
    feedback = getattr(cs, "force_feedback", None)
    if kind in ("smc-hinf", "smc") and feedback is not None:
        which += f" with controller.force_feedback = {feedback!r}"
    return (
        f"{which} reads the measured contact force, and the scenario has no [force_sensor] "
        "section (no sensor: it would read zeros); add a [force_sensor] section (its "
        "defaults are the rig's FC2231 load cell, range_N = 222.41, ideal otherwise; or "
        "--set force_sensor.range_N=222.41) or choose a controller that does not read the "
        "force"
    )
