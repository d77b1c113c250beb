"""The controller interface the simulator drives at a fixed sample rate.

The simulator calls a controller once per control sample t_k = k Ts with a `Measurement` and
holds the returned torque until the next sample (zero-order hold), as on the real rig. A
controller may use only what its mode allows: output-feedback controllers read ``q`` (the
measured joint positions, y = q + w0, eq 22); full-state ones also read the true velocity and
Dahl state (the paper's Theorem 1 and Lemma 1 assume those).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the rig provides at a control sample.

    Attributes:
        t: sample time [s].
        q: measured joint positions q + w0 [rad], shape (n,).
        v: true joint velocities [rad/s], shape (n,) (full-state mode only).
        friction_state: true Dahl state [N m], shape (n,) (full-state mode only).
        measured_force: contact force at the tip read by the force sensor [N], shape (3,),
            world axes (the force the wall exerts on the tip; the paper's law does not use
            it).
        sample_time: control period Ts [s].
    """

    t: float
    q: FloatArray
    v: FloatArray
    friction_state: FloatArray
    measured_force: FloatArray
    sample_time: float


class Controller(ABC):
    """A discrete-time controller: one torque per sample, held by the simulator.

    Subclasses implement `torque`; `reset` is called once with the first measurement before
    the first `torque` call; `telemetry` returns per-sample internal signals (for instance the
    sliding variable s) that the simulator records.
    """

    #: number of joints the controller drives
    n: int

    #: True if the controller reads `Measurement.measured_force` (a run needs a force sensor)
    reads_force: bool = False

    def reset(self, measurement: Measurement) -> None:  # noqa: B027 - optional hook
        """Initialise internal states from the first measurement."""

    @abstractmethod
    def torque(self, measurement: Measurement) -> FloatArray:
        """Joint torque [N m], shape (n,), to hold until the next sample."""

    def telemetry(self) -> dict[str, FloatArray]:
        """Internal signals of the last `torque` call, name -> array (recorded per sample)."""
        return {}


class ZeroTorque(Controller):
    """No actuation: tau = 0 (what the simulator uses when no controller is given)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self._zero = np.zeros(n)

    def torque(self, measurement: Measurement) -> FloatArray:
        """Zero torque, shape (n,)."""
        return self._zero
