"""Argument vectors: ``as_vector`` turns any input into a finite float vector of a given shape."""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import (
    ShapeError,
)

FloatArray = NDArray[np.float64]

__all__ = [
    "as_vector",
]


def as_vector(name: str, x: ArrayLike, n: int) -> FloatArray:
    """Return ``x`` as a finite float vector of shape (n,), or raise `ShapeError`."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,):
        # one dot product tests finiteness (a huge finite x overflows and takes the full test)
        if math.isfinite(float(x @ x)):
            return x
    try:
        raw = np.asarray(x)
        if raw.dtype.kind not in "iuf":  # complex, strings, booleans, objects: no silent cast
            raise TypeError(f"got an array of {raw.dtype}")
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, RecursionError, OverflowError) as exc:
        msg = " ".join(str(exc).split())[:200]
        raise ShapeError(f"{name} must be real numbers with shape ({n},): {msg}") from None
    if arr.shape != (n,):
        if arr.size == n and arr.ndim <= 2:
            arr = arr.reshape(n)
        else:
            raise ShapeError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name} has non-finite entries {arr.tolist()}; pass finite values")
    return arr


@functools.cache
def _strict_lower(n: int) -> NDArray[np.bool_]:
    """Mask of the strictly lower triangle of an (n, n) matrix (read-only)."""
    mask = np.tril(np.ones((n, n), dtype=bool), -1)
    mask.setflags(write=False)
    return mask
