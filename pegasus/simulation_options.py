"""The integrator's options (`IntegratorOptions`): tolerances, budgets and the method."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pegasus.errors import ParameterError

__all__ = ["IntegratorOptions"]


def _real(x: object) -> bool:
    """A real number (int or float, numpy ones too), not a bool."""
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(
        x, bool | np.bool_)


_METHODS = ("auto", "compiled", "reference")


@dataclass(frozen=True)
class IntegratorOptions:
    """Tolerances of the Dormand-Prince integrator.

    Attributes:
        rtol: relative tolerance per step.
        atol: absolute tolerance per step (same unit as each state component).
        max_step: largest step [s]; None means the control period.
        event_tol: event-time tolerance [s].
        max_speed: a joint speed above this [rad/s or m/s] is a divergence.
        max_rhs_evaluations: budget of right-hand-side calls (None: unlimited).
        max_wall_time: budget of wall-clock seconds (None: unlimited).
        method: "auto" or "compiled" (the default and the production path: numba kernels of
            the plant, the step loop and the compiled laws; an input they do not support is
            a `CompiledPathUnsupported` error naming it) or "reference" (the straightforward
            Pinocchio-based plant of `pegasus.integration.plant._Plant` with the Python step
            loop: the oracle the compiled path is tested against, ~50x slower). Both take
            the same steps, so they agree to rounding. ("fast", the former pure-Python
            plant, was removed: its name gives a `ParameterError` saying so.)
        compiled_controller: with the "compiled" method, run a `SlidingModeController` (the
            paper's law, its observers and estimators; not a subclass, not the printed eq-7
            feed-forward, a linear-g1 `HinfObserver` or none) as a numba kernel too. It solves
            the same equations in the same order (torques agree with the Python object to
            ~1e-15 relative, tested) and writes its state back into the object at the end of
            the run. False keeps the Python object in the loop.
        generated_dynamics: with the "compiled" method, evaluate the robot's kinematics,
            wall contact and articulated-body algorithm with code generated for its chain
            (`pegasus.integration.codegen`: model constants folded, ~40x faster than the
            generic kernels on the Pegasus arm; agrees with Pinocchio to ~1e-12, tested).
            The first run of a robot compiles it (~1 s for the Pegasus arm), later runs and
            processes load it from the cache directory. False uses the generic recursive
            kernels.
    """

    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float | None = None
    event_tol: float = 1e-12
    max_speed: float = 1e3
    max_rhs_evaluations: int | None = None
    max_wall_time: float | None = None
    method: str = "auto"
    compiled_controller: bool = True
    generated_dynamics: bool = True

    def __post_init__(self) -> None:
        if self.method == "fast":
            raise ParameterError(
                "integrator method 'fast' (the pure-Python plant) was removed: use 'compiled' "
                "(the default) or 'reference' (the Pinocchio-based oracle)"
            )
        if self.method not in _METHODS:
            raise ParameterError(
                f"integrator method must be one of {', '.join(_METHODS)}, got {self.method!r}"
            )
        for name in ("rtol", "atol", "event_tol", "max_speed"):
            val = getattr(self, name)
            if not (isinstance(val, int | float) and math.isfinite(val) and val > 0):
                raise ParameterError(f"integrator {name} must be a finite number > 0, got {val!r}")
        if self.max_step is not None and not (_real(self.max_step) and self.max_step > 0):
            raise ParameterError(f"max_step must be > 0 s, got {self.max_step!r}")
        m = self.max_rhs_evaluations
        if m is not None and not (_real(m) and m >= 1 and m == m and m != math.inf):
            raise ParameterError(
                f"max_rhs_evaluations must be a number >= 1 (or None: unlimited), got {m!r}"
            )
        w = self.max_wall_time
        if w is not None and not (_real(w) and math.isfinite(w) and w > 0):
            raise ParameterError(
                f"max_wall_time must be a finite number of seconds > 0 (or None), got {w!r}"
            )
        for name in ("compiled_controller", "generated_dynamics"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"{name} must be True or False, got {getattr(self, name)!r}")
