"""Joint velocity and Dahl-state for a controller, in the paper's two modes (notes E18).

* ``"full"``: the true velocity and Dahl state from the simulator (the premises of Theorem 1
  and Lemma 1).
* ``"output"``: only q is measured, as on the rig: x3 from a filtered backward difference of
  q, x4 from the Dahl model (5) driven by that estimate (the x4 rows of (35) once P and Z have
  no x4 coupling, E31-E32).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pegasus.control.base import Measurement
from pegasus.dynamics.friction import DahlFriction
from pegasus.errors import ParameterError
from pegasus.observer.velocity import DahlEstimator, FilteredDifferentiator

FloatArray = NDArray[np.float64]
Mode = Literal["full", "output"]


class JointStateEstimator:
    """(x3, x4) for a controller: true (full mode) or estimated from q (output mode).

    Args:
        n: number of joints.
        mode: "full" or "output".
        friction: the controller's friction model (None: x4 = 0).
        velocity_bandwidth: filtered-derivative corner [rad/s] (output mode).
    """

    def __init__(
        self,
        n: int,
        mode: Mode,
        friction: DahlFriction | None = None,
        velocity_bandwidth: float = 300.0,
    ) -> None:
        if mode not in ("full", "output"):
            raise ParameterError(f"mode must be 'full' or 'output', got {mode!r}")
        if friction is not None and friction.n != n:
            raise ParameterError(f"friction is for {friction.n} joints; the robot has {n}")
        if not (velocity_bandwidth > 0 and np.isfinite(velocity_bandwidth)):
            raise ParameterError(
                f"velocity_bandwidth must be > 0 rad/s, got {velocity_bandwidth!r}"
            )
        self.n = n
        self.mode: Mode = mode
        self.friction = friction
        self.velocity_bandwidth = float(velocity_bandwidth)
        self._diff: FilteredDifferentiator | None = None
        self._dahl: DahlEstimator | None = None
        self._zero = np.zeros(n)

    def reset(self, m: Measurement) -> tuple[FloatArray, FloatArray]:
        """Start from the first measurement; returns (x3, x4) at t0 (zeros in output mode)."""
        if self.mode == "full":
            return self.update(m)
        self._diff = FilteredDifferentiator(self.n, m.sample_time, self.velocity_bandwidth)
        self._diff.reset(m.q)
        if self.friction is not None:
            self._dahl = DahlEstimator(self.friction, m.sample_time)
            self._dahl.reset()
        return self._zero.copy(), self._zero.copy()

    def update(self, m: Measurement) -> tuple[FloatArray, FloatArray]:
        """(x3 [rad/s], x4 [N m]) at this sample, shape (n,) each."""
        if self.mode == "full":
            x4 = m.friction_state if self.friction is not None else self._zero
            return m.v, x4
        if self._diff is None:
            raise ParameterError("JointStateEstimator.update called before reset")
        x3 = self._diff.update(m.q)
        x4 = self._dahl.update(x3) if self._dahl is not None else self._zero
        return x3, x4

    def _update_unchecked(self, m: Measurement, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """`update` with ``q`` = m.q already validated (finite float, shape (n,))."""
        if self.mode == "full":
            x4 = m.friction_state if self.friction is not None else self._zero
            return m.v, x4
        if self._diff is None:
            raise ParameterError("JointStateEstimator.update called before reset")
        x3 = self._diff._update_unchecked(q)
        x4 = self._dahl._update_unchecked(x3) if self._dahl is not None else self._zero
        return x3, x4
