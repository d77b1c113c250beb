"""Reading a result ``.npz`` without trusting it: header first, known members only, sizes first.

What: `read_members(path, where, header_key, expected)` opens the zip archive, reads and
parses the JSON header member alone, asks ``expected(header)`` which members the header
implies (with their shapes where it fixes them), refuses any other member, checks each
member's declared uncompressed size and its ``.npy`` header (dtype, shape) against that
before decompressing it, and bounds the total.

Why: ``numpy.load`` of an ``.npz`` decompresses whatever members it is asked for, and the
previous reader asked for all of them: a 2 MB file with one extra member of zeros made
``pegasus replay`` allocate gigabytes (deflate compresses zeros about 1000:1). Here the work
done is bounded by what the header declares, and the header's claims are bounded by the size
of the file: real result files hold float arrays, which compress about 1.2:1 (a 3 s paper run:
785 kB of arrays in a 684 kB file), so more than `MAX_RATIO` x the file size (plus
`FREE_BYTES`) is refused as a decompression bomb.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pegasus.errors import ResultError

MAX_RATIO = 64  # declared uncompressed bytes per byte of file, at most
FREE_BYTES = 64 * 2**20  # allowed on top of that [bytes]
MAX_HEADER_BYTES = 16 * 2**20  # the JSON header member [bytes]
MAX_MEMBERS = 10_000
MAX_NDIM = 4
_KINDS = "biufU"  # numeric, bool and unicode: never object (pickles)

Shape = tuple[int, ...] | None  # None: any shape (telemetry, array metadata)


def _member_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo, where: str) -> Any:
    """Open a member, read its .npy header: (stream, shape, fortran, dtype, header length)."""
    try:
        fh = zf.open(info)
    except Exception as exc:  # noqa: BLE001 - bad local header, encryption, compression
        raise ResultError(
            f"{where} is truncated or corrupted (member {info.filename!r}: {exc})"
        ) from None
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise ValueError(f"npy version {version}")
    except Exception as exc:  # noqa: BLE001 - any malformed header is a corrupted file
        fh.close()
        raise ResultError(
            f"{where}: member {info.filename!r} is not a valid array ({exc})"
        ) from None
    return fh, tuple(int(s) for s in shape), bool(fortran), np.dtype(dtype), fh.tell()


def _read_member(
    zf: zipfile.ZipFile, info: zipfile.ZipInfo, want: Shape, where: str
) -> np.ndarray:
    name = info.filename[:-4]
    fh, shape, fortran, dtype, hlen = _member_header(zf, info, where)
    with fh:
        if dtype.kind not in _KINDS or dtype.hasobject:
            raise ResultError(f"{where}: array {name!r} has dtype {dtype} (not allowed)")
        if len(shape) > MAX_NDIM:
            raise ResultError(f"{where}: array {name!r} has {len(shape)} dimensions")
        if want is not None and shape != want:
            raise ResultError(
                f"{where}: array {name!r} has shape {shape}, expected {want}; the file is "
                "corrupted"
            )
        nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if info.file_size != hlen + nbytes:
            raise ResultError(
                f"{where}: member {name!r} declares {info.file_size} bytes, its array "
                f"header {hlen + nbytes}; the file is corrupted"
            )
        try:
            data = fh.read(nbytes)
        except Exception as exc:  # noqa: BLE001 - a bad CRC, a truncated stream, ...
            raise ResultError(
                f"{where} is truncated or corrupted ({type(exc).__name__}: {exc})"
            ) from None
        if len(data) != nbytes:
            raise ResultError(f"{where} is truncated (array {name!r})")
        arr = np.frombuffer(data, dtype=dtype).copy()
        return arr.reshape(shape[::-1]).T if fortran else arr.reshape(shape)


def read_members(
    path: Path,
    where: str,
    header_key: str,
    expected: Callable[[dict[str, Any]], dict[str, Shape]],
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The parsed JSON header and the arrays it declares, read with bounded memory.

    Args:
        path: the ``.npz`` file.
        where: how to name the file in messages.
        header_key: the member holding the JSON header (a 0-d unicode array).
        expected: from the parsed header, the member names it implies and their shapes
            (None: any shape); it raises `ResultError` for a bad header.

    Returns:
        (header, arrays by name).

    Raises:
        ResultError: not a zip, a member that the header does not declare, a declared size
            or shape that does not match, too much data for the file's size, corruption.
    """
    try:
        size = path.stat().st_size
        zf = zipfile.ZipFile(path)
    except Exception as exc:  # noqa: BLE001 - BadZipFile, an unsupported zip version, ...
        raise ResultError(
            f"{where} is truncated or corrupted (not a zip archive: {exc})"
        ) from None
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_MEMBERS:
            raise ResultError(f"{where} has {len(infos)} members; not a pegasus result")
        by_name: dict[str, zipfile.ZipInfo] = {}
        for info in infos:
            if not info.filename.endswith(".npy") or info.filename[:-4] in by_name:
                raise ResultError(
                    f"{where} holds a member {info.filename!r} that a pegasus result does not "
                    "have; refused"
                )
            by_name[info.filename[:-4]] = info
        hinfo = by_name.get(header_key)
        if hinfo is None:
            raise ResultError(f"{where} is an .npz archive but not a pegasus result (no header)")
        if hinfo.file_size > MAX_HEADER_BYTES:
            raise ResultError(f"{where} has a {hinfo.file_size}-byte header; refused")
        h = _read_member(zf, hinfo, (), where)
        if h.dtype.kind != "U":
            raise ResultError(f"{where} has a malformed header")
        try:
            header = json.loads(str(h))
        except (ValueError, RecursionError) as exc:
            raise ResultError(f"{where} has a corrupted header ({type(exc).__name__})") from None
        if not isinstance(header, dict):
            raise ResultError(f"{where} is not a pegasus result (its header is not a table)")
        want = expected(header)
        extra = sorted(set(by_name) - set(want) - {header_key})
        if extra:
            raise ResultError(
                f"{where} holds members its header does not declare ({', '.join(extra[:5])}); "
                "refused"
            )
        missing = sorted(set(want) - set(by_name))
        if missing:
            raise ResultError(f"{where} lacks the array {missing[0]!r}; the file is incomplete")
        total = sum(by_name[k].file_size for k in want)
        if total > FREE_BYTES + MAX_RATIO * size:
            raise ResultError(
                f"{where} declares {total / 2**20:.0f} MiB of arrays in a "
                f"{size / 2**20:.1f} MiB file; refused as a decompression bomb"
            )
        arrays = {k: _read_member(zf, by_name[k], shape, where) for k, shape in want.items()}
    return header, arrays
