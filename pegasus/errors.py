"""Typed exceptions of pegasus.

Every error the library raises on bad input derives from :class:`PegasusError` and from the
matching built-in exception, so ``except ValueError`` keeps working. Each message names the
problem and the fix.
"""

from __future__ import annotations

from typing import Any


class PegasusError(Exception):
    """Root of every pegasus error."""


class ModelError(PegasusError, ValueError):
    """A robot description (URDF or example-robot-data name) cannot be used."""


class ModelWarning(UserWarning):
    """A robot description loads, but something in it is suspect (see the message)."""


class ModelFileNotFound(ModelError, FileNotFoundError):
    """A URDF path does not exist."""


class FrameNotFound(PegasusError, LookupError):
    """A frame name is not in the model; ``available`` lists the valid names."""

    def __init__(self, name: str, available: list[str]) -> None:
        self.name = name
        self.available = list(available)
        shown = ", ".join(self.available[:40])
        more = "" if len(self.available) <= 40 else f", ... ({len(self.available)} in all)"
        super().__init__(
            f"frame {name!r} is not in the model; pass tip_frame= one of: {shown}{more}"
        )


class ShapeError(PegasusError, ValueError):
    """An array argument has the wrong shape or non-finite entries."""


class ParameterError(PegasusError, ValueError):
    """A physical or numerical parameter is out of its valid range."""


class CompiledPathUnsupported(ParameterError):
    """The compiled simulator (the only production path) does not support this input.

    The message names the input and the fix; ``IntegratorOptions(method="reference")`` runs
    the Pinocchio-based oracle instead (a slow path, chosen explicitly, never silently).
    """


class ScenarioError(PegasusError, ValueError):
    """A scenario file has an unknown key, a wrong type or an invalid value."""


class FloatingBase(ModelError):
    """The robot has a floating base; load it with ``fixed_base=True`` to bolt it down."""


class AmbiguousFrame(FrameNotFound):
    """A frame name matches several frames of the model; ``matches`` lists them."""

    def __init__(self, name: str, matches: list[str], available: list[str]) -> None:
        self.matches = list(matches)
        LookupError.__init__(
            self,
            f"frame {name!r} is ambiguous: the model has {len(self.matches)} frames of that "
            f"name at different places ({', '.join(self.matches)}); pass one of those (name@type) "
            "as tip_frame, or rename the frames in the URDF",
        )
        self.name = name
        self.available = list(available)


class ForceUnreachable(PegasusError, ValueError):
    """The desired contact force cannot be produced by any reachable posture."""

    def __init__(self, message: str, max_force: float | None = None) -> None:
        self.max_force = max_force
        super().__init__(message)


class InitialContact(PegasusError, ValueError):
    """The initial posture already touches or penetrates the wall."""


class InitialPenetration(InitialContact):
    """`simulate` was asked to start with the tip inside the wall; ``depth`` [m] says how deep.

    Pass ``allow_initial_penetration=True`` to start there anyway (the wall then pushes from
    the first instant, and the metrics count that as the first contact).
    """

    def __init__(self, message: str, depth: float) -> None:
        self.depth = float(depth)
        super().__init__(message)


class ScenarioProblems(ScenarioError):
    """Several problems of one scenario at once; ``problems`` lists each message."""

    def __init__(self, source: str, problems: list[str]) -> None:
        self.problems = list(problems)
        body = "; ".join(self.problems)
        super().__init__(f"{source}: {len(self.problems)} problems: {body}")


class HinfInfeasible(PegasusError, ValueError):
    """The H-infinity problem has no solution (for this gamma, or for any gamma)."""

    def __init__(self, message: str, gamma_min: float | None = None) -> None:
        self.gamma_min = gamma_min
        super().__init__(message)


class OptionalDependencyMissing(PegasusError, ImportError):
    """An optional dependency is not installed; the message names the extra."""


class ResultError(PegasusError, ValueError):
    """A simulation result cannot be used for the requested operation (empty, diverged)."""


class SimulationDiverged(PegasusError, RuntimeError):
    """The state became non-finite or exploded; ``result`` keeps the trajectory so far."""

    def __init__(self, message: str, result: Any = None) -> None:
        self.result = result
        super().__init__(message)


class PegasusWarning(UserWarning):
    """Root of the warnings pegasus issues (something refused or repaired; the run goes on)."""


class CacheWarning(PegasusWarning):
    """The code cache was refused (not private to the user) or a corrupted entry was rebuilt."""


class SampledDampingWarning(PegasusWarning):
    """A Cartesian damping beyond the sampled limit at the initial posture (not at q_d)."""


class SensorError(ParameterError):
    """A sensor model's parameter is invalid; ``key`` names it (its scenario file key).

    The message says what is wrong and how to fix it, e.g. a negative noise std or a
    low-pass cut-off at or above the control loop's Nyquist rate.
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(f"{key}: {message}")


class ForceSensorRequired(ParameterError):
    """A controller reads the measured force and the run has no force sensor.

    The controller declares it with `Controller.reads_force`. The fix: pass
    ``force_sensor=ForceSensorSpec()`` (the scenario section ``[force_sensor]``), or choose a
    controller that does not read the force.
    """


class StudyError(ParameterError):
    """A study's grid (controllers, wall errors, stiffnesses, durations) is invalid."""
