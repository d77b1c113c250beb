"""Small helpers shared by the studies built on sweeps (`rebounds`, `robustness`)."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any


def write_rows_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write ``rows`` as one CSV, columns in first-seen order, atomically (temp + rename).

    None is written as an empty cell.
    """
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, restval="")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    tmp.replace(path)


def number(x: Any) -> float | None:
    """A table cell as a finite float, or None (empty, non-numeric, bool or non-finite)."""
    if isinstance(x, bool) or x is None or x == "":
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None
