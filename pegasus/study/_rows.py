"""Sweep rows that can be trusted on ``--resume``: checksums, run-id inputs, size estimates.

What:

* `seal` / `is_sealed`: every row written to a sweep table carries ``row_sha``, a SHA-256
  (12 hex digits) of its non-empty cells; a row cut by a full disk or a kill during the write
  (fewer cells, a cell cut short) no longer matches and is re-run instead of being taken as
  finished.
* `inputs_digest`: the hash of everything besides the parameters that determines a run's
  result: the scenario text, the bytes of the URDF it names (or of the bundled one), the
  example-robot-data version for a robot by name, and the pegasus version. It goes into
  every run id, so a changed link mass or a new pegasus re-runs the rows.
* `check_sweep_size`: the number of runs (without building them) and the memory the table
  will hold, refused with the estimate above `MAX_RUNS` or half the machine's memory.
* `canonical_columns`: one column order for a set of rows, so that a resumed table and a
  fresh run of the same spec are the same file.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from pegasus.errors import ParameterError

ROW_SHA = "row_sha"
MAX_RUNS = 10**6  # per sweep
ROW_BYTES = 4096  # memory per row held (Python dict of ~60 cells, measured ~3 kB) [bytes]


def cell(v: Any) -> str:
    """The CSV text of one value (as `csv.writer` writes it)."""
    return "" if v is None else str(v)


def _digest(cells: dict[str, str]) -> str:
    items = sorted((k, v) for k, v in cells.items() if v != "" and k != ROW_SHA)
    return hashlib.sha256(json.dumps(items).encode()).hexdigest()[:12]


def seal(row: dict[str, Any]) -> dict[str, str]:
    """The row as CSV text, with its ``row_sha`` checksum cell."""
    cells = {k: cell(v) for k, v in row.items() if k != ROW_SHA}
    cells[ROW_SHA] = _digest(cells)
    return cells


def is_sealed(row: dict[str, Any]) -> bool:
    """True if the row read back (all cells text) holds a matching ``row_sha``."""
    if any(k is None or v is None for k, v in row.items()):  # csv: too many / too few cells
        return False
    return row.get(ROW_SHA) == _digest(row)


def canonical_columns(columns: Iterable[str], lead: list[str]) -> list[str]:
    """``lead`` (fixed and parameter columns) first, the others as they came, checksum last."""
    cols = list(dict.fromkeys(list(lead) + [c for c in columns if c != ROW_SHA]))
    return cols + [ROW_SHA]


def inputs_digest(scenario: Any) -> dict[str, Any]:
    """What besides the parameters determines a run: scenario text, robot files, versions.

    Meshes are not hashed: they only draw the robot (the dynamics read the URDF's
    inertias), so they cannot change a row.
    """
    from pegasus import __version__

    rs = scenario.robot
    files: dict[str, str] = {}
    if rs.model == "urdf" and rs.urdf:
        files["urdf"] = _file_sha(Path(rs.urdf))
    elif rs.model == "pegasus":
        from pegasus.dynamics import pegasus_urdf_path

        files["urdf"] = _file_sha(Path(pegasus_urdf_path()))
    else:
        files["example-robot-data"] = _dist_version("example-robot-data-loaders") or _dist_version(
            "example-robot-data"
        ) or "unknown"
    return {
        "scenario": hashlib.sha256(scenario.to_toml().encode()).hexdigest()[:16],
        "files": files,
        "pegasus": __version__,
    }


def _file_sha(p: Path) -> str:
    try:
        return hashlib.sha256(p.read_bytes()).hexdigest()[:16]
    except OSError:
        return f"unreadable:{p}"


def _dist_version(name: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _memory_bytes() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def check_sweep_size(count: int, where: str) -> None:
    """Refuse a sweep of ``count`` runs above `MAX_RUNS` or half the memory (the estimate)."""
    need = count * ROW_BYTES
    mem = _memory_bytes()
    if count > MAX_RUNS or (mem is not None and need > mem // 2):
        size = f"{count:.3g}" if count < 10**15 else f"about 10^{len(str(count)) - 1}"
        raise ParameterError(
            f"{where}: {size} runs; the table alone would need about "
            f"{_human(need)} of memory (at most {MAX_RUNS:,} runs per sweep): split the sweep"
            " or lower samples / num"
        )


def _human(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000:
            return f"{n:.3g} {unit}"
        n = n // 1000
    return f"{n:.3g} EB" if n < 10**6 else "more than 10^24 B"
