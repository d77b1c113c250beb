"""Saving a `SimulationResult`: its arrays bit for bit, and a header that rebuilds the robot.

:func:`save_result` writes the ``.npz`` atomically (a temporary file, then a rename);
:func:`describe_robot` is the robot's part of the header (bundled Pegasus, URDF path or
example-robot-data name, tip frame, coordinate map, gravity).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import sys
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pegasus.errors import ResultError
from pegasus.results.format import (
    _ARRAYS,
    FORMAT_NAME,
    FORMAT_VERSION,
    HEADER_KEY,
    _jsonable,
    _numeric,
    _versions,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

if TYPE_CHECKING:
    from pegasus.dynamics.model import RobotModel
    from pegasus.simulation_result import SimulationResult

__all__ = [
    "describe_robot",
    "save_result",
]


def save_result(result: SimulationResult, path: str | os.PathLike[str]) -> Path:
    """Write ``result`` to ``path`` as a compressed ``.npz`` result file (exactly that path).

    The file is written to a temporary file next to ``path`` and then renamed, so an
    interrupted save never leaves a half-written result under the final name.

    Args:
        result: a `SimulationResult` (a diverged one too: its status is kept).
        path: the file to write; no suffix is added.

    Returns:
        The path written.

    Raises:
        ResultError: the result holds something that cannot be stored without pickling
            (an object-valued telemetry array, a non-JSON metadata value).
    """
    from pegasus.simulation_result import SimulationResult

    if not isinstance(result, SimulationResult):
        raise ResultError(f"save_result needs a SimulationResult, got {type(result).__name__}")
    p = Path(path)
    arrays: dict[str, np.ndarray] = {}
    for name in _ARRAYS:
        arrays[name] = _numeric(getattr(result, name), name)

    telemetry_keys = list(result.telemetry)
    for i, key in enumerate(telemetry_keys):
        arrays[f"telemetry_{i}"] = _numeric(result.telemetry[key], f"telemetry {key!r}")

    n = result.q.shape[1] if result.q.ndim == 2 else 0
    ev = result.events
    arrays["event_kind"] = np.array([e.kind for e in ev], dtype="<U16")
    arrays["event_time"] = np.array([e.time for e in ev], dtype=float)
    arrays["event_tip_velocity"] = np.array(
        [np.asarray(e.tip_velocity, dtype=float) for e in ev], dtype=float
    ).reshape(len(ev), 3)
    arrays["event_normal_velocity"] = np.array([e.normal_velocity for e in ev], dtype=float)
    arrays["event_force"] = np.array([e.force for e in ev], dtype=float)
    arrays["event_q"] = np.array([np.asarray(e.q, dtype=float) for e in ev], dtype=float).reshape(
        len(ev), n
    )
    arrays["event_max_gap_after"] = np.array([e.max_gap_after for e in ev], dtype=float)

    metadata_json: dict[str, Any] = {}
    metadata_array_keys: list[str] = []
    for key, value in result.metadata.items():
        if key == "result_file":  # the description added by load_result: not re-saved
            continue
        if isinstance(value, np.ndarray):
            arrays[f"metadata_{len(metadata_array_keys)}"] = _numeric(value, f"metadata {key!r}")
            metadata_array_keys.append(str(key))
        else:
            metadata_json[str(key)] = _jsonable(value, f"metadata {key!r}")

    wall = result.wall
    header = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "versions": _versions(),
        "seed": _seed(result.metadata.get("scenario_toml")),
        "robot": describe_robot(result.robot, result.metadata.get("scenario_toml")),
        "wall": None
        if wall is None
        else {
            "point": [float(x) for x in wall.p],
            "normal": [float(x) for x in wall.n],
            "stiffness": float(wall.stiffness),
            "damping": float(wall.damping),
        },
        "control_rate": float(result.control_rate),
        "status": str(result.status),
        "info": _jsonable(result.info, "info"),
        "telemetry_keys": [str(k) for k in telemetry_keys],
        "metadata": metadata_json,
        "metadata_array_keys": metadata_array_keys,
        "n_rows": int(result.t.shape[0]),
        "n_joints": int(n),
        "n_events": len(ev),
    }
    arrays[HEADER_KEY] = np.array(json.dumps(header, allow_nan=True))

    tmp = p.parent / f".{p.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
    try:
        with open(tmp, "xb") as fh:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
            fh.flush()
            os.fsync(fh.fileno())  # on the disk before the rename (a crash keeps the old file)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p


def describe_robot(robot: RobotModel, scenario_toml: str | None = None) -> dict[str, Any]:
    """How to rebuild ``robot``: its kind, source, tip frame, coordinate map and gravity.

    The kind is "pegasus" (the bundled URDF, re-resolved at load time), "urdf" (a path) or
    "example-robot-data" (a name). The locked joints are those the loader locked
    (`RobotModel.locked_joints`: named ones, grippers, a floating base), else the scenario's
    ``robot.locked_joints`` when the scenario text is given.
    """
    from pegasus.dynamics import pegasus_urdf_path

    locked: list[str] = list(getattr(robot, "locked_joints", ()))
    package_dirs = [str(d) for d in robot.package_dirs]
    if scenario_toml and not locked:
        try:
            rs = tomllib.loads(scenario_toml).get("robot", {})
            locked = [str(x) for x in rs.get("locked_joints", [])]
        except (tomllib.TOMLDecodeError, AttributeError, TypeError):
            locked = []
    if robot.urdf_path is not None:
        bundled = _same_file(robot.urdf_path, pegasus_urdf_path())
        kind = "pegasus" if bundled else "urdf"
        source: str | None = None if bundled else str(Path(robot.urdf_path).resolve())
    else:
        kind, source = "example-robot-data", robot.name
    return {
        "kind": kind,
        "source": source,
        "name": robot.name,
        "tip_frame": robot.tip_frame,
        "coordinates": robot.coordinates.name,
        "T": np.asarray(robot.coordinates.T, dtype=float).tolist(),
        "gravity": float(robot.gravity),
        "package_dirs": package_dirs,
        "locked_joints": locked,
        "fixed_base": bool(getattr(robot, "fixed_base", False)),
        "joint_names": list(robot.joint_names),
    }


def _seed(scenario_toml: Any) -> int | None:
    if not isinstance(scenario_toml, str):
        return None
    try:
        seed = tomllib.loads(scenario_toml).get("disturbances", {}).get("w0_seed")
    except (tomllib.TOMLDecodeError, AttributeError):
        return None
    return seed if isinstance(seed, int) and not isinstance(seed, bool) else None


def _same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False
