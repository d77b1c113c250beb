"""The :class:`Scenario`: a whole experiment, its TOML round trip and its cross-field checks."""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import ScenarioError, ScenarioProblems, SensorError
from pegasus.scenario_tools import did_you_mean, raise_problems, resolve_paths

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib
from pegasus.scenario.parsing import (
    MAX_GAMMA,
    _choice,
    _parse_section,
    _positive,
    _require,
    _sample_budget,
)
from pegasus.scenario.sections import (
    CONTROLLERS,
    MODES,
    TASK_SPACE_GAINS,
    TASK_SPACE_POSITIVE,
    ControllerSpec,
    DisturbanceSpec,
    ForceSensorSection,
    FrictionSpec,
    HinfSpec,
    InitialSpec,
    ReferenceSpec,
    RobotSpec,
    SimulationSpec,
    WallSpec,
    _section_types,
    _toml_key,
)

FloatArray = NDArray[np.float64]

__all__ = [
    "Scenario",
]


if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class Scenario:
    """A whole experiment. Build with `Scenario.from_toml`, `from_dict` or `paper_scenario`."""

    name: str = "scenario"
    description: str = ""
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    robot: RobotSpec = field(default_factory=RobotSpec)
    wall: WallSpec = field(default_factory=WallSpec)
    initial: InitialSpec = field(default_factory=InitialSpec)
    reference: ReferenceSpec = field(default_factory=ReferenceSpec)
    friction: FrictionSpec = field(default_factory=FrictionSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    hinf: HinfSpec = field(default_factory=HinfSpec)
    disturbances: DisturbanceSpec = field(default_factory=DisturbanceSpec)
    force_sensor: ForceSensorSection | None = None  # optional section: None, no sensor

    # -------------------------------------------------------------------------- parsing
    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        """Read and validate a scenario file."""
        p = Path(path)
        if p.is_dir():
            raise ScenarioError(f"scenario file {str(p)!r} is a folder; give a .toml file")
        if not p.is_file():
            raise ScenarioError(f"scenario file {str(p)!r} does not exist")
        try:
            data = tomllib.loads(p.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"scenario file {str(p)!r} is not valid TOML: {exc}") from None
        except RecursionError:
            raise ScenarioError(
                f"scenario file {str(p)!r} nests arrays or tables too deeply; not a scenario"
            ) from None
        return cls.from_dict(resolve_paths(data, p.parent), source=str(p))

    @classmethod
    def from_toml_text(cls, text: str) -> Scenario:
        """Parse scenario TOML text."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"scenario text is not valid TOML: {exc}") from None
        except RecursionError:
            raise ScenarioError("scenario text nests arrays or tables too deeply") from None
        return cls.from_dict(data)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "scenario") -> Scenario:
        """Validate a nested dict (as read from TOML)."""
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: a scenario is a table of sections")
        kwargs: dict[str, Any] = {}
        sections = {f.name: f for f in dataclasses.fields(cls)}
        problems: list[str] = []
        for key, value in data.items():
            if key not in sections:
                problems.append(
                    f"{source}: unknown section or key {key!r}{did_you_mean(key, sections)}; "
                    f"valid: {', '.join(sections)}"
                )
                continue
            f = sections[key]
            if f.name in ("name", "description"):
                if not isinstance(value, str):
                    problems.append(f"{source}: {key!r} must be a string")
                    continue
                kwargs[key] = value
            else:
                section_cls = _section_types()[key]
                try:
                    kwargs[key], found = _parse_section(section_cls, value, f"{source}: [{key}]")
                    problems += found
                except ScenarioError as exc:
                    problems.append(str(exc))
        scenario = cls(**kwargs)  # a section that failed to parse keeps its (valid) defaults
        problems += scenario.problems()
        raise_problems(source, problems)
        return scenario

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a TOML-ready nested dict (file units: degrees)."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for f in dataclasses.fields(self):
            if f.name in ("name", "description"):
                continue
            sec = getattr(self, f.name)
            if sec is None:  # an optional section left out ([force_sensor])
                continue
            out[f.name] = {
                _toml_key(g.name): (list(v) if isinstance(v, tuple) else v)
                for g in dataclasses.fields(sec)
                if (v := getattr(sec, g.name)) is not None
            }
        return out

    def to_toml(self) -> str:
        """The scenario as TOML text (round-trips through `from_toml_text`)."""
        import tomli_w

        doc: dict[str, Any] = {"name": self.name, "description": self.description}
        doc.update({k: v for k, v in self.to_dict().items() if isinstance(v, dict)})
        try:  # a real writer: any name (newlines, quotes, control characters) is escaped
            return tomli_w.dumps(doc)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"cannot write the scenario as TOML: {exc}") from None

    def replace(self, **changes: Any) -> Scenario:
        """A copy with dotted-path changes in file units, e.g. ``{"controller.mu": [7, 9, 9]}``.

        Keys use the file's names (``controller.lambda``, ``initial.q_deg``); values are
        validated as if read from a file. A key of an optional section the scenario leaves
        out (``force_sensor.noise_std_N``) adds that section with its defaults.
        """
        data = self.to_dict()
        sections = [k for k, v in data.items() if isinstance(v, dict)] + [
            f.name for f in dataclasses.fields(self) if f.default is None
            and f.name not in data]
        problems: list[str] = []
        for path, value in changes.items():
            parts = path.split(".")
            if len(parts) == 1 and parts[0] in ("name", "description"):
                data[parts[0]] = value
                continue
            if len(parts) != 2:
                problems.append(f"scenario field {path!r} must be 'section.key'")
                continue
            sec, key = parts
            if sec not in sections:
                problems.append(
                    f"unknown scenario section {sec!r} in {path!r}{did_you_mean(sec, sections)}; "
                    f"valid: {', '.join(sections)}"
                )
                continue
            data.setdefault(sec, {})[key] = list(value) if isinstance(value, tuple) else value
        try:
            scenario = Scenario.from_dict(data, source=self.name)
        except ScenarioProblems as exc:
            problems += exc.problems
        except ScenarioError as exc:
            problems.append(str(exc))
        raise_problems(self.name, problems)
        return scenario

    # -------------------------------------------------------------------------- checks
    def validate(self) -> None:
        """Cross-field checks (choices, ranges) with the key named in the message.

        Raises:
            ScenarioError: one problem; `ScenarioProblems` (a ScenarioError) if several,
                each named.
        """
        raise_problems(self.name, self.problems())

    def problems(self) -> list[str]:
        """Every cross-field problem of the scenario (empty if it is valid)."""
        out: list[str] = []
        for check in self._checks():
            try:
                check()
            except ScenarioError as exc:
                out.append(str(exc))
        return out

    def _checks(self) -> list[Callable[[], None]]:
        """The cross-field checks, each raising `ScenarioError` on its own problem."""
        c, s, h, w, d = self.controller, self.simulation, self.hinf, self.wall, self.disturbances
        checks: list[Callable[[], None]] = [
            functools.partial(_choice, "controller.kind", c.kind, CONTROLLERS),
            functools.partial(_choice, "controller.mode", c.mode, MODES),
            functools.partial(_choice, "controller.beta_mode", c.beta_mode, ("torque", "accel")),
            functools.partial(
                _choice, "controller.switching", c.switching, ("sign", "boundary-layer")
            ),
            functools.partial(
                _choice, "controller.contact_feedforward", c.contact_feedforward,
                ("jacobian", "printed", "none"),
            ),
            functools.partial(_choice, "controller.force_feedback", c.force_feedback,
                              ("none", "integral")),
            functools.partial(_choice, "controller.force_feedforward", c.force_feedforward,
                              ("measured", "model")),
            self._check_force_feedback,
            functools.partial(_choice, "hinf.g1", h.g1, ("linear", "nonlinear")),
            functools.partial(_choice, "hinf.xi0", h.xi0, ("zero", "measured")),
            self._check_boundary_layer,
            self._check_reference_and_locks,
        ]
        checks += self._force_sensor_checks()
        for key, value in (
            ("simulation.duration_s", s.duration_s),
            ("simulation.control_rate_hz", s.control_rate_hz),
            ("simulation.rtol", s.rtol),
            ("simulation.atol", s.atol),
            ("simulation.metrics_window_s", s.metrics_window_s),
            ("simulation.settling_band_N", s.settling_band_N),
            ("wall.stiffness_N_m", w.stiffness_N_m),
            ("hinf.rho", h.rho),
            ("controller.velocity_bandwidth_rad_s", c.velocity_bandwidth_rad_s),
        ):
            checks.append(functools.partial(_positive, key, value))
        for key in TASK_SPACE_GAINS:
            value = getattr(c, key)
            checks.append(functools.partial(
                _require, value is None or (math.isfinite(value) and value >= 0),
                f"controller.{key} must be a finite number >= 0, got {value!r} (a gain of "
                "the impedance/admittance/parallel baselines; the unit is in the key)"))
        for key in TASK_SPACE_POSITIVE:
            value = getattr(c, key)
            checks.append(functools.partial(
                _require, value is None or not value <= 0,
                f"controller.{key} must be > 0, got {value!r}"))
        checks += [
            functools.partial(_require, w.damping_N_s_m >= 0,
                              "wall.damping_N_s_m must be >= 0 N s/m"),
            functools.partial(
                _require, w.x0_m is not None or (w.point_m is not None and w.normal is not None),
                "[wall] needs x0_m (the paper's plane) or point_m and normal",
            ),
            functools.partial(_require, self.reference.force_N >= 0,
                              "reference.force_N must be >= 0 N (the wall can only push)"),
            self._check_gamma,
            functools.partial(
                _require, h.gamma_factor > 1.0,
                f"hinf.gamma_factor must be > 1 (gamma = factor * gamma_min), got "
                f"{h.gamma_factor}",
            ),
            functools.partial(_require, h.epsilon >= 0, "hinf.epsilon must be >= 0"),
            functools.partial(_require, d.w0_std_rad >= 0,
                              "disturbances.w0_std_rad must be >= 0 rad"),
            functools.partial(
                _require, d.w0_seed >= 0,
                f"disturbances.w0_seed must be an integer >= 0, got {d.w0_seed}",
            ),
            functools.partial(_sample_budget, "simulation.duration_s", s.duration_s,
                              s.control_rate_hz),
            functools.partial(
                _require, not (self.robot.model == "urdf" and self.robot.urdf is None),
                "robot.model = 'urdf' needs robot.urdf = 'path/to.urdf'",
            ),
            functools.partial(
                _require, self.robot.model == "pegasus" or self.robot.tip_frame is not None,
                f"robot.model = {self.robot.model!r} needs robot.tip_frame",
            ),
        ]
        return checks

    def _force_sensor_checks(self) -> list[Callable[[], None]]:
        """[force_sensor]: each key as `ForceSensorSpec` checks it, the cut-off below Nyquist."""
        fs = self.force_sensor
        if fs is None:
            return []
        from pegasus.dynamics.force_sensor import ForceSensorSpec, check_cutoff

        def one(name: str) -> None:
            try:  # the spec's own check of that one key (the others at their defaults)
                ForceSensorSpec(**{name: getattr(fs, name)})
            except SensorError as exc:
                raise ScenarioError(str(exc)) from None

        def nyquist() -> None:
            rate = self.simulation.control_rate_hz
            if fs.cutoff_hz is None or not (math.isfinite(rate) and rate > 0):
                return  # no filter, or the rate's own check reports it
            try:
                check_cutoff(fs.cutoff_hz, rate)
            except SensorError as exc:
                raise ScenarioError(str(exc)) from None

        checks: list[Callable[[], None]] = [
            functools.partial(one, f.name) for f in dataclasses.fields(fs)]
        return [*checks, nyquist]

    def force_sensor_spec(self) -> Any:
        """The `pegasus.dynamics.force_sensor.ForceSensorSpec` of [force_sensor] (None: none)."""
        fs = self.force_sensor
        if fs is None:
            return None
        from pegasus.dynamics.force_sensor import ForceSensorSpec

        try:
            return ForceSensorSpec(**{f.name: getattr(fs, f.name)
                                      for f in dataclasses.fields(fs)})
        except SensorError as exc:
            raise ScenarioError(str(exc)) from None

    def _check_gamma(self) -> None:
        gamma = self.hinf.gamma
        if gamma is None:
            return
        _positive("hinf.gamma", gamma)
        if gamma > MAX_GAMMA:
            raise ScenarioError(
                f"hinf.gamma = {gamma!r} is above {MAX_GAMMA:g} (the synthesis "
                "searches gamma up to there); omit it to use gamma_factor * gamma_min"
            )

    def _check_force_feedback(self) -> None:
        c = self.controller
        gain, thr = c.force_integral_gain, c.force_contact_threshold_N
        if not (math.isfinite(gain) and gain >= 0):
            raise ScenarioError(
                f"controller.force_integral_gain must be a finite number >= 0 1/s (k_I, the "
                f"force loop's pole with the exact wall stiffness), got {gain!r}")
        if not (math.isfinite(thr) and thr > 0):
            raise ScenarioError(
                f"controller.force_contact_threshold_N must be a finite number > 0 N (the "
                f"force loop's contact threshold F_on), got {thr!r}")
        if c.force_feedback != "integral":
            return
        if gain <= 0:
            raise ScenarioError(
                "controller.force_feedback = 'integral' needs controller.force_integral_gain "
                "> 0 1/s; set force_feedback = 'none' for no force loop")
        if c.kind not in ("smc-hinf", "smc"):
            raise ScenarioError(
                f"controller.force_feedback = 'integral' is for the paper's law (kind "
                f"'smc-hinf' or 'smc'), not {c.kind!r}; set force_feedback = 'none'")

    def _check_boundary_layer(self) -> None:
        c = self.controller
        if any(not phi >= 0 for phi in c.boundary_layer):
            raise ScenarioError(
                f"controller.boundary_layer must be >= 0 rad/s per joint (0 with switching "
                f"= 'sign'; > 0 with switching = 'boundary-layer'), got {list(c.boundary_layer)}"
            )
        if c.switching == "boundary-layer" and any(phi <= 0 for phi in c.boundary_layer):
            raise ScenarioError(
                "controller.switching = 'boundary-layer' needs controller.boundary_layer > 0 "
                f"rad/s per joint (the width phi of sat(s / phi)), got {list(c.boundary_layer)}"
            )

    def _check_reference_and_locks(self) -> None:
        dup = sorted({j for j in self.robot.locked_joints if self.robot.locked_joints.count(j) > 1})
        if dup:
            raise ScenarioError(
                f"robot.locked_joints lists {', '.join(map(repr, dup))} more than once; "
                "name each joint once"
            )
        if self.reference.posture_weight < 0:
            raise ScenarioError("reference.posture_weight must be >= 0 m^2/rad^2")
        cp = self.reference.contact_point_m
        if cp is not None and len(cp) != 3:
            raise ScenarioError(
                f"reference.contact_point_m must be 3 numbers [x, y, z] in m, got {len(cp)}"
            )
