"""Which joints a loaded robot keeps: floating bases, gripper joints, the tip frame's id.

pegasus controls a fixed-base arm's joints to press its tip frame on a wall. Loading a robot
therefore

* refuses a floating base (a free-flyer or planar root joint) with `FloatingBase`, unless
  ``fixed_base=True``, which bolts the base at the origin (the root joint locked at identity);
* locks gripper joints by default: joints that cannot move the tip frame (fingers beyond the
  hand, say) and joints named like a gripper's (finger, gripper, jaw, claw). Controlling them
  would only add chattering joints to the law; a `ModelWarning` lists them, and
  ``lock_grippers=False`` keeps them;
* resolves the tip frame by name, with a typed error when the name is missing
  (`FrameNotFound`) or matches several frames at different places (`AmbiguousFrame`;
  ``"name@body"``, ``"name@joint"``, ``"name@fixed"`` or ``"name@op"`` picks one by type).
  Frames of one name at the same place (a link and the fixed joint that carries it, as
  URDF exporters often write) are one point: the link's frame is used.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from typing import Any

import pinocchio as pin

from pegasus.errors import AmbiguousFrame, FloatingBase, FrameNotFound, ModelError, ModelWarning

GRIPPER_NAME = re.compile(r"finger|gripper|jaw|claw", re.IGNORECASE)
_FLOATING = ("JointModelFreeFlyer", "JointModelPlanar")
_FRAME_TYPES = {
    "body": pin.FrameType.BODY,
    "joint": pin.FrameType.JOINT,
    "fixed": pin.FrameType.FIXED_JOINT,
    "op": pin.FrameType.OP_FRAME,
}


def resolve_frame(model: Any, name: str) -> int:
    """The id of the frame called ``name`` (optionally ``name@type``).

    Raises:
        FrameNotFound: no frame has that name.
        AmbiguousFrame: several frames have it and no ``@type`` tells them apart.
    """
    names = [f.name for f in model.frames]
    if not isinstance(name, str):
        raise FrameNotFound(str(name), names)
    base, _, kind = name.partition("@")
    matches = [i for i, f in enumerate(model.frames) if f.name == base]
    if kind:
        if kind not in _FRAME_TYPES:
            raise FrameNotFound(name, names)
        matches = [i for i in matches if model.frames[i].type == _FRAME_TYPES[kind]]
    if not matches:
        raise FrameNotFound(name, names)
    if len(matches) > 1 and not _coincide(model, matches):
        labels = [f"{base}@{_type_name(model.frames[i].type)}" for i in matches]
        raise AmbiguousFrame(name, labels, names)
    bodies = [i for i in matches if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or matches)[0]


def _coincide(model: Any, ids: list[int]) -> bool:
    """True if the frames are the same placement on the same joint (one point, one axis set)."""
    f0 = model.frames[ids[0]]
    return all(
        model.frames[i].parentJoint == f0.parentJoint
        and model.frames[i].placement.isApprox(f0.placement, 1e-12)
        for i in ids[1:]
    )


def _type_name(t: Any) -> str:
    for k, v in _FRAME_TYPES.items():
        if v == t:
            return k
    return str(t)


def floating_joints(model: Any) -> list[str]:
    """Names of the free-flyer or planar joints (a floating base)."""
    return [
        model.names[j] for j in range(1, model.njoints)
        if model.joints[j].shortname() in _FLOATING
    ]


def gripper_joints(model: Any, tip_frame_id: int) -> list[str]:
    """Movable joints that do not move the tip frame, or whose name says gripper/finger."""
    on_chain: set[int] = set()
    j = int(model.frames[tip_frame_id].parentJoint)
    while j > 0:
        on_chain.add(j)
        j = int(model.parents[j])
    out = []
    for j in range(1, model.njoints):
        if model.joints[j].shortname() in _FLOATING or model.joints[j].nv == 0:
            continue
        name = model.names[j]
        if j not in on_chain or GRIPPER_NAME.search(name):
            out.append(name)
    return out


def joints_to_lock(
    model: Any,
    tip_frame: str,
    locked_joints: Sequence[str],
    *,
    lock_grippers: bool,
    fixed_base: bool,
    robot: str,
) -> list[str]:
    """``locked_joints`` plus the floating base (if ``fixed_base``) and the gripper joints.

    Raises:
        FloatingBase: the model has a floating base and ``fixed_base`` is False.
    """
    names = list(locked_joints)
    floating = floating_joints(model)
    if floating and not fixed_base:
        raise FloatingBase(
            f"robot {robot!r} has a floating base (joint {floating[0]!r}, "
            f"{model.joints[model.getJointId(floating[0])].shortname()}): pegasus simulates "
            "fixed-base arms; load it with fixed_base=True (pegasus model --fixed-base; "
            "robot.fixed_base = true in a scenario) to bolt the base at the origin"
        )
    names += [f for f in floating if f not in names]
    if lock_grippers:
        fid = resolve_frame(model, tip_frame)
        grip = [g for g in gripper_joints(model, fid) if g not in names]
        if grip:
            warnings.warn(
                f"robot {robot!r}: locked the gripper joints {', '.join(grip)} at their neutral "
                f"positions (they do not move the tip frame {tip_frame!r}, or are named as a "
                "gripper's); pass lock_grippers=False to control them",
                ModelWarning,
                stacklevel=3,
            )
            names += grip
    return names


def lock_error(locked_joints: Sequence[str], exc: Exception) -> ModelError:
    """The typed error for Pinocchio's refusal to reduce a model (duplicate frame names)."""
    why = " ".join(str(exc).split())
    return ModelError(
        f"cannot lock joints {', '.join(locked_joints)}: Pinocchio refuses ({why}); a model "
        "with several frames of one name cannot be reduced: rename them in the URDF, or pass "
        "lock_grippers=False and no locked_joints"
    )
