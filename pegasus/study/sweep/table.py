"""The sweep's results table: CSV rows, their columns, resume and the Parquet copy.

:class:`ResultTable` appends sealed rows (``row_sha``, `pegasus.study._rows`) as runs finish,
reads an interrupted table back for ``resume`` and rewrites it sorted by ``run``;
:func:`read_table` parses a finished table and :func:`write_parquet` writes its Parquet copy.
"""

from __future__ import annotations

import csv
import io
import itertools
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from pegasus import _safe_io
from pegasus.study import _rows
from pegasus.study.sweep.spec import SpecError, SweepSpec

__all__ = [
    "FIXED_COLUMNS",
    "ResultTable",
    "flatten_row",
    "read_table",
    "write_parquet",
]


FIXED_COLUMNS = ("run", "run_id", "status", "error")
TRACEBACK_KEY = "_traceback"  # in a worker's row only: written to <out>.errors.log


def flatten_row(d: dict[str, Any]) -> dict[str, Any]:
    """Lists to ``key_0 .. key_{n-1}`` columns, None to "" (CSV-ready, one level)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, list | tuple | np.ndarray):
            for i, x in enumerate(list(v)):
                out[f"{k}_{i}"] = _cell(x)
        else:
            out[k] = _cell(v)
    return out


def _cell(x: Any) -> Any:
    if x is None:
        return ""
    if isinstance(x, np.generic):
        return x.item()
    return x


class ResultTable:
    """A CSV file of sweep rows, appended, flushed and fsynced row by row.

    Every row ends with ``row_sha``, the checksum of its cells (`pegasus.study._rows`), so a
    row torn by a kill or a full disk is detected on reading (`dropped` counts them) and
    re-run. A row with new columns rewrites the file with the extended header (columns are
    only added). `finalize` rewrites it sorted by ``run`` with a canonical column order,
    through a temporary file and `os.replace`, so the file is always a valid CSV.
    """

    def __init__(self, path: str | Path, columns: Iterable[str] = FIXED_COLUMNS) -> None:
        self.path = Path(path)
        self.columns: list[str] = _rows.canonical_columns(columns, list(FIXED_COLUMNS))
        self.rows: list[dict[str, Any]] = []
        self.dropped = 0

    @classmethod
    def read(cls, path: str | Path) -> ResultTable:
        """Load an existing table (cells as strings); torn or altered rows are dropped."""
        p = Path(path)
        if p.is_dir():
            raise SpecError(f"{str(p)!r} is a folder, not a sweep results table")
        table = cls(p)
        try:
            with p.open(newline="") as fh:
                reader = csv.DictReader(fh)
                if reader.fieldnames is None or "run_id" not in reader.fieldnames:
                    raise SpecError(f"{str(p)!r} is not a sweep results table (no run_id column)")
                table.columns = list(reader.fieldnames)
                sealed = _rows.ROW_SHA in table.columns
                for row in reader:
                    if sealed and not _rows.is_sealed(row):
                        table.dropped += 1
                    elif row.get("run_id"):
                        table.rows.append(dict(row))
        except (UnicodeDecodeError, csv.Error) as exc:
            raise SpecError(f"{str(p)!r} is not a readable CSV table ({exc})") from None
        if not sealed:  # a table of an older pegasus: no checksums; its ids differ anyway
            table.columns = _rows.canonical_columns(table.columns, list(FIXED_COLUMNS))
        return table

    def start(self) -> None:
        """Write the file from the rows held (header included)."""
        self._rewrite(self.rows)

    def add(self, row: dict[str, Any]) -> None:
        """Append one row, flush and fsync; rewrite the file if the row has new columns."""
        cells = _rows.seal(row)
        self.rows.append(cells)
        new = [k for k in cells if k not in self.columns]
        if new:
            self.columns = _rows.canonical_columns(self.columns + new, list(FIXED_COLUMNS))
            self._rewrite(self.rows)
            return
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, self.columns, restval="").writerow(cells)
            fh.flush()
            os.fsync(fh.fileno())

    def finalize(self, lead: list[str]) -> None:
        """Rewrite the file sorted by run index, ``lead`` columns first.

        The column order is canonical: the same rows give the same file whatever order
        they came in.
        """
        self.rows.sort(key=lambda r: int(r["run"]))
        rest: dict[str, None] = {}
        for r in self.rows:
            rest.update(dict.fromkeys(r))
        self.columns = _rows.canonical_columns(rest, list(FIXED_COLUMNS) + lead)
        self._rewrite(self.rows)

    def _rewrite(self, rows: list[dict[str, Any]]) -> None:
        text = io.StringIO(newline="")
        w = csv.DictWriter(text, self.columns, restval="")
        w.writeheader()
        w.writerows(_rows.seal(r) for r in rows)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        _safe_io.atomic_write(self.path, text.getvalue().encode())


def write_parquet(csv_path: str | Path) -> Path | None:
    """A Parquet copy of a results CSV (same stem) if pyarrow is installed, else None."""
    try:
        import pyarrow.csv as pacsv  # type: ignore[import-not-found, import-untyped, unused-ignore]
        import pyarrow.parquet as pq  # type: ignore[import-not-found, import-untyped, unused-ignore]
    except ImportError:
        return None
    out = Path(csv_path).with_suffix(".parquet")
    pq.write_table(pacsv.read_csv(str(csv_path)), str(out))
    return out


def _param_columns(spec: SweepSpec) -> list[str]:
    for p in itertools.islice(spec.iter_points(), 1):
        return list(flatten_row(p.params))
    return []


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a results CSV with numbers parsed (cells that are not numbers stay text)."""
    return [{k: _parse_cell(v) for k, v in r.items()} for r in ResultTable.read(path).rows]


def _parse_cell(v: str) -> Any:
    if v == "":
        return None
    if v in ("True", "False"):
        return v == "True"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v
