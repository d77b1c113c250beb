"""A robot model over Pinocchio: M(q), C(q, v), G(q), the tip frame and its Jacobian.

`RobotModel` wraps a Pinocchio ``Model``/``Data`` pair for any fixed-base URDF (or a robot of
example-robot-data) and exposes the rigid-body terms of eq (1) of the paper,

    M(q) a + C(q, v) v + G(q) = tau + J(q)^T f,

in the model's coordinates, which may differ from the URDF's by a constant linear map
(`CoordinateMap`, used for the Pegasus's absolute elbow angle, notes E5). Everything is SI and
in world axes: positions [m], angles [rad], torques [N m], forces [N]; the tip Jacobian is the
3 x n linear part in ``LOCAL_WORLD_ALIGNED`` (world axes, at the tip frame's origin).

Joints are revolute, prismatic or continuous (one angle each in pegasus's state, Pinocchio's
(cos, sin) inside: `pegasus.dynamics.continuous`). Floating bases are rejected with
`FloatingBase` (``fixed_base=True`` locks them), other multi-coordinate joints with a
`ModelError`.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pegasus.dynamics.continuous import ConfigurationMap, is_continuous, unsupported_joints
from pegasus.dynamics.coordinates import CoordinateMap
from pegasus.dynamics.joint_locking import floating_joints, resolve_frame
from pegasus.dynamics.model_checks import check_dynamics, check_inertias
from pegasus.dynamics.model_sources import load_example_robot, load_urdf
from pegasus.dynamics.vectors import _strict_lower, as_vector
from pegasus.errors import (
    FloatingBase,
    ModelError,
    ParameterError,
)

FloatArray = NDArray[np.float64]

__all__ = [
    "STANDARD_GRAVITY",
    "JointInfo",
    "RobotModel",
    "as_vector",
]


STANDARD_GRAVITY = 9.80665  # [m/s^2], also Table 1's g


_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class JointInfo:
    """One joint of the model: name, type, URDF limits [rad or m]."""

    name: str
    kind: str
    lower: float
    upper: float


class RobotModel:
    """Rigid-body dynamics of a fixed-base arm with a tip frame, over Pinocchio.

    Build one with `RobotModel.from_urdf`, `RobotModel.from_example_robot_data` or
    `pegasus.load_pegasus`. The model's coordinates are the URDF's unless a `CoordinateMap`
    is given (q_urdf = T q); all methods take and return model coordinates.

    Attributes:
        model: the Pinocchio model (URDF coordinates).
        data: its Pinocchio data (scratch space, reused by every call).
        coordinates: the map q_urdf = T q.
        tip_frame: name of the frame that touches the wall.
        name: a label for summaries.
    """

    def __init__(
        self,
        model: Any,
        tip_frame: str,
        *,
        coordinates: CoordinateMap | None = None,
        name: str | None = None,
        gravity: float = STANDARD_GRAVITY,
        visual_model: Any = None,
        collision_model: Any = None,
        urdf_path: str | None = None,
        package_dirs: Sequence[str] = (),
    ) -> None:
        floating = floating_joints(model)
        if floating:
            raise FloatingBase(
                f"model {model.name!r} has a floating base (joint {floating[0]!r}): pegasus "
                "simulates fixed-base arms; load it with fixed_base=True to bolt the base at "
                "the origin"
            )
        bad = unsupported_joints(model)
        if bad:
            raise ModelError(
                f"model has joints with several coordinates: {', '.join(bad)}; pegasus drives "
                "revolute, continuous and prismatic joints: replace them in the URDF, or lock "
                "them with locked_joints="
            )
        if model.nv == 0:
            raise ModelError("model has no movable joint; give a URDF with at least one joint")
        if not np.isfinite(gravity) or gravity < 0:
            raise ModelError(f"gravity must be a finite magnitude >= 0 m/s^2, got {gravity}")
        self.model = model
        self.configuration = ConfigurationMap(model)
        self.model.gravity.linear = np.array([0.0, 0.0, -float(gravity)])
        self._tls = threading.local()  # Pinocchio data per thread (see `data`)
        self.name = name or model.name or "robot"
        self.n = int(model.nv)
        if coordinates is None:
            coordinates = CoordinateMap.identity(self.n)
        if coordinates.n != self.n:
            raise ModelError(
                f"coordinate map is {coordinates.n}x{coordinates.n} but the model has "
                f"{self.n} joints"
            )
        self.coordinates = coordinates
        self.gravity = float(gravity)
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.urdf_path = urdf_path
        self.package_dirs = tuple(package_dirs)
        check_inertias(self.model)
        check_dynamics(self.model, self.data, self.n)
        self.tip_frame = tip_frame
        self.tip_frame_id = self._frame_id(tip_frame)
        #: joints the loader locked (named, grippers, a floating base); a saved result records
        #: them so that `load_result` rebuilds the same model
        self.locked_joints: tuple[str, ...] = ()
        self.fixed_base = False  #: a floating root joint was locked (``fixed_base=True``)

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        tip_frame: str,
        *,
        coordinates: CoordinateMap | None = None,
        package_dirs: Sequence[str] = (),
        locked_joints: Sequence[str] = (),
        gravity: float = STANDARD_GRAVITY,
        name: str | None = None,
        lock_grippers: bool = True,
        fixed_base: bool = False,
    ) -> RobotModel:
        """Load a fixed-base URDF.

        Args:
            path: the URDF file.
            tip_frame: the frame (link or joint name) that strikes the wall; ``"name@body"``
                (or ``@joint``, ``@fixed``, ``@op``) picks one of several frames of that name.
            coordinates: optional map q_urdf = T q to the model's coordinates.
            package_dirs: folders where ``package://`` mesh paths are resolved.
            locked_joints: joints fixed at their neutral value and removed from the model.
            gravity: magnitude along -z [m/s^2].
            name: label; the URDF's robot name by default.
            lock_grippers: lock the joints that do not move the tip frame or are named like a
                gripper's (warns with the list); False controls them too.
            fixed_base: lock a floating root joint (bolt the base at the origin).

        The URDF is checked (`pegasus.dynamics.urdf_check`): each finding is a `ModelWarning`,
        except mimic joints, which are an error unless locked.

        Raises:
            ModelError: the file cannot be used (`FloatingBase`, mimic joints, ...).
            FrameNotFound: no such tip frame (`AmbiguousFrame`: several).
        """
        model, locked = load_urdf(path, tip_frame, package_dirs=package_dirs,
                                  locked_joints=locked_joints, lock_grippers=lock_grippers,
                                  fixed_base=fixed_base, name=name)
        robot = cls(
            model,
            tip_frame,
            coordinates=coordinates,
            name=name,
            gravity=gravity,
            urdf_path=str(Path(path)),
            package_dirs=package_dirs,
        )
        robot.locked_joints, robot.fixed_base = tuple(locked), bool(fixed_base)
        return robot

    @classmethod
    def from_example_robot_data(
        cls,
        name: str,
        tip_frame: str,
        *,
        locked_joints: Sequence[str] = (),
        gravity: float = STANDARD_GRAVITY,
        lock_grippers: bool = True,
        fixed_base: bool = False,
    ) -> RobotModel:
        """Load a robot of example-robot-data by name ("ur5", "panda", ...).

        ``tip_frame``, ``locked_joints``, ``lock_grippers`` and ``fixed_base`` as in
        `from_urdf`: gripper joints are locked by default (with a `ModelWarning`), and a
        floating-base robot (solo12, talos, ...) needs ``fixed_base=True``.
        """
        model, visual, collision, locked = load_example_robot(
            name, tip_frame, locked_joints=locked_joints, lock_grippers=lock_grippers,
            fixed_base=fixed_base)
        robot = cls(
            model,
            tip_frame,
            name=name,
            gravity=gravity,
            visual_model=visual,
            collision_model=collision,
        )
        robot.locked_joints, robot.fixed_base = tuple(locked), bool(fixed_base)
        return robot

    # ----------------------------------------------------------------- introspection
    @property
    def frame_names(self) -> list[str]:
        """Names of every frame of the model."""
        return [f.name for f in self.model.frames]

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in coordinate order."""
        return list(self.model.names[1:])

    @property
    def joints(self) -> list[JointInfo]:
        """Movable joints with their URDF limits (in URDF coordinates)."""
        out = []
        for j in range(1, self.model.njoints):
            jm = self.model.joints[j]
            idx = jm.idx_q
            lo, hi = (
                (-math.inf, math.inf) if is_continuous(jm) else
                (float(self.model.lowerPositionLimit[idx]),
                 float(self.model.upperPositionLimit[idx]))
            )
            out.append(JointInfo(self.model.names[j], jm.shortname(), lo, hi))
        return out

    @property
    def link_masses(self) -> dict[str, float]:
        """Mass [kg] carried by each movable joint's body (fixed children merged)."""
        return {
            self.model.names[j]: float(self.model.inertias[j].mass)
            for j in range(1, self.model.njoints)
        }

    def neutral(self) -> FloatArray:
        """Pinocchio's neutral configuration, in model coordinates."""
        q_urdf = self.configuration.from_pin(pin.neutral(self.model))
        return np.asarray(self.coordinates.from_urdf(q_urdf), dtype=float)

    def to_urdf_coordinates(self, q: ArrayLike) -> FloatArray:
        """q_urdf = T q."""
        return np.asarray(self.coordinates.to_urdf(as_vector("q", q, self.n)))

    def from_urdf_coordinates(self, q_urdf: ArrayLike) -> FloatArray:
        """Q = T^-1 q_urdf."""
        return np.asarray(self.coordinates.from_urdf(as_vector("q_urdf", q_urdf, self.n)))

    def in_urdf_coordinates(self) -> RobotModel:
        """The same robot with the raw URDF coordinates (T = I)."""
        other = RobotModel(
            self.model.copy(),
            self.tip_frame,
            name=self.name,
            gravity=self.gravity,
            visual_model=self.visual_model,
            collision_model=self.collision_model,
            urdf_path=self.urdf_path,
            package_dirs=self.package_dirs,
        )
        other.locked_joints, other.fixed_base = self.locked_joints, self.fixed_base
        return other

    def with_tip_frame(self, tip_frame: str) -> RobotModel:
        """The same robot with another tip frame."""
        other = RobotModel(
            self.model.copy(),
            tip_frame,
            coordinates=self.coordinates,
            name=self.name,
            gravity=self.gravity,
            visual_model=self.visual_model,
            collision_model=self.collision_model,
            urdf_path=self.urdf_path,
            package_dirs=self.package_dirs,
        )
        other.locked_joints, other.fixed_base = self.locked_joints, self.fixed_base
        return other

    # ----------------------------------------------------------------- threads
    @property
    def data(self) -> Any:
        """This thread's Pinocchio data (workspace of every algorithm call).

        Each thread gets its own, created on first use, so threads that share one
        `RobotModel` (a thread pool, dask threads) never overwrite each other's kinematics.
        """
        d = getattr(self._tls, "data", None)
        if d is None:
            d = self._tls.data = self.model.createData()
        return d

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("_tls", None)  # thread-local workspaces are not state
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._tls = threading.local()

    # ----------------------------------------------------------------- dynamics, eq (1)
    def _q(self, q: ArrayLike) -> FloatArray:
        return np.asarray(self.coordinates.to_urdf(as_vector("q", q, self.n)))

    def _v(self, v: ArrayLike, name: str = "v") -> FloatArray:
        return np.asarray(self.coordinates.to_urdf(as_vector(name, v, self.n)))

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """Inertia matrix M(q) [kg m^2], shape (n, n), symmetric positive definite."""
        return self._mass_matrix_u(self._q(q))

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """Coriolis/centripetal matrix C(q, v) [kg m^2/s], shape (n, n).

        Pinocchio's Christoffel-consistent factorisation, so dM/dt - 2C is skew-symmetric.
        """
        Cu = pin.computeCoriolisMatrix(self.model, self.data, self._pin_q(self._q(q)), self._v(v))
        Cu = np.array(Cu).reshape(self.n, self.n)
        return np.asarray(self.coordinates.matrix_from_urdf(Cu))

    def gravity_torque(self, q: ArrayLike) -> FloatArray:
        """Gravity torque G(q) [N m], shape (n,): the gradient of the potential energy."""
        Gu = pin.computeGeneralizedGravity(self.model, self.data, self._pin_q(self._q(q)))
        return np.asarray(self.coordinates.force_from_urdf(np.array(Gu)))

    def nonlinear_effects(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """C(q, v) v + G(q) [N m], shape (n,)."""
        return self._nonlinear_effects_u(self._q(q), self._v(v))

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """RNEA: tau = M(q) a + C(q, v) v + G(q) [N m], shape (n,)."""
        tau = pin.rnea(self.model, self.data, self._pin_q(self._q(q)), self._v(v), self._v(a, "a"))
        return np.asarray(self.coordinates.force_from_urdf(np.array(tau)))

    def forward_dynamics(
        self,
        q: ArrayLike,
        v: ArrayLike,
        tau: ArrayLike,
        tip_force: ArrayLike | None = None,
    ) -> FloatArray:
        """ABA: joint accelerations a [rad/s^2], shape (n,).

        Args:
            q: joint positions [rad], shape (n,).
            v: joint velocities [rad/s], shape (n,).
            tau: joint torques [N m], shape (n,).
            tip_force: optional force on the tip frame's origin [N], world axes, shape (3,);
                it adds J(q)^T f to tau.
        """
        tau_m = as_vector("tau", tau, self.n)
        if tip_force is not None:
            f = as_vector("tip_force", tip_force, 3)
            tau_m = tau_m + self.tip_jacobian(q).T @ f
        a_u = pin.aba(
            self.model,
            self.data,
            self._pin_q(self._q(q)),
            self._v(v),
            np.asarray(self.coordinates.force_to_urdf(tau_m)),
        )
        a = np.asarray(self.coordinates.from_urdf(np.array(a_u)))
        if not np.all(np.isfinite(a)):
            raise ParameterError(
                f"forward_dynamics overflowed: finite inputs (|tau| up to "
                f"{float(np.max(np.abs(tau_m))):.3g} N m) gave non-finite accelerations; "
                "pass torques and velocities of a physical size"
            )
        return a

    # ----------------------------------------------------------------- energy
    def kinetic_energy(self, q: ArrayLike, v: ArrayLike) -> float:
        """Kinetic energy 1/2 v^T M(q) v [J]."""
        return float(pin.computeKineticEnergy(self.model, self.data, self._pin_q(self._q(q)),
                                                self._v(v)))

    def potential_energy(self, q: ArrayLike) -> float:
        """Gravitational potential energy [J] (zero at z = 0)."""
        return float(pin.computePotentialEnergy(self.model, self.data, self._pin_q(self._q(q))))

    # ----------------------------------------------------------------- tip kinematics
    def tip_position(self, q: ArrayLike) -> FloatArray:
        """Position of the tip frame's origin [m], world axes, shape (3,)."""
        return self._tip_position_u(self._q(q))

    def tip_jacobian(self, q: ArrayLike) -> FloatArray:
        """Linear Jacobian of the tip, d p_tip / d q [m/rad], world axes, shape (3, n)."""
        return self._tip_jacobian_u(self._q(q))

    def tip_velocity(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """Linear velocity of the tip [m/s], world axes, shape (3,)."""
        return np.asarray(self.tip_jacobian(q) @ as_vector("v", v, self.n))

    # ----------------------------------------------------------------- tip orientation
    def tip_rotation(self, q: ArrayLike) -> FloatArray:
        """Orientation of the tip frame in world axes, a rotation matrix, shape (3, 3)."""
        pin.forwardKinematics(self.model, self.data, self._pin_q(self._q(q)))
        return np.array(pin.updateFramePlacement(self.model, self.data, self.tip_frame_id).rotation)

    def tip_angular_jacobian(self, q: ArrayLike) -> FloatArray:
        """Angular Jacobian of the tip [1/s per joint rate], in the tip frame's axes, (3, n)."""
        J = pin.computeFrameJacobian(self.model, self.data, self._pin_q(self._q(q)),
                                     self.tip_frame_id, pin.ReferenceFrame.LOCAL)
        return self.coordinates.jacobian_from_urdf(np.asarray(J).reshape(6, self.n)[3:])

    # ----------------------------------------------------------------- unchecked fast paths
    # For controllers in the per-sample loop: the caller has validated its inputs once (finite
    # float arrays of shape (n,)) and passes URDF coordinates qu = T q, vu = T v (`_to_urdf`),
    # so a sample converts q once instead of once per term. The public methods above validate
    # and then call these, so both give the same results; no validation here.
    def _to_urdf(self, x: FloatArray) -> FloatArray:
        """T x for a validated (n,) array (q, v or a), unchecked."""
        return self.coordinates.to_urdf(x)

    def _pin_q(self, qu: FloatArray) -> FloatArray:
        """Pinocchio's configuration (nq,) of URDF coordinates qu (n,).

        (cos, sin) per continuous joint; qu itself when there is none.
        """
        return self.configuration.to_pin(qu)

    def _mass_matrix_u(self, qu: FloatArray) -> FloatArray:
        """`mass_matrix` from URDF coordinates, unchecked."""
        Mu = np.array(pin.crba(self.model, self.data, self._pin_q(qu))).reshape(self.n, self.n)
        # Pinocchio fills the upper triangle: mirror it (what np.triu(M) + np.triu(M, 1).T does)
        np.copyto(Mu, Mu.T, where=_strict_lower(self.n))
        return self.coordinates.matrix_from_urdf(Mu)

    def _nonlinear_effects_u(self, qu: FloatArray, vu: FloatArray) -> FloatArray:
        """`nonlinear_effects` from URDF coordinates, unchecked."""
        h = pin.nonLinearEffects(self.model, self.data, self._pin_q(qu), vu)
        return self.coordinates.force_from_urdf(np.array(h))

    def _tip_position_u(self, qu: FloatArray) -> FloatArray:
        """`tip_position` from URDF coordinates, unchecked."""
        pin.forwardKinematics(self.model, self.data, self._pin_q(qu))
        oMf = pin.updateFramePlacement(self.model, self.data, self.tip_frame_id)
        return np.array(oMf.translation)

    def _tip_jacobian_u(self, qu: FloatArray) -> FloatArray:
        """`tip_jacobian` from URDF coordinates, unchecked."""
        J = pin.computeFrameJacobian(self.model, self.data, self._pin_q(qu), self.tip_frame_id,
                                     _LWA)
        return self.coordinates.jacobian_from_urdf(np.asarray(J).reshape(6, self.n)[:3])

    # ----------------------------------------------------------------- summary
    def summary(self, q: ArrayLike | None = None) -> dict[str, Any]:
        """A JSON-ready description: joints, masses, tip frame, M at ``q`` (neutral)."""
        qn = self.neutral() if q is None else as_vector("q", q, self.n)
        return {
            "name": self.name,
            "dof": self.n,
            "coordinates": self.coordinates.name,
            "joints": [
                {"name": j.name, "type": j.kind, "lower": j.lower, "upper": j.upper}
                for j in self.joints
            ],
            "link_masses_kg": self.link_masses,
            "total_mass_kg": float(sum(self.link_masses.values())),
            "tip_frame": self.tip_frame,
            "gravity_m_s2": self.gravity,
            "q_rad": qn.tolist(),
            "tip_position_m": self.tip_position(qn).tolist(),
            "mass_matrix": self.mass_matrix(qn).tolist(),
        }

    # ----------------------------------------------------------------- internals
    def _frame_id(self, name: str) -> int:
        return resolve_frame(self.model, name)


    def __repr__(self) -> str:
        return (
            f"RobotModel({self.name!r}, dof={self.n}, tip_frame={self.tip_frame!r}, "
            f"coordinates={self.coordinates.name!r})"
        )
