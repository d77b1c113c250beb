"""The result of a simulation: `SimulationResult` (time-major rows) and `ContactEvent`.

These are the simulator's data types. The modules that read results (`pegasus.metrics`,
`pegasus.results`, `pegasus.viz`) depend on this module, never on the simulator's loop;
its methods import those readers lazily, so there is no import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.dynamics.contact import Wall
from pegasus.dynamics.model import RobotModel

FloatArray = NDArray[np.float64]

__all__ = ["ContactEvent", "SimulationResult"]


@dataclass(frozen=True)
class ContactEvent:
    """A contact onset or release, located to 1e-12 s on the integrated trajectory.

    Attributes:
        kind: "onset" (the tip reaches the wall) or "release" (it leaves).
        time: event time [s].
        tip_velocity: tip velocity [m/s], world axes, shape (3,).
        normal_velocity: n . v_tip [m/s] (< 0 approaching at onset, > 0 at release).
        force: contact force magnitude at the event [N] (0 for a pure spring).
        q: joint positions [rad], shape (n,).
        max_gap_after: for a release, the largest gap [m] reached before the next onset
            (or the end of the run); NaN for an onset.
    """

    kind: str
    time: float
    tip_velocity: FloatArray
    normal_velocity: float
    force: float
    q: FloatArray
    max_gap_after: float = float("nan")


@dataclass
class SimulationResult:
    """Time-major record of a run: one row per control sample and per contact event.

    Attributes:
        t: times [s], shape (N,).
        q: joint positions [rad], shape (N, n).
        v: joint velocities [rad/s], shape (N, n).
        friction_state: Dahl state z [N m], shape (N, n).
        tau: torque held at that time [N m], shape (N, n).
        contact_force: wall force magnitude [N], shape (N,).
        gap: signed tip-wall distance [m], shape (N,) (> 0 separated).
        tip_position: tip position [m], world, shape (N, 3).
        is_sample: True for rows at control samples, False for rows added at events, (N,).
        events: contact onsets and releases in time order.
        measured_force: the force sensor's reading [N], world axes, shape (N, 3): at a control
            sample what the controller read (`Measurement.measured_force`), on an event row
            the last sample's reading (held); zeros in a run without a sensor
            (``info["force_sensor"]`` is then None). Zeros if not given.
        telemetry: controller signals per control sample, name -> array (K, ...), with the
            sample times under "t".
        info: run statistics (rhs evaluations, steps, rejected steps, wall time, ...).
        status: "ok" or "diverged".
    """

    robot: RobotModel
    wall: Wall | None
    control_rate: float
    t: FloatArray
    q: FloatArray
    v: FloatArray
    friction_state: FloatArray
    tau: FloatArray
    contact_force: FloatArray
    gap: FloatArray
    tip_position: FloatArray
    is_sample: NDArray[np.bool_]
    events: list[ContactEvent]
    telemetry: dict[str, FloatArray] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    status: str = "ok"
    metadata: dict[str, Any] = field(default_factory=dict)
    measured_force: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        if self.measured_force.shape == (0, 3) and len(self.t):
            self.measured_force = np.zeros((len(self.t), 3))

    @property
    def duration(self) -> float:
        """Simulated time span [s]."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    @property
    def onsets(self) -> list[ContactEvent]:
        """Contact onset events."""
        return [e for e in self.events if e.kind == "onset"]

    @property
    def releases(self) -> list[ContactEvent]:
        """Contact release events."""
        return [e for e in self.events if e.kind == "release"]

    @property
    def metrics(self) -> dict[str, Any]:
        """Summary figures (see `pegasus.metrics.basic_metrics`)."""
        from pegasus.metrics import basic_metrics

        return basic_metrics(self)

    @property
    def wall_time(self) -> float:
        """Wall-clock time of the run [s]."""
        return float(self.info.get("wall_time_s", float("nan")))

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        wt = self.wall_time
        return self.duration / wt if wt > 0 else float("inf")

    def save(self, path: Any) -> Any:
        """Write this result to an .npz file, bit-exact (see `pegasus.results.save_result`)."""
        from pegasus.results import save_result

        return save_result(self, path)

    def show(self, **kwargs: Any) -> Any:
        """Play this result in a Meshcat viewer (see `pegasus.viz`)."""
        from pegasus.viz import show_result

        return show_result(self, **kwargs)
