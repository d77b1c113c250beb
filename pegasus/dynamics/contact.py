"""A unilateral compliant wall touched by the robot's tip frame, eq (6) of the paper.

Convention (written once, here):

* The wall is the plane through ``point`` p_W [m, world] with unit normal ``n`` pointing *out
  of the wall*, toward the free side where the robot starts.
* The gap of the tip at p_tip is  g = n . (p_tip - p_W)  [m]: g > 0 means separated, g < 0
  means the spring at the tip is compressed by the penetration  d = -g > 0.
* While g < 0 the wall pushes the tip out along +n with magnitude

      F = k d + c dd/dt  (clamped at >= 0, the wall can only push),  f_W = F n  [N, world],

  where k is the stiffness [N/m] and c the optional damping [N s/m] (default 0: the paper's
  pure spring, F = k/2 (x_r - x0 + |x_r - x0|), eq 6). Otherwise F = 0.
* The joint torque of the contact is  tau_c = J(q)^T f_W  with J the tip's linear Jacobian in
  world axes. This is the virtual-work-consistent torque; the paper's printed eq (7), the tip
  position times -F, is dimensionally a torque but physically wrong (docs/paper-notes.md, E6).

The paper's wall x = x0 with the arm on the side x < x0 is
``Wall(point=(x0, 0, 0), normal=(-1, 0, 0), stiffness=k)``: then g = x0 - x_r and
F = k max(0, x_r - x0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import ParameterError

FloatArray = NDArray[np.float64]


def _vec3(name: str, x: ArrayLike) -> FloatArray:
    try:
        arr = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be 3 numbers (x, y, z), got {x!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be 3 finite numbers (x, y, z), got {x!r}")
    return arr


@dataclass(frozen=True, eq=False)
class Wall:
    """A compliant plane that pushes the tip along its normal (eq 6).

    Attributes:
        point: a point of the plane [m], world axes, shape (3,).
        normal: unit normal pointing toward the free side, shape (3,) (normalised here).
        stiffness: k > 0 [N/m].
        damping: c >= 0 [N s/m]; 0 is the paper's pure spring.
    """

    point: Sequence[float] | FloatArray
    normal: Sequence[float] | FloatArray
    stiffness: float
    damping: float = 0.0
    p: FloatArray = field(init=False, repr=False)
    n: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = _vec3("Wall point", self.point)
        n = _vec3("Wall normal", self.normal)
        norm = float(np.linalg.norm(n))
        if norm < 1e-9:
            raise ParameterError("Wall normal is the zero vector; give a direction (x, y, z)")
        n = n / norm
        try:
            k = float(self.stiffness)
            c = float(self.damping)
        except (TypeError, ValueError):
            raise ParameterError("Wall stiffness and damping must be numbers") from None
        if not np.isfinite(k) or k <= 0:
            raise ParameterError(
                f"Wall stiffness must be a finite k > 0 N/m, got {self.stiffness!r}"
            )
        if not np.isfinite(c) or c < 0:
            raise ParameterError(
                f"Wall damping must be finite and >= 0 N s/m, got {self.damping!r}; use 0 "
                "for the paper's pure spring"
            )
        p.setflags(write=False)
        n.setflags(write=False)
        object.__setattr__(self, "p", p)
        object.__setattr__(self, "n", n)
        object.__setattr__(self, "point", tuple(p.tolist()))
        object.__setattr__(self, "normal", tuple(n.tolist()))
        object.__setattr__(self, "stiffness", k)
        object.__setattr__(self, "damping", c)

    @classmethod
    def paper(cls, x0: float, stiffness: float, damping: float = 0.0) -> Wall:
        """The paper's wall: the plane x = x0, the arm on the side x < x0."""
        return cls(
            point=(x0, 0.0, 0.0),
            normal=(-1.0, 0.0, 0.0),
            stiffness=stiffness,
            damping=damping,
        )

    def gap(self, p_tip: FloatArray) -> float:
        """Signed distance g = n . (p_tip - p_W) [m]; > 0 separated, < 0 penetrating."""
        return float(self.n @ (p_tip - self.p))

    def force_magnitude(self, gap: float, gap_rate: float = 0.0) -> float:
        """Normal force F >= 0 [N] at gap g [m] and gap rate dg/dt [m/s] (eq 6)."""
        if gap >= 0.0:
            return 0.0
        F = -self.stiffness * gap - self.damping * gap_rate
        return F if F > 0.0 else 0.0

    def force(self, p_tip: FloatArray, v_tip: FloatArray | None = None) -> FloatArray:
        """Contact force on the tip f_W = F n [N], world axes, shape (3,)."""
        g = self.gap(p_tip)
        rate = 0.0 if v_tip is None else float(self.n @ v_tip)
        return self.force_magnitude(g, rate) * self.n

    def desired_penetration(self, force: float) -> float:
        """Static penetration d = F/k [m] that produces ``force`` [N]."""
        return float(force) / self.stiffness


class _TipModel(Protocol):
    def tip_position(self, q: ArrayLike) -> FloatArray: ...
    def tip_jacobian(self, q: ArrayLike) -> FloatArray: ...


def contact_torque(robot: _TipModel, q: ArrayLike, wall: Wall) -> tuple[float, FloatArray]:
    """Wall force magnitude F [N] and joint torque tau_c = J(q)^T F n [N m] at q (static).

    This is the model-based tau_c(q) the paper's law (13) feeds forward (notes E6, E7): it
    uses the measured q and the known k and wall plane, not a force sensor.
    """
    p = robot.tip_position(q)
    F = wall.force_magnitude(wall.gap(p))
    if F == 0.0:
        return 0.0, np.zeros(np.asarray(q).shape[0])
    return F, robot.tip_jacobian(q).T @ (F * wall.n)


def printed_eq7_torque(robot: _TipModel, q: ArrayLike, wall: Wall) -> tuple[float, FloatArray]:
    """The paper's printed eq (7), tau_c = -F (x_r, y_r, z_r): physically wrong (E6).

    Kept only as an ablation to show what the typo does; valid only for 3-joint arms.
    """
    p = robot.tip_position(q)
    F = wall.force_magnitude(wall.gap(p))
    return F, -F * p
