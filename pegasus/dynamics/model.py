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

import contextlib
import functools
import logging
import math
import os
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pegasus.dynamics.continuous import ConfigurationMap, is_continuous, unsupported_joints
from pegasus.dynamics.coordinates import CoordinateMap
from pegasus.dynamics.joint_locking import (
    floating_joints,
    joints_to_lock,
    lock_error,
    resolve_frame,
)
from pegasus.dynamics.urdf_check import warn_findings
from pegasus.errors import (
    FloatingBase,
    ModelError,
    ModelFileNotFound,
    ParameterError,
    ShapeError,
)

FloatArray = NDArray[np.float64]

STANDARD_GRAVITY = 9.80665  # [m/s^2], also Table 1's g

# Sanity bounds of URDF values (SI): far beyond any arm, below where dynamics overflow.
_MAX_MASS = 1e6  # [kg]
_MAX_INERTIA = 1e6  # [kg m^2]
_MAX_LENGTH = 1e3  # [m], offsets of joints and centres of mass
_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())


def as_vector(name: str, x: ArrayLike, n: int) -> FloatArray:
    """Return ``x`` as a finite float vector of shape (n,), or raise `ShapeError`."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):
        # one dot product tests finiteness (a huge finite x overflows and takes the full test)
        if math.isfinite(float(x @ x)):
            return x
    try:
        raw = np.asarray(x)
        if raw.dtype.kind not in "iuf":  # complex, strings, booleans, objects: no silent cast
            raise TypeError(f"got an array of {raw.dtype}")
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, RecursionError, OverflowError) as exc:
        msg = " ".join(str(exc).split())[:200]
        raise ShapeError(f"{name} must be real numbers with shape ({n},): {msg}") from None
    if arr.shape != (n,):
        if arr.size == n and arr.ndim <= 2:
            arr = arr.reshape(n)
        else:
            raise ShapeError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name} has non-finite entries {arr.tolist()}; pass finite values")
    return arr


@functools.cache
def _strict_lower(n: int) -> NDArray[np.bool_]:
    """Mask of the strictly lower triangle of an (n, n) matrix (read-only)."""
    mask = np.tril(np.ones((n, n), dtype=bool), -1)
    mask.setflags(write=False)
    return mask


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
        self._check_inertias()
        self._check_dynamics()
        self.tip_frame = tip_frame
        self.tip_frame_id = self._frame_id(tip_frame)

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
        p = Path(path)
        if not p.is_file():
            raise ModelFileNotFound(
                f"URDF file {str(p)!r} does not exist; pass the path of a .urdf file"
            )
        try:
            text = p.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise ModelError(f"cannot read URDF {str(p)!r}: {exc}") from None
        model = _parse_urdf(text, str(p))
        locked = joints_to_lock(model, tip_frame, locked_joints, lock_grippers=lock_grippers,
                                fixed_base=fixed_base, robot=name or model.name)
        warn_findings(text, p, package_dirs, locked)
        model = _lock(model, locked)
        return cls(
            model,
            tip_frame,
            coordinates=coordinates,
            name=name,
            gravity=gravity,
            urdf_path=str(p),
            package_dirs=package_dirs,
        )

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
        try:
            import example_robot_data as erd
        except ImportError:  # pragma: no cover - a runtime dependency
            from pegasus.errors import OptionalDependencyMissing

            raise OptionalDependencyMissing(
                "example-robot-data is not installed: pip install example-robot-data-loaders"
            ) from None
        try:
            wrapper = erd.load(name)
        except (ValueError, KeyError, ImportError, RuntimeError, AttributeError):
            known = sorted(getattr(erd.robots_loader, "ROBOTS", {}).keys())
            raise ModelError(
                f"example-robot-data has no robot {name!r}; known robots: {', '.join(known)}"
            ) from None
        model = wrapper.model
        visual = wrapper.visual_model
        collision = wrapper.collision_model
        locked = joints_to_lock(model, tip_frame, locked_joints, lock_grippers=lock_grippers,
                                fixed_base=fixed_base, robot=name)
        if locked:
            model, visual, collision = _lock_with_geometry(model, locked, visual, collision)
        return cls(
            model,
            tip_frame,
            name=name,
            gravity=gravity,
            visual_model=visual,
            collision_model=collision,
        )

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
        return RobotModel(
            self.model.copy(),
            self.tip_frame,
            name=self.name,
            gravity=self.gravity,
            visual_model=self.visual_model,
            collision_model=self.collision_model,
            urdf_path=self.urdf_path,
            package_dirs=self.package_dirs,
        )

    def with_tip_frame(self, tip_frame: str) -> RobotModel:
        """The same robot with another tip frame."""
        return RobotModel(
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

    def _check_inertias(self) -> None:
        for j in range(1, self.model.njoints):
            inertia = self.model.inertias[j]
            m = float(inertia.mass)
            Ic = np.array(inertia.inertia)
            link = self.model.names[j]
            if not np.isfinite(m) or m < 0:
                raise ModelError(f"body of joint {link!r} has mass {m}; masses must be >= 0")
            if not np.all(np.isfinite(Ic)):
                raise ModelError(f"body of joint {link!r} has a non-finite inertia tensor")
            if not (0.0 <= m <= _MAX_MASS and np.abs(Ic).max() <= _MAX_INERTIA):
                raise ModelError(
                    f"body of joint {link!r} has mass {m:.6g} kg and largest inertia entry "
                    f"{np.abs(Ic).max():.6g} kg m^2; values above {_MAX_MASS:g} kg or "
                    f"{_MAX_INERTIA:g} kg m^2 are not a robot arm: check the units"
                )
            eig = np.linalg.eigvalsh(0.5 * (Ic + Ic.T))
            if eig.min() < -1e-12 * max(1.0, abs(eig).max()):
                raise ModelError(
                    f"body of joint {link!r} has an inertia tensor that is not positive "
                    f"semidefinite (eigenvalues {eig.tolist()}); fix its <inertia> tag"
                )

    def _check_dynamics(self) -> None:
        """Finite placements, and a finite positive definite M at the neutral configuration.

        A joint that moves no inertia (a massless subtree) makes M singular: the forward
        dynamics would divide by zero, so it is rejected here with the joint named.
        """
        model = self.model
        for j in range(1, model.njoints):
            pl = model.jointPlacements[j]
            if not (np.all(np.isfinite(pl.translation)) and np.all(np.isfinite(pl.rotation))):
                raise ModelError(
                    f"joint {model.names[j]!r} has a non-finite placement; fix its <origin>"
                )
            lever = np.asarray(model.inertias[j].lever)
            if not np.all(np.isfinite(lever)) or np.abs(lever).max() > _MAX_LENGTH:
                raise ModelError(
                    f"body of joint {model.names[j]!r} has centre of mass {lever.tolist()} m; "
                    "fix its <inertial><origin>"
                )
        for f in model.frames:
            if not np.all(np.isfinite(f.placement.translation)):
                raise ModelError(f"frame {f.name!r} has a non-finite placement; fix its <origin>")
        q = pin.neutral(model)
        if not np.all(np.isfinite(q)):
            raise ModelError("the model's neutral configuration is not finite; check <limit>")
        M = np.asarray(pin.crba(model, self.data, q)).reshape(self.n, self.n)
        M = np.triu(M) + np.triu(M, 1).T
        if not np.all(np.isfinite(M)):
            raise ModelError("the mass matrix is not finite; check the masses and inertias")
        eig = np.linalg.eigvalsh(M)
        if not eig.min() > 1e-12 * max(float(eig.max()), 1e-300):
            weak = [model.names[j + 1] for j in range(self.n) if M[j, j] <= 1e-12 * eig.max()]
            which = f" (joint {', '.join(map(repr, weak))} moves no inertia)" if weak else ""
            raise ModelError(
                f"the mass matrix at the neutral configuration is singular{which}; every "
                "movable joint must carry a body with mass or inertia: add an <inertial> to "
                "its child link or make the joint fixed"
            )

    def __repr__(self) -> str:
        return (
            f"RobotModel({self.name!r}, dof={self.n}, tip_frame={self.tip_frame!r}, "
            f"coordinates={self.coordinates.name!r})"
        )


def _parse_urdf(text: str, source: str) -> Any:
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"URDF {source!r} is not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise ModelError(f"URDF {source!r} has root <{root.tag}>; a URDF's root is <robot>")
    if not root.findall("link"):
        raise ModelError(f"URDF {source!r} has no <link>; add at least one link")
    _check_urdf_tree(root, source)
    for mass in root.iter("mass"):
        try:
            val = float(mass.get("value", "nan"))
        except ValueError:
            val = float("nan")
        if not np.isfinite(val) or val < 0:
            raise ModelError(
                f"URDF {source!r} has <mass value={mass.get('value')!r}>; masses must be "
                "finite and >= 0"
            )
    captured = ""
    try:
        with _captured_stderr() as err:
            try:
                model = pin.buildModelFromXML(text)
            finally:
                captured = err()
        if captured.strip():
            logger.warning("URDF %r: %s", source, " ".join(captured.split()))
        return model
    except (RuntimeError, ValueError, IndexError, KeyError) as exc:
        lines = [ln.strip() for ln in (captured + "\n" + str(exc)).splitlines()]
        why = [ln.removeprefix("Error:").strip() for ln in lines if ln and "at line" not in ln]
        msg = why[0] if why else type(exc).__name__
        raise ModelError(f"Pinocchio cannot build a model from URDF {source!r}: {msg}") from None


@contextlib.contextmanager
def _captured_stderr() -> Iterator[Callable[[], str]]:
    """Capture what C++ code (urdfdom) writes to file descriptor 2 (keeps the CLI one line)."""
    import tempfile

    try:
        if sys.stderr is not None:
            sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable fd 2: capture nothing
        yield lambda: ""
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        text: list[str] = []

        def read() -> str:
            if not text:
                os.dup2(saved, 2)
                tmp.seek(0)
                text.append(tmp.read().decode("utf-8", "replace"))
            return text[0]

        try:
            yield read
        finally:
            read()
            os.close(saved)


def _floats(el: Any, attr: str, count: int, where: str) -> list[float] | None:
    raw = el.get(attr)
    if raw is None:
        return None
    try:
        vals = [float(x) for x in raw.split()]
    except ValueError:
        vals = []
    if len(vals) != count or not all(np.isfinite(vals)):
        raise ModelError(f"{where}: {attr}={raw!r} must be {count} finite numbers")
    return vals


def _check_urdf_tree(root: Any, source: str) -> None:
    """Names unique, joints typed and linking existing links, one tree, finite numbers."""
    links = [link.get("name") for link in root.findall("link")]
    if any(not name for name in links):
        raise ModelError(f"URDF {source!r} has a <link> without a name")
    dup = sorted({name for name in links if links.count(name) > 1})
    if dup:
        raise ModelError(f"URDF {source!r} defines link {dup[0]!r} more than once")
    names: set[str] = set()
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        jname = joint.get("name")
        where = f"URDF {source!r}, joint {jname!r}"
        if not jname:
            raise ModelError(f"URDF {source!r} has a <joint> without a name")
        if jname in names:
            raise ModelError(f"URDF {source!r} defines joint {jname!r} more than once")
        names.add(jname)
        jtype = joint.get("type")
        if jtype not in _JOINT_TYPES:
            raise ModelError(
                f"{where} has type {jtype!r}; valid types: {', '.join(_JOINT_TYPES)}"
            )
        ends = {}
        for tag in ("parent", "child"):
            el = joint.find(tag)
            link = None if el is None else el.get("link")
            if not link:
                raise ModelError(f"{where} has no <{tag} link=...>")
            if link not in links:
                raise ModelError(f"{where}: its {tag} link {link!r} is not defined")
            ends[tag] = link
        if ends["parent"] == ends["child"]:
            raise ModelError(f"{where} has the same parent and child link {ends['child']!r}")
        if ends["child"] in parent_of:
            raise ModelError(
                f"{where}: link {ends['child']!r} is already the child of another joint; a "
                "URDF is a tree (each link has at most one parent joint)"
            )
        parent_of[ends["child"]] = ends["parent"]
        for el in joint.findall("origin"):
            _floats(el, "xyz", 3, where)
            _floats(el, "rpy", 3, where)
        for el in joint.findall("axis"):
            axis = _floats(el, "xyz", 3, where)
            if axis is not None and not np.linalg.norm(axis) > 1e-9:
                raise ModelError(f"{where} has a zero <axis>; give a direction")
        for el in joint.findall("limit"):
            for attr in ("lower", "upper", "effort", "velocity"):
                _floats(el, attr, 1, where)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        # with one parent per link, no root means a cycle; several roots: a disconnected link
        what = "a cycle of joints" if not roots else f"several root links {roots[:5]}"
        raise ModelError(f"URDF {source!r} is not one tree: it has {what}")
    for link in links:  # cycles not through the root: walk up at most len(links) steps
        seen = 0
        cur = link
        while cur in parent_of:
            cur = parent_of[cur]
            seen += 1
            if seen > len(links):
                raise ModelError(f"URDF {source!r} has a cycle of joints through {link!r}")
    for inertial in root.iter("inertial"):
        for el in inertial.findall("origin"):
            _floats(el, "xyz", 3, f"URDF {source!r}, <inertial>")
            _floats(el, "rpy", 3, f"URDF {source!r}, <inertial>")
        for el in inertial.findall("inertia"):
            for attr in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                _floats(el, attr, 1, f"URDF {source!r}, <inertia>")


def _lock(model: Any, locked_joints: Sequence[str]) -> Any:
    if not locked_joints:
        return model
    ids = _joint_ids(model, locked_joints)
    try:
        return pin.buildReducedModel(model, ids, pin.neutral(model))
    except (ValueError, RuntimeError) as exc:
        raise lock_error(locked_joints, exc) from None


def _lock_with_geometry(
    model: Any, locked_joints: Sequence[str], visual: Any, collision: Any
) -> tuple[Any, Any, Any]:
    ids = _joint_ids(model, locked_joints)
    q0 = pin.neutral(model)
    try:
        reduced, geoms = pin.buildReducedModel(model, [visual, collision], ids, q0)
    except (ValueError, RuntimeError) as exc:
        raise lock_error(locked_joints, exc) from None
    return reduced, geoms[0], geoms[1]




def _joint_ids(model: Any, names: Sequence[str]) -> list[int]:
    ids = []
    for n in names:
        if not model.existJointName(n):
            raise ModelError(
                f"cannot lock joint {n!r}: not in the model; joints: "
                f"{', '.join(list(model.names)[1:])}"
            )
        ids.append(int(model.getJointId(n)))
    return ids
