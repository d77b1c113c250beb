"""Disturbance signals: w0 (sensor noise), w1 (joint torque), w2 (friction-model error).

A disturbance is any callable ``w(t) -> ndarray (n,)``. w1 and w2 enter the plant's
differential equation, so they should be smooth in t (sinusoids); w0 is read only at control
samples, so it may be sampled noise. `WhiteNoise` is indexed by the sample number, so its value
at a sample does not depend on how often it was called: runs are reproducible from the seed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import ParameterError

FloatArray = NDArray[np.float64]
Signal = Callable[[float], FloatArray]


def _arr(name: str, x: float | Sequence[float] | FloatArray, n: int | None = None) -> FloatArray:
    a = np.atleast_1d(np.asarray(x, dtype=float))
    if a.ndim != 1 or not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be a finite scalar or 1-D sequence, got {x!r}")
    if n is not None and a.size == 1:
        a = np.full(n, float(a[0]))
    return a


@dataclass(frozen=True, eq=False)
class Sinusoid:
    """w(t) = amplitude * sin(omega t + phase) + offset, per component.

    Attributes:
        amplitude: shape (n,) [unit of the signal].
        omega: angular frequency [rad/s], shape (n,) or scalar.
        phase: [rad], shape (n,) or scalar.
        offset: constant bias, shape (n,) or scalar.
    """

    amplitude: Sequence[float] | FloatArray
    omega: Sequence[float] | FloatArray | float = 1.0
    phase: Sequence[float] | FloatArray | float = 0.0
    offset: Sequence[float] | FloatArray | float = 0.0

    def __post_init__(self) -> None:
        a = _arr("amplitude", self.amplitude)
        n = a.size
        arrays = {"amplitude": a}
        for name in ("omega", "phase", "offset"):
            v = _arr(name, getattr(self, name), n)
            if v.size != n:
                raise ParameterError(f"{name} has {v.size} entries; amplitude has {n}")
            arrays[name] = v
        for name, v in arrays.items():
            v.setflags(write=False)
            object.__setattr__(self, name, v)

    @property
    def n(self) -> int:
        """Number of components."""
        return int(np.asarray(self.amplitude).size)

    def __call__(self, t: float) -> FloatArray:
        """Value at time t [s], shape (n,)."""
        return np.asarray(
            self.amplitude * np.sin(self.omega * t + self.phase) + self.offset  # type: ignore[operator]
        )

    def sample(self, ts: ArrayLike) -> FloatArray:
        """Values at the times ts [s], shape (len(ts), n): ``[self(t) for t in ts]`` at once."""
        t = np.asarray(ts, dtype=float)[:, None]
        return np.asarray(
            self.amplitude * np.sin(self.omega * t + self.phase) + self.offset
        )


def paper_torque_disturbance() -> Sinusoid:
    """Table 2's w1 = [0.1 sin t, 0.1 cos t, 0.1 cos t] N m (notes E1)."""
    return Sinusoid(amplitude=(0.1, 0.1, 0.1), omega=1.0, phase=(0.0, np.pi / 2, np.pi / 2))


class WhiteNoise:
    """Zero-mean Gaussian noise held over each sample of period ``sample_time``.

    The value at time t is that of sample k = floor(t / sample_time + 1e-9): draws are
    generated in blocks from ``numpy.random.default_rng(seed)``, so the sequence depends only on
    the seed.
    """

    def __init__(
        self,
        std: float | Sequence[float],
        sample_time: float,
        seed: int = 0,
        n: int | None = None,
    ) -> None:
        self.std = _arr("std", std, n)
        if np.any(self.std < 0):
            raise ParameterError(f"noise std must be >= 0, got {self.std.tolist()}")
        if not (sample_time > 0 and np.isfinite(sample_time)):
            raise ParameterError(f"noise sample_time must be > 0 s, got {sample_time}")
        self.sample_time = float(sample_time)
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)
        self._table = np.empty((0, self.std.size))

    def __call__(self, t: float) -> FloatArray:
        """Noise at time t [s], shape (n,)."""
        k = int(np.floor(t / self.sample_time + 1e-9))
        while k >= len(self._table):
            block = self._rng.standard_normal((4096, self.std.size))
            self._table = np.vstack([self._table, block])
        return np.asarray(self.std * self._table[max(k, 0)])
