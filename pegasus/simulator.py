"""Hybrid simulator: adaptive integration, exact contact events, sampled control with ZOH.

The plant state is y = (q, v, z): joint positions [rad], velocities [rad/s] and the Dahl
friction state [N m] (eqs 1-5). Its right-hand side is

    M(q) dv/dt = tau + tau_c(q, v) + w1(t) - C(q, v) v - G(q) - (sigma0 v + z),
    dz/dt      = sigma1 v - sigma1 |v| z / Fc + w2(t),

with tau held constant between control samples (zero-order hold) and tau_c = J^T f_W the
wall's torque (`pegasus.dynamics.contact`).

Integration method (and why). Between two control samples the right-hand side is smooth
except where the tip touches or leaves the wall (the spring force has a kink at zero gap) and
where a joint velocity changes sign (|v| in the Dahl model, a kink of the derivative only).
The simulator therefore integrates with an embedded Dormand-Prince 5(4) pair with
error-per-step control, restarted exactly at every control sample (so the held torque never
straddles a sample) and at every contact event. An event is detected as a sign change of the
gap over an accepted step and located by Illinois regula falsi on the step length tau of a
single Dormand-Prince step from the step's start, g(Phi(t_n, y_n, tau)) = 0, to 1e-12 s (the
issue asks for 1e-9 s): the event state is then on the integrator's own trajectory, not on an
interpolant. A high-order adaptive method is the right choice here: the dynamics are stiff
enough to matter (contact at ~45 rad/s, Dahl presliding at 30-45 rad/s) but far from
implicit-solver territory at 1 kHz control, and exact restarts make the kinks harmless.

Same inputs give the identical result: nothing random happens inside (noise signals are
seeded and indexed by sample).

Layout: this module holds the public API (`simulate` validates its inputs and builds a
`_Run`, which owns one simulation's state and its loop over control samples); the pieces it
drives live in `pegasus.integration` (`plant`: the right-hand side; `dopri`: steps, events,
reversals; `kernels`, `kernel_params` and `codegen`: the numba path; `recorder`: the result
rows).
"""


from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus._budget import check_run_memory
from pegasus.control.base import Controller, Measurement, ZeroTorque
from pegasus.dynamics.contact import Wall
from pegasus.dynamics.force_sensor import ForceSensorSpec, check_cutoff
from pegasus.dynamics.friction import DahlFriction
from pegasus.dynamics.model import RobotModel, as_vector
from pegasus.errors import (
    CompiledPathUnsupported,
    ForceSensorRequired,
    InitialPenetration,
    ParameterError,
)
from pegasus.integration import compile_clock
from pegasus.integration.kernel_params import _kernel_params
from pegasus.integration.kernels import (
    numba_available,
)
from pegasus.integration.plant import Signal, _Plant
from pegasus.integration.run_loop import _Run
from pegasus.simulation_options import IntegratorOptions, _real
from pegasus.simulation_result import ContactEvent, SimulationResult

FloatArray = NDArray[np.float64]

__all__ = [
    "ContactEvent",
    "IntegratorOptions",
    "SimulationResult",
    "numba_available",
    "simulate",
]

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())

MAX_CONTROL_SAMPLES = 1e9  # a longer run is a typo, not an experiment


def _check_limits(robot: RobotModel, q0: FloatArray) -> None:
    """q0 inside the URDF joint limits (1e-9 rad or m of slack), or a `ParameterError`."""
    qu = np.asarray(robot.to_urdf_coordinates(q0))
    # Pinocchio's limits are per configuration entry (nq); a continuous joint has none
    cfg = robot.configuration
    lo, hi = np.full(robot.n, -np.inf), np.full(robot.n, np.inf)
    lo[cfg.simple_v] = np.asarray(robot.model.lowerPositionLimit)[cfg.simple_q]
    hi[cfg.simple_v] = np.asarray(robot.model.upperPositionLimit)[cfg.simple_q]
    bad = [i for i in range(robot.n) if lo[i] < hi[i] and not lo[i] - 1e-9 <= qu[i] <= hi[i] + 1e-9]
    if bad:
        i = bad[0]
        raise ParameterError(
            f"q0 puts joint {robot.joint_names[i]!r} at {qu[i]:.6g} (URDF coordinates), outside "
            f"its limits [{lo[i]:.6g}, {hi[i]:.6g}]; start inside the limits"
        )


def simulate(
    robot: RobotModel,
    *,
    q0: ArrayLike,
    v0: ArrayLike | None = None,
    duration: float,
    wall: Wall | None = None,
    friction: DahlFriction | None = None,
    controller: Controller | Callable[[Measurement], ArrayLike] | None = None,
    control_rate: float = 1000.0,
    z0: ArrayLike | None = None,
    torque_disturbance: Signal | None = None,
    friction_disturbance: Signal | None = None,
    sensor_noise: Signal | None = None,
    force_sensor: ForceSensorSpec | None = None,
    options: IntegratorOptions | None = None,
    t0: float = 0.0,
    allow_initial_penetration: bool = False,
) -> SimulationResult:
    """Simulate the arm against the wall under a sampled controller.

    Args:
        robot: the robot model (its coordinates are the state's).
        q0: initial joint positions [rad], shape (n,).
        v0: initial joint velocities [rad/s], shape (n,); zeros by default.
        duration: simulated time [s] > 0.
        wall: the compliant plane, or None for free motion.
        friction: Dahl + viscous friction per joint, or None for none.
        controller: a `Controller`, or a callable ``f(measurement) -> tau``; None applies
            zero torque.
        control_rate: controller sample rate 1/Ts [Hz] > 0; tau is held between samples.
        z0: initial Dahl state [N m], shape (n,); zeros by default.
        torque_disturbance: w1(t) [N m], added to the joint torques, shape (n,).
        friction_disturbance: w2(t) [N m/s], added to dz/dt, shape (n,).
        sensor_noise: w0(t) [rad], added to the measured q at the samples, shape (n,).
        force_sensor: the tip force sensor (`pegasus.dynamics.force_sensor.ForceSensorSpec`:
            low-pass, bias, seeded noise, range), read at every control sample into
            ``Measurement.measured_force`` (the true contact force F n, world axes, through
            the sensor model) and recorded in ``result.measured_force``; None: no sensor,
            the measured force is zeros (a controller with ``reads_force`` then refuses).
        options: integrator tolerances and budgets.
        t0: initial time [s].
        allow_initial_penetration: start even if the tip is inside the wall at q0 (the
            metrics then count the initial contact as the first contact, at t0).

    Returns:
        The `SimulationResult`, with a row at every control sample and contact event.
        ``info["wall_time_s"]`` excludes numba's compile time, which is
        ``info["compile_time_s"]`` (0 once the kernels are cached).

    Raises:
        InitialPenetration: the tip starts inside the wall (``depth`` [m]) and
            ``allow_initial_penetration`` is False.
        ForceSensorRequired: the controller reads the measured force (``reads_force``) and
            ``force_sensor`` is None.
        SensorError: a ``force_sensor`` cut-off at or above the Nyquist rate control_rate / 2.
        SimulationDiverged: the state became non-finite or too fast, a step budget ran out,
            or the controller returned a non-finite torque; ``.result`` keeps the trajectory
            up to that point.
    """
    n = robot.n
    q0 = as_vector("q0", q0, n)
    v0 = np.zeros(n) if v0 is None else as_vector("v0", v0, n)
    z0a = np.zeros(n) if z0 is None else as_vector("z0", z0, n)
    if not (_real(duration) and math.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration must be a finite number of seconds > 0, got {duration!r}")
    if not (_real(t0) and math.isfinite(t0)):
        raise ParameterError(f"t0 must be a finite time [s], got {t0!r}")
    _check_limits(robot, q0)
    if not (_real(control_rate) and math.isfinite(control_rate) and control_rate > 0):
        raise ParameterError(
            f"control_rate must be a finite rate > 0 Hz, got {control_rate!r} (1 kHz is the "
            "paper's rig)"
        )
    if duration * control_rate > MAX_CONTROL_SAMPLES:
        raise ParameterError(
            f"duration {duration:g} s at {control_rate:g} Hz is {duration * control_rate:.3g} "
            f"control samples (more than {MAX_CONTROL_SAMPLES:.0e}); shorten the run or lower "
            "the rate"
        )
    check_run_memory(float(duration), float(control_rate), n)
    opts = options or IntegratorOptions()
    if controller is None:
        controller = ZeroTorque(n)
    ctrl = controller if isinstance(controller, Controller) else _CallableController(controller, n)
    _check_force_sensor(ctrl, force_sensor, float(control_rate))
    if wall is not None and not allow_initial_penetration:
        _refuse_initial_penetration(robot, wall, q0)

    method = "reference" if opts.method == "reference" else "compiled"
    plant = _Plant(robot, wall, friction, torque_disturbance, friction_disturbance)
    P: tuple[Any, ...] | None = None
    with compile_clock.measure() as clock:
        if method == "compiled":
            if not numba_available():
                raise CompiledPathUnsupported(
                    "numba cannot be imported, and the compiled simulator needs it: pip install "
                    "numba (a pegasus dependency), or pass "
                    "options=IntegratorOptions(method='reference') for the slow oracle"
                )
            P = _kernel_params(plant, generated=opts.generated_dynamics)
            if P is None:
                raise CompiledPathUnsupported(
                    f"the compiled simulator does not support {_unsupported_input(plant)}; "
                    "pass options=IntegratorOptions(method='reference') to run the "
                    "Pinocchio-based oracle (about 50x slower)"
                )
        y0 = np.concatenate([q0, v0, z0a])
        before = clock.seconds  # compile time of the setup; _Run.__init__ may compile too
        run = _Run(plant, ctrl, opts, method, P, y0, t0, float(duration), float(control_rate),
                   sensor_noise, force_sensor)
        run.clock, run.compile_before = clock, before
        return run.execute()


def _check_force_sensor(
    ctrl: Controller, force_sensor: ForceSensorSpec | None, control_rate: float
) -> None:
    """A sensor of the right type, below Nyquist, and present if the controller reads force."""
    if force_sensor is not None and not isinstance(force_sensor, ForceSensorSpec):
        raise ParameterError(
            f"force_sensor must be a pegasus.dynamics.force_sensor.ForceSensorSpec or None, "
            f"got {type(force_sensor).__name__}; pass force_sensor=ForceSensorSpec(...)"
        )
    if force_sensor is None and getattr(ctrl, "reads_force", False):
        raise ForceSensorRequired(
            f"the controller {type(ctrl).__name__} reads the measured contact force "
            "(reads_force = True) and the run has no force sensor, so it would read zeros; "
            "pass force_sensor=ForceSensorSpec() (the rig's load cell: range 222.41 N, "
            "ideal otherwise) or a controller that does not read the force"
        )
    if force_sensor is not None:
        check_cutoff(force_sensor.cutoff_hz, control_rate)


def _unsupported_input(plant: _Plant) -> str:
    """What the compiled kernels cannot take in ``plant`` (`_kernel_params` returned None)."""
    from pegasus.integration.plant import _sinusoid_params

    for name, w in (("torque_disturbance", plant.w1), ("friction_disturbance", plant.w2)):
        if _sinusoid_params(w, plant.n) is None:
            return (f"{name} of type {type(w).__name__} (it takes a pegasus.Sinusoid of the "
                    "robot's size, or None)")
    model = plant.model
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nv != 1 or jm.nq not in (1, 2):
            return f"joint {model.names[j]!r} of type {jm.shortname()} (one-axis joints only)"
    if int(model.frames[plant.fid].parentJoint) == 0:
        return "a tip frame fixed to the base (choose a tip on a moving link)"
    names = ", ".join(model.joints[j].shortname() for j in range(1, model.njoints))
    return f"this chain's joints ({names}): revolute, prismatic and continuous joints only"


def _refuse_initial_penetration(robot: RobotModel, wall: Wall, q0: FloatArray) -> None:
    """Raise `InitialPenetration` if the tip starts inside the wall (gap < 0)."""
    tip = robot.tip_position(q0)
    g = float(wall.gap(tip))
    if g < 0.0:
        raise InitialPenetration(
            f"the tip starts {-g * 1e3:.3f} mm inside the wall (tip at "
            f"{np.round(tip, 4).tolist()} m, gap {g:.6g} m): the wall would push "
            f"{wall.stiffness * -g:.4g} N from t = 0. Start from a posture outside the wall "
            "(e.g. q0 farther from it), move the wall, or pass allow_initial_penetration=True",
            depth=-g,
        )


class _CallableController(Controller):
    def __init__(self, fn: Callable[[Measurement], ArrayLike], n: int) -> None:
        self.fn = fn
        self.n = n

    def torque(self, measurement: Measurement) -> FloatArray:
        return np.asarray(self.fn(measurement), dtype=float)
