"""Loading a result file: the checked arrays, and the robot and wall rebuilt from the header."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pegasus.errors import PegasusError, ResultError
from pegasus.results.format import (
    _ADDED_IN,
    _ARRAYS,
    _EVENT_ARRAYS,
    _check_values,
    _get,
    _msg,
    _read,
)

if TYPE_CHECKING:
    from pegasus.dynamics.model import RobotModel
    from pegasus.simulation_result import SimulationResult

__all__ = [
    "load_result",
]


def load_result(
    path: str | os.PathLike[str], *, robot: RobotModel | None = None
) -> SimulationResult:
    """Read a result file written by `save_result`.

    Args:
        path: the ``.npz`` file.
        robot: the robot to attach instead of rebuilding it from the stored description
            (for a result whose URDF has moved); it must have the stored joint count.

    Returns:
        The `SimulationResult`, with ``metadata["result_file"]`` describing the file
        (path, format version, versions, creation date, seed, robot description).

    Raises:
        ResultError: the file is missing, truncated, corrupted or not a pegasus result, or
            its robot cannot be rebuilt (the message names the file and the problem).
    """
    from pegasus.dynamics.contact import Wall
    from pegasus.simulation_result import ContactEvent, SimulationResult

    p = Path(path)
    where = f"result file {str(p)!r}"
    header, arrays = _read(p, where)
    key = ""
    try:
        key = "n_rows"
        n_rows = int(header[key])
        key = "n_joints"
        n = int(header[key])
        key = "n_events"
        n_ev = int(header[key])
        key = "telemetry_keys"
        tele_keys = [str(k) for k in header[key]]
        key = "metadata_array_keys"
        meta_array_keys = [str(k) for k in header[key]]
        key = "metadata"
        metadata = dict(header[key])
        key = "info"
        info = dict(header[key])
        key = "status"
        status = str(header[key])
        key = "control_rate"
        control_rate = float(header[key])
        key = "robot"
        robot_desc = dict(header[key])
        key = "wall"
        wall_desc = header[key]
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ResultError(
            f"{where} has an incomplete header: key {key} ({_msg(exc)}); re-save it"
        ) from None

    fields: dict[str, np.ndarray] = {}
    version = int(header["format_version"])  # checked by _read
    for name in _ARRAYS:
        if version < _ADDED_IN.get(name, 1):
            fields[name] = np.zeros((n_rows, 3))  # measured_force before version 2: no sensor
            continue
        fields[name] = _get(arrays, name, where)
    expected = {
        "t": (n_rows,),
        "q": (n_rows, n),
        "v": (n_rows, n),
        "friction_state": (n_rows, n),
        "tau": (n_rows, n),
        "contact_force": (n_rows,),
        "gap": (n_rows,),
        "tip_position": (n_rows, 3),
        "is_sample": (n_rows,),
        "measured_force": (n_rows, 3),
    }
    for name, shape in expected.items():
        if fields[name].shape != shape:
            raise ResultError(
                f"{where}: array {name!r} has shape {fields[name].shape}, expected {shape}; "
                "the file is corrupted"
            )
        want_kind = "b" if name == "is_sample" else "f"
        if fields[name].dtype.kind != want_kind:
            raise ResultError(f"{where}: array {name!r} has dtype {fields[name].dtype}")

    _check_values(fields["t"], control_rate, status, where)
    ev_arrays = {name: _get(arrays, name, where) for name in _EVENT_ARRAYS}
    ev_shapes = {
        "event_kind": (n_ev,),
        "event_time": (n_ev,),
        "event_tip_velocity": (n_ev, 3),
        "event_normal_velocity": (n_ev,),
        "event_force": (n_ev,),
        "event_q": (n_ev, n),
        "event_max_gap_after": (n_ev,),
    }
    for name, shape in ev_shapes.items():
        if ev_arrays[name].shape != shape:
            raise ResultError(
                f"{where}: array {name!r} has shape {ev_arrays[name].shape}, expected {shape}"
            )
    events = []
    for i in range(n_ev):
        kind = str(ev_arrays["event_kind"][i])
        if kind not in ("onset", "release"):
            raise ResultError(f"{where}: event {i} has kind {kind!r} (not onset or release)")
        events.append(
            ContactEvent(
                kind,
                float(ev_arrays["event_time"][i]),
                np.array(ev_arrays["event_tip_velocity"][i], dtype=float),
                float(ev_arrays["event_normal_velocity"][i]),
                float(ev_arrays["event_force"][i]),
                np.array(ev_arrays["event_q"][i], dtype=float),
                float(ev_arrays["event_max_gap_after"][i]),
            )
        )
    telemetry = {key: _get(arrays, f"telemetry_{i}", where) for i, key in enumerate(tele_keys)}
    for i, key in enumerate(meta_array_keys):
        metadata[key] = _get(arrays, f"metadata_{i}", where)

    if robot is None:
        robot = _rebuild_robot(robot_desc, where)
    elif robot.n != n:
        raise ResultError(f"{where} holds a {n}-joint robot; the robot given has {robot.n}")
    elif robot_desc.get("joint_names") not in (None, list(robot.joint_names)):
        raise ResultError(
            f"{where} was recorded with joints {robot_desc.get('joint_names')}; the robot "
            f"given has {list(robot.joint_names)}: pass the robot it was recorded with"
        )
    wall = None
    if wall_desc is not None:
        try:
            wall = Wall(
                point=wall_desc["point"],
                normal=wall_desc["normal"],
                stiffness=wall_desc["stiffness"],
                damping=wall_desc["damping"],
            )
        except (PegasusError, KeyError, TypeError) as exc:
            raise ResultError(f"{where} has an invalid wall ({_msg(exc)})") from None
        # keep the stored unit normal bit for bit (Wall renormalises what it is given)
        n_stored = np.array(wall_desc["normal"], dtype=float)
        if not np.array_equal(wall.n, n_stored):
            n_stored.setflags(write=False)
            object.__setattr__(wall, "n", n_stored)
            object.__setattr__(wall, "normal", tuple(n_stored.tolist()))

    metadata["result_file"] = {
        "path": str(p),
        "format_version": header.get("format_version"),
        "versions": header.get("versions"),
        "created_utc": header.get("created_utc"),
        "seed": header.get("seed"),
        "robot": robot_desc,
    }
    return SimulationResult(
        robot=robot,
        wall=wall,
        control_rate=control_rate,
        events=events,
        telemetry=telemetry,
        info=info,
        status=status,
        metadata=metadata,
        **fields,
    )


def _rebuild_robot(desc: dict[str, Any], where: str) -> RobotModel:
    from pegasus.dynamics import CoordinateMap, RobotModel, pegasus_urdf_path

    key = "robot"
    try:
        key = "robot.kind"
        kind = str(desc["kind"])
        key = "robot.tip_frame"
        tip = str(desc["tip_frame"])
        key = "robot.T"
        T = np.array(desc["T"], dtype=float)
        key = "robot.coordinates"
        coords = CoordinateMap(T, name=str(desc["coordinates"]))
        key = "robot.gravity"
        gravity = float(desc["gravity"])
        key = "robot.locked_joints"
        locked = [str(x) for x in desc.get("locked_joints", [])]
        key = "robot.fixed_base"
        fixed = desc.get("fixed_base", False)
        if not isinstance(fixed, bool):
            raise ResultError(f"{where}: robot.fixed_base must be true or false, got {fixed!r}")
        # a file that records fixed_base lists every joint its loader locked (grippers too)
        opts: dict[str, Any] = (
            {"fixed_base": fixed, "lock_grippers": False} if "fixed_base" in desc else {}
        )
        key = "robot"
        if kind == "pegasus":
            robot = RobotModel.from_urdf(
                pegasus_urdf_path(),
                tip,
                coordinates=coords,
                gravity=gravity,
                name=str(desc.get("name") or "pegasus"),
                locked_joints=locked,
                **opts,
            )
        elif kind == "urdf":
            src = str(desc["source"])
            if not Path(src).is_file():
                raise ResultError(
                    f"{where}: its robot URDF {src!r} no longer exists; restore it, or pass "
                    "load_result(path, robot=RobotModel.from_urdf(...))"
                )
            robot = RobotModel.from_urdf(
                src,
                tip,
                coordinates=coords,
                gravity=gravity,
                name=desc.get("name"),
                package_dirs=[str(d) for d in desc.get("package_dirs", [])],
                locked_joints=locked,
                **opts,
            )
        elif kind == "example-robot-data":
            robot = RobotModel.from_example_robot_data(
                str(desc["source"]), tip, locked_joints=locked, gravity=gravity, **opts
            )
            if robot.n == coords.n:
                loaded = robot
                robot = RobotModel(
                    loaded.model,
                    tip,
                    coordinates=coords,
                    name=loaded.name,
                    gravity=gravity,
                    visual_model=loaded.visual_model,
                    collision_model=loaded.collision_model,
                )
                robot.locked_joints, robot.fixed_base = loaded.locked_joints, loaded.fixed_base
        else:
            raise ResultError(f"{where}: unknown robot kind {kind!r}")
    except ResultError:
        raise
    except PegasusError as exc:
        raise ResultError(
            f"{where}: cannot rebuild its robot ({_msg(exc)}); pass load_result(path, robot=...)"
        ) from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ResultError(
            f"{where} has an invalid robot description: header key {key} ({_msg(exc)})"
        ) from None
    names = desc.get("joint_names")
    if names is not None and list(robot.joint_names) != list(names):
        raise ResultError(
            f"{where}: the rebuilt robot has joints {robot.joint_names}, the result was "
            f"recorded with {names}; pass load_result(path, robot=...)"
        )
    return robot
