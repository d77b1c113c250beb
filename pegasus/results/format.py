"""The result file format: its name, version and members, and the checks of what is read.

The header (``__pegasus_result__``, JSON) names the format and version and lists the arrays;
the helpers here check the header, read the archive without pickles, check the arrays and
turn metadata into JSON-able values.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from pegasus import _safe_npz
from pegasus.errors import ResultError

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "HEADER_KEY",
    "STATUSES",
]


FORMAT_NAME = "pegasus-result"
FORMAT_VERSION = 2
"""2: the force sensor's reading ``measured_force`` (rows, 3); a version-1 file (without it)
loads with zeros there (its runs had no sensor model)."""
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
    "measured_force",
)
#: the arrays each format version added (a file of an older version loads them as zeros)
_ADDED_IN = {"measured_force": 2}
_EVENT_ARRAYS = (
    "event_kind",
    "event_time",
    "event_tip_velocity",
    "event_normal_velocity",
    "event_force",
    "event_q",
    "event_max_gap_after",
)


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
    if header["format_version"] >= _ADDED_IN["measured_force"]:
        want["measured_force"] = (rows, 3)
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


def _msg(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if text else type(exc).__name__
