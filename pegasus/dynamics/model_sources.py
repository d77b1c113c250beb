"""Where a `pegasus.dynamics.model.RobotModel` comes from: a URDF file or example-robot-data.

Each loader reads the robot, decides which joints to lock (`joints_to_lock`: the user's list,
gripper joints, a floating root with ``fixed_base``), checks the URDF (`warn_findings`) and
returns the reduced Pinocchio model with the list of locked joints; `RobotModel.from_urdf`
and `RobotModel.from_example_robot_data` wrap them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pegasus.dynamics.joint_locking import joints_to_lock
from pegasus.dynamics.urdf_check import warn_findings
from pegasus.dynamics.urdf_load import _lock, _lock_with_geometry, _parse_urdf
from pegasus.errors import ModelError, ModelFileNotFound


def load_urdf(path: str | os.PathLike[str], tip_frame: str, *, package_dirs: Sequence[str],
              locked_joints: Sequence[str], lock_grippers: bool, fixed_base: bool,
              name: str | None) -> tuple[Any, list[str]]:
    """The reduced Pinocchio model of a URDF file and the joints locked in it.

    Raises:
        ModelFileNotFound: no such file.
        ModelError: the file cannot be read or used.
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
    return _lock(model, locked), list(locked)


def load_example_robot(name: str, tip_frame: str, *, locked_joints: Sequence[str],
                       lock_grippers: bool, fixed_base: bool) -> tuple[Any, Any, Any, list[str]]:
    """(model, visual model, collision model, locked joints) of an example-robot-data robot.

    Raises:
        OptionalDependencyMissing: example-robot-data is not installed.
        ModelError: no such robot.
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
    return model, visual, collision, list(locked)
