"""A robot model over Pinocchio: M(q), C(q, v), G(q), the tip frame and its Jacobian.

`RobotModel` wraps a Pinocchio ``Model``/``Data`` pair for any fixed-base URDF (or a robot of
example-robot-data) and exposes the rigid-body terms of eq (1) of the paper,

    M(q) a + C(q, v) v + G(q) = tau + J(q)^T f,

in the model's coordinates, which may differ from the URDF's by a constant linear map
(`CoordinateMap`, used for the Pegasus's absolute elbow angle, notes E5). Everything is SI and
in world axes: positions [m], angles [rad], torques [N m], forces [N]; the tip Jacobian is the
3 x n linear part in ``LOCAL_WORLD_ALIGNED`` (world axes, at the tip frame's origin).

Joints must have one coordinate each (nq == nv: revolute or prismatic joints). Continuous or
floating joints are rejected with a `ModelError`.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pegasus.dynamics.coordinates import CoordinateMap
from pegasus.errors import FrameNotFound, ModelError, ModelFileNotFound, ShapeError

FloatArray = NDArray[np.float64]

STANDARD_GRAVITY = 9.80665  # [m/s^2], also Table 1's g
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())


def as_vector(name: str, x: ArrayLike, n: int) -> FloatArray:
    """Return ``x`` as a finite float vector of shape (n,), or raise `ShapeError`."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be numeric with shape ({n},): {exc}") from None
    if arr.shape != (n,):
        if arr.size == n and arr.ndim <= 2:
            arr = arr.reshape(n)
        else:
            raise ShapeError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name} has non-finite entries {arr.tolist()}; pass finite values")
    return arr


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
        if model.nq != model.nv:
            kinds = sorted({j.shortname() for j in model.joints[1:]})
            raise ModelError(
                f"model has nq={model.nq} != nv={model.nv} (joint types {kinds}); pegasus "
                "needs one coordinate per joint: use revolute/prismatic joints (replace "
                "continuous joints by revolute ones with limits), or lock them with "
                "locked_joints="
            )
        if model.nv == 0:
            raise ModelError("model has no movable joint; give a URDF with at least one joint")
        if not np.isfinite(gravity) or gravity < 0:
            raise ModelError(f"gravity must be a finite magnitude >= 0 m/s^2, got {gravity}")
        self.model = model
        self.model.gravity.linear = np.array([0.0, 0.0, -float(gravity)])
        self.data = model.createData()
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
    ) -> RobotModel:
        """Load a fixed-base URDF.

        Args:
            path: the URDF file.
            tip_frame: the frame (link or joint name) that strikes the wall.
            coordinates: optional map q_urdf = T q to the model's coordinates.
            package_dirs: folders where ``package://`` mesh paths are resolved.
            locked_joints: joints fixed at their neutral value and removed from the model.
            gravity: magnitude along -z [m/s^2].
            name: label; the URDF's robot name by default.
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
        model = _lock(model, locked_joints)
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
    ) -> RobotModel:
        """Load a robot of example-robot-data by name ("ur5", "panda", ...)."""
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
        if locked_joints:
            model, visual, collision = _lock_with_geometry(model, locked_joints, visual, collision)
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
            idx = self.model.joints[j].idx_q
            out.append(
                JointInfo(
                    self.model.names[j],
                    self.model.joints[j].shortname(),
                    float(self.model.lowerPositionLimit[idx]),
                    float(self.model.upperPositionLimit[idx]),
                )
            )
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
        return np.asarray(self.coordinates.from_urdf(pin.neutral(self.model)), dtype=float)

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

    # ----------------------------------------------------------------- dynamics, eq (1)
    def _q(self, q: ArrayLike) -> FloatArray:
        return np.asarray(self.coordinates.to_urdf(as_vector("q", q, self.n)))

    def _v(self, v: ArrayLike, name: str = "v") -> FloatArray:
        return np.asarray(self.coordinates.to_urdf(as_vector(name, v, self.n)))

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """Inertia matrix M(q) [kg m^2], shape (n, n), symmetric positive definite."""
        Mu = np.asarray(pin.crba(self.model, self.data, self._q(q))).reshape(self.n, self.n)
        Mu = np.triu(Mu) + np.triu(Mu, 1).T
        return np.asarray(self.coordinates.matrix_from_urdf(Mu))

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """Coriolis/centripetal matrix C(q, v) [kg m^2/s], shape (n, n).

        Pinocchio's Christoffel-consistent factorisation, so dM/dt - 2C is skew-symmetric.
        """
        Cu = pin.computeCoriolisMatrix(self.model, self.data, self._q(q), self._v(v))
        Cu = np.array(Cu).reshape(self.n, self.n)
        return np.asarray(self.coordinates.matrix_from_urdf(Cu))

    def gravity_torque(self, q: ArrayLike) -> FloatArray:
        """Gravity torque G(q) [N m], shape (n,): the gradient of the potential energy."""
        Gu = pin.computeGeneralizedGravity(self.model, self.data, self._q(q))
        return np.asarray(self.coordinates.force_from_urdf(np.array(Gu)))

    def nonlinear_effects(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """C(q, v) v + G(q) [N m], shape (n,)."""
        h = pin.nonLinearEffects(self.model, self.data, self._q(q), self._v(v))
        return np.asarray(self.coordinates.force_from_urdf(np.array(h)))

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """RNEA: tau = M(q) a + C(q, v) v + G(q) [N m], shape (n,)."""
        tau = pin.rnea(self.model, self.data, self._q(q), self._v(v), self._v(a, "a"))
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
            self._q(q),
            self._v(v),
            np.asarray(self.coordinates.force_to_urdf(tau_m)),
        )
        return np.asarray(self.coordinates.from_urdf(np.array(a_u)))

    # ----------------------------------------------------------------- energy
    def kinetic_energy(self, q: ArrayLike, v: ArrayLike) -> float:
        """Kinetic energy 1/2 v^T M(q) v [J]."""
        return float(pin.computeKineticEnergy(self.model, self.data, self._q(q), self._v(v)))

    def potential_energy(self, q: ArrayLike) -> float:
        """Gravitational potential energy [J] (zero at z = 0)."""
        return float(pin.computePotentialEnergy(self.model, self.data, self._q(q)))

    # ----------------------------------------------------------------- tip kinematics
    def tip_position(self, q: ArrayLike) -> FloatArray:
        """Position of the tip frame's origin [m], world axes, shape (3,)."""
        pin.forwardKinematics(self.model, self.data, self._q(q))
        pin.updateFramePlacement(self.model, self.data, self.tip_frame_id)
        return np.array(self.data.oMf[self.tip_frame_id].translation)

    def tip_jacobian(self, q: ArrayLike) -> FloatArray:
        """Linear Jacobian of the tip, d p_tip / d q [m/rad], world axes, shape (3, n)."""
        J = pin.computeFrameJacobian(self.model, self.data, self._q(q), self.tip_frame_id, _LWA)
        J = np.asarray(J).reshape(6, self.n)[:3]
        return np.asarray(self.coordinates.jacobian_from_urdf(J))

    def tip_velocity(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """Linear velocity of the tip [m/s], world axes, shape (3,)."""
        return np.asarray(self.tip_jacobian(q) @ as_vector("v", v, self.n))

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
        if not isinstance(name, str) or not self.model.existFrame(name):
            raise FrameNotFound(str(name), self.frame_names)
        return int(self.model.getFrameId(name))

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
            eig = np.linalg.eigvalsh(0.5 * (Ic + Ic.T))
            if eig.min() < -1e-12 * max(1.0, abs(eig).max()):
                raise ModelError(
                    f"body of joint {link!r} has an inertia tensor that is not positive "
                    f"semidefinite (eigenvalues {eig.tolist()}); fix its <inertia> tag"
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
    try:
        return pin.buildModelFromXML(text)
    except (RuntimeError, ValueError, IndexError, KeyError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"Pinocchio cannot build a model from URDF {source!r}: {msg}") from None


def _lock(model: Any, locked_joints: Sequence[str]) -> Any:
    if not locked_joints:
        return model
    ids = _joint_ids(model, locked_joints)
    return pin.buildReducedModel(model, ids, pin.neutral(model))


def _lock_with_geometry(
    model: Any, locked_joints: Sequence[str], visual: Any, collision: Any
) -> tuple[Any, Any, Any]:
    ids = _joint_ids(model, locked_joints)
    q0 = pin.neutral(model)
    reduced, geoms = pin.buildReducedModel(model, [visual, collision], ids, q0)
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
