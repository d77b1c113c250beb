"""Result files: save a `SimulationResult` to a compressed ``.npz`` and load it back.

A result file is a ``numpy.savez_compressed`` archive without pickles (it is read with
``allow_pickle=False``, so loading a file cannot execute code). It holds:

* every array of the result (``t``, ``q``, ``v``, ``friction_state``, ``tau``,
  ``contact_force``, ``gap``, ``tip_position``, ``is_sample``), bit for bit;
* the telemetry arrays and the contact events (kind, time, tip velocity, normal velocity,
  force, q, max_gap_after), one array per field;
* a JSON header (``__pegasus_result__``) with the format name and version, the pegasus,
  Pinocchio and NumPy versions, the creation date (UTC, ISO 8601), the noise seed of the
  scenario, how to rebuild the robot (bundled Pegasus, URDF path or example-robot-data name,
  tip frame, coordinate map, gravity), the wall (point, normal, stiffness, damping), the control
  rate, ``info``, ``status`` and the JSON-able ``metadata`` (the scenario's TOML text among
  them); array-valued metadata (``q_d``) are stored as arrays.

Floats survive exactly: arrays are stored in binary and the header's floats are written with
``repr`` (shortest round-trip). `load_result` rebuilds the robot and the wall from their
description, so a loaded result can be plotted or animated without re-simulating; pass
``robot=`` if its URDF has moved. A truncated, corrupted or foreign file raises
`pegasus.errors.ResultError` naming the file and the problem.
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

from pegasus import _safe_npz
from pegasus.errors import PegasusError, ResultError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

if TYPE_CHECKING:
    from pegasus.dynamics.model import RobotModel
    from pegasus.simulator import SimulationResult

FORMAT_NAME = "pegasus-result"
FORMAT_VERSION = 1
HEADER_KEY = "__pegasus_result__"

_ARRAYS = (
    "t",
    "q",
    "v",
    "friction_state",
    "tau",
    "contact_force",
    "gap",
    "tip_position",
    "is_sample",
)
_EVENT_ARRAYS = (
    "event_kind",
    "event_time",
    "event_tip_velocity",
    "event_normal_velocity",
    "event_force",
    "event_q",
    "event_max_gap_after",
)

__all__ = ["FORMAT_VERSION", "describe_robot", "load_result", "save_result"]


# ------------------------------------------------------------------------------ saving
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
    from pegasus.simulator import SimulationResult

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
    "example-robot-data" (a name). Locked joints are not recorded by `RobotModel`; they are
    taken from the scenario's ``robot.locked_joints`` when the scenario text is given.
    """
    from pegasus.dynamics import pegasus_urdf_path

    locked: list[str] = []
    package_dirs = [str(d) for d in robot.package_dirs]
    if scenario_toml:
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
        "joint_names": list(robot.joint_names),
    }


# ------------------------------------------------------------------------------ loading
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
    from pegasus.simulator import ContactEvent, SimulationResult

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
    for name in _ARRAYS:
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
        key = "robot"
        if kind == "pegasus":
            robot = RobotModel.from_urdf(
                pegasus_urdf_path(),
                tip,
                coordinates=coords,
                gravity=gravity,
                name=str(desc.get("name") or "pegasus"),
                locked_joints=locked,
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
            )
        elif kind == "example-robot-data":
            robot = RobotModel.from_example_robot_data(
                str(desc["source"]), tip, locked_joints=locked, gravity=gravity
            )
            if robot.n == coords.n:
                robot = RobotModel(
                    robot.model,
                    tip,
                    coordinates=coords,
                    name=robot.name,
                    gravity=gravity,
                    visual_model=robot.visual_model,
                    collision_model=robot.collision_model,
                )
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


# ------------------------------------------------------------------------------ helpers
def _check_header(header: dict[str, Any], where: str) -> None:
    if header.get("format") != FORMAT_NAME:
        raise ResultError(f"{where} is not a pegasus result (format {header.get('format')!r:.60})")
    version = header.get("format_version")
    if not isinstance(version, int) or version < 1 or version > FORMAT_VERSION:
        raise ResultError(
            f"{where} has format version {version!r:.40}; this pegasus reads "
            f"1..{FORMAT_VERSION}: upgrade pegasus"
        )


def _count(header: dict[str, Any], key: str, where: str) -> int:
    v = header.get(key)
    if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v < 2**40:
        raise ResultError(f"{where} has an invalid header: {key} = {v!r:.40}")
    return v


def _members(header: dict[str, Any], where: str) -> dict[str, tuple[int, ...] | None]:
    """The arrays the header declares, with the shapes it fixes (None: free)."""
    _check_header(header, where)
    rows, n, n_ev = (_count(header, k, where) for k in ("n_rows", "n_joints", "n_events"))
    tele, meta = header.get("telemetry_keys"), header.get("metadata_array_keys")
    if not isinstance(tele, list) or not isinstance(meta, list):
        raise ResultError(f"{where} has an incomplete header (no telemetry or metadata keys)")
    want: dict[str, tuple[int, ...] | None] = {
        "t": (rows,), "q": (rows, n), "v": (rows, n), "friction_state": (rows, n),
        "tau": (rows, n), "contact_force": (rows,), "gap": (rows,), "tip_position": (rows, 3),
        "is_sample": (rows,), "event_kind": (n_ev,), "event_time": (n_ev,),
        "event_tip_velocity": (n_ev, 3), "event_normal_velocity": (n_ev,),
        "event_force": (n_ev,), "event_q": (n_ev, n), "event_max_gap_after": (n_ev,),
    }
    want.update({f"telemetry_{i}": None for i in range(len(tele))})
    want.update({f"metadata_{i}": None for i in range(len(meta))})
    return want


def _read(p: Path, where: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    if p.is_dir():
        raise ResultError(f"{where} is a folder, not a result file")
    if not p.is_file():
        raise ResultError(f"{where} does not exist")
    try:
        with open(p, "rb") as fh:
            magic = fh.read(2)
    except OSError as exc:
        raise ResultError(f"{where} cannot be read: {_msg(exc)}") from None
    if magic != b"PK":
        raise ResultError(f"{where} is not a pegasus result (not an .npz archive)")
    return _safe_npz.read_members(p, where, HEADER_KEY, lambda h: _members(h, where))


STATUSES = ("ok", "diverged")


def _check_values(t: np.ndarray, control_rate: float, status: str, where: str) -> None:
    """Crafted values that would give wrong numbers or a hostile terminal: refused."""
    if not (np.isfinite(control_rate) and control_rate > 0):
        raise ResultError(f"{where} has control rate {control_rate!r} (needs a finite rate > 0)")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ResultError(f"{where}: its times t are not finite and non-decreasing; corrupted")
    if status not in STATUSES:
        raise ResultError(f"{where} has status {status[:40]!r} (not one of {STATUSES})")


def _get(arrays: dict[str, np.ndarray], key: str, where: str) -> np.ndarray:
    if key not in arrays:
        raise ResultError(f"{where} lacks the array {key!r}; the file is incomplete")
    return arrays[key]


def _numeric(x: Any, what: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.dtype.kind not in "biuf":
        raise ResultError(
            f"cannot save {what}: dtype {arr.dtype} is not numeric (result files hold no "
            "pickled objects)"
        )
    return arr


def _jsonable(value: Any, what: str) -> Any:
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int | float):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _jsonable(v, f"{what}[{k!r}]") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v, what) for v in value]
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value.tolist()
    raise ResultError(
        f"cannot save {what}: a {type(value).__name__} is not JSON data (str, number, bool, "
        "None, list, dict or numeric array)"
    )


def _versions() -> dict[str, str]:
    import pinocchio as pin

    from pegasus import __version__

    return {
        "pegasus": __version__,
        "pinocchio": str(getattr(pin, "__version__", "unknown")),
        "numpy": np.__version__,
        "python": sys.version.split()[0],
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


def _msg(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if text else type(exc).__name__
