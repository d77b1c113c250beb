"""Scenarios: one typed, validated TOML file per experiment, and the runner.

A scenario holds every number of a run: the robot, the wall, the initial posture, the desired
force, friction, the controller and its gains, the H-infinity design, the disturbances and the
simulation settings. Keys carry their unit in the name; angles are in degrees in the file
(``_deg`` keys) and converted to radians when parsed: radians inside. An unknown section or
key, a wrong type or a non-finite number raises `ScenarioError` naming the key and the valid
ones. The paper's scenario ships with the package (`paper_scenario`); its choices are argued in
docs/paper-notes.md.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal, Union, cast, get_args, get_origin

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import PegasusError, ScenarioError, ScenarioProblems, SimulationDiverged
from pegasus.scenario_tools import did_you_mean, raise_problems, resolve_paths, resolve_per_joint

if typing.TYPE_CHECKING:
    from pegasus.simulator import IntegratorOptions

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

FloatArray = NDArray[np.float64]

#: the task-space baselines' gain keys of [controller] (each >= 0; unit in the name)
TASK_SPACE_GAINS = (
    "impedance_stiffness_normal_N_m", "impedance_stiffness_tangent_N_m",
    "impedance_damping_normal_N_s_m", "impedance_damping_tangent_N_s_m", "admittance_mass_kg",
    "admittance_damping_N_s_m", "admittance_stiffness_N_m", "admittance_inner_stiffness_N_m",
    "admittance_inner_damping_N_s_m", "parallel_stiffness_N_m", "parallel_damping_N_s_m",
    "parallel_force_gain", "parallel_force_integral_gain_1_s", "posture_stiffness_N_m_rad",
    "posture_damping_N_m_s_rad",
)
CONTROLLERS = ("smc-hinf", "smc", "computed-torque", "pd", "impedance", "admittance", "parallel")
MODES = ("output", "full")


# ------------------------------------------------------------------------------ sections
@dataclass(frozen=True)
class SimulationSpec:
    """[simulation]: horizon, control rate, integrator tolerances, metric window."""

    duration_s: float = 10.0
    control_rate_hz: float = 1000.0
    rtol: float = 1e-8
    atol: float = 1e-10
    metrics_window_s: float = 1.0
    settling_band_N: float = 0.5


@dataclass(frozen=True)
class RobotSpec:
    """[robot]: "pegasus", an example-robot-data name, or "urdf" with a path."""

    model: str = "pegasus"
    urdf: str | None = None
    tip_frame: str | None = None
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[str, ...] = ()
    lock_grippers: bool = True
    fixed_base: bool = False


@dataclass(frozen=True)
class WallSpec:
    """[wall]: the paper's plane x = x0_m, or a general plane point_m/normal."""

    stiffness_N_m: float = 1000.0
    damping_N_s_m: float = 0.0
    x0_m: float | None = 0.45
    point_m: tuple[float, ...] | None = None
    normal: tuple[float, ...] | None = None


@dataclass(frozen=True)
class InitialSpec:
    """[initial]: joint positions and velocities at t = 0 (degrees at the edge)."""

    q_deg: tuple[float, ...] = (22.5, 45.0, 45.0)
    v_deg_s: tuple[float, ...] | None = None


@dataclass(frozen=True)
class ReferenceSpec:
    """[reference]: the desired force and how q_d is found.

    q_d comes from eq (9) for the Pegasus, from inverse kinematics for other robots (the tip
    pressed F_d / k into the wall at contact_point_m, by default the projection of the
    initial tip position), or is given directly as q_d_deg.
    """

    force_N: float = 25.0
    q_d1_deg: float = 0.0
    q_d3_deg: float = 0.0
    q_d_deg: tuple[float, ...] | None = None
    contact_point_m: tuple[float, ...] | None = None
    posture_weight: float = 1e-4
    allow_initial_contact: bool = False


@dataclass(frozen=True)
class FrictionSpec:
    """[friction]: Dahl + viscous per joint (eqs 2-5), or enabled = false."""

    enabled: bool = True
    sigma0: tuple[float, ...] = (0.05, 0.05, 0.02)
    sigma1: tuple[float, ...] = (10.0, 10.0, 5.0)
    coulomb: tuple[float, ...] = (0.1, 0.1, 0.05)


@dataclass(frozen=True)
class ControllerSpec:
    """[controller]: which law, which mode, its gains, and its model of the wall.

    ``model_stiffness_scale`` and ``model_wall_offset_m`` make the controller's wall model
    wrong (k_model = scale k, plane moved by the offset along -n, into the wall): the set
    point q_d and the feed-forward -tau_c use the model, the plant uses the true wall.
    """

    kind: str = "smc-hinf"
    mode: str = "output"
    lambda_: tuple[float, ...] = (40.0, 30.0, 30.0)
    mu: tuple[float, ...] = (7.0, 9.0, 9.0)
    nu: tuple[float, ...] = (9.0, 16.0, 16.0)
    beta: tuple[float, ...] = (1.0, 1.0, 1.0)
    beta_mode: str = "torque"
    switching: str = "sign"
    boundary_layer: tuple[float, ...] = (0.0,)
    printed_law: bool = False
    contact_feedforward: str = "jacobian"
    velocity_bandwidth_rad_s: float = 300.0
    pd_kp: tuple[float, ...] = (20.0, 20.0, 20.0)
    pd_kd: tuple[float, ...] = (1.24, 1.23, 0.54)
    ct_kp: tuple[float, ...] = (289.0, 286.0, 286.0)
    ct_kd: tuple[float, ...] = (47.0, 39.0, 39.0)
    model_stiffness_scale: float = 1.0
    model_wall_offset_m: float = 0.0
    impedance_stiffness_normal_N_m: float = 1000.0
    impedance_stiffness_tangent_N_m: float = 1000.0
    impedance_damping_normal_N_s_m: float = 60.0
    impedance_damping_tangent_N_s_m: float = 60.0
    admittance_mass_kg: float = 1.0
    admittance_damping_N_s_m: float = 500.0
    admittance_stiffness_N_m: float = 0.0
    admittance_inner_stiffness_N_m: float = 3000.0
    admittance_inner_damping_N_s_m: float = 40.0
    parallel_stiffness_N_m: float = 1000.0
    parallel_damping_N_s_m: float = 60.0
    parallel_force_gain: float = 0.2
    parallel_force_integral_gain_1_s: float = 5.0
    posture_stiffness_N_m_rad: float = 2.0
    posture_damping_N_m_s_rad: float = 0.5


@dataclass(frozen=True)
class HinfSpec:
    """[hinf]: the H-infinity design of eqs (31)-(36) on the (x2, x3) model (E32)."""

    rho: float = 100.0
    gamma: float | None = None
    gamma_factor: float = 1.2
    epsilon: float = 0.0
    g1: str = "linear"
    xi0: str = "zero"


@dataclass(frozen=True)
class DisturbanceSpec:
    """[disturbances]: w1 torque sinusoids (Table 2), w0 sensor noise, w2 friction error."""

    w1_amplitude_N_m: tuple[float, ...] = (0.1, 0.1, 0.1)
    w1_omega_rad_s: float = 1.0
    w1_phase_deg: tuple[float, ...] = (0.0, 90.0, 90.0)
    w0_std_rad: float = 0.0
    w0_seed: int = 0
    w2_amplitude_N_m_s: tuple[float, ...] = (0.0,)
    w2_omega_rad_s: float = 1.0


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
        validated as if read from a file.
        """
        data = self.to_dict()
        sections = [k for k, v in data.items() if isinstance(v, dict)]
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
            data[sec][key] = list(value) if isinstance(value, tuple) else value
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
            functools.partial(_choice, "hinf.g1", h.g1, ("linear", "nonlinear")),
            functools.partial(_choice, "hinf.xi0", h.xi0, ("zero", "measured")),
            self._check_boundary_layer,
            self._check_reference_and_locks,
        ]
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
                _require, math.isfinite(value) and value >= 0,
                f"controller.{key} must be a finite number >= 0, got {value!r} (a gain of "
                "the impedance/admittance/parallel baselines; the unit is in the key)"))
        for key in ("admittance_mass_kg", "admittance_damping_N_s_m",
                    "admittance_inner_stiffness_N_m"):
            checks.append(functools.partial(
                _require, getattr(c, key) > 0,
                f"controller.{key} must be > 0, got {getattr(c, key)!r}"))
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


def _section_types() -> dict[str, type]:
    return {
        "simulation": SimulationSpec,
        "robot": RobotSpec,
        "wall": WallSpec,
        "initial": InitialSpec,
        "reference": ReferenceSpec,
        "friction": FrictionSpec,
        "controller": ControllerSpec,
        "hinf": HinfSpec,
        "disturbances": DisturbanceSpec,
    }


def _toml_key(field_name: str) -> str:
    return field_name.rstrip("_")


@functools.cache
def _section_fields(cls: type) -> tuple[dict[str, Any], dict[str, str]]:
    """The type hints of a section's dataclass and its TOML keys -> field names (once)."""
    hints = typing.get_type_hints(cls)
    return hints, {_toml_key(f.name): f.name for f in dataclasses.fields(cls)}


def _parse_section(cls: type, value: Any, where: str) -> tuple[Any, list[str]]:
    """The section built from its valid keys, and the problems of the others."""
    if not isinstance(value, dict):
        raise ScenarioError(f"{where} must be a table of keys, got {type(value).__name__}")
    hints, fields = _section_fields(cls)
    kwargs = {}
    problems = []
    for key, raw in value.items():
        if key not in fields:
            problems.append(
                f"{where}: unknown key {key!r}{did_you_mean(key, fields)}; valid keys: "
                f"{', '.join(fields)}"
            )
            continue
        name = fields[key]
        try:
            kwargs[name] = _coerce(raw, hints[name], f"{where} {key}")
        except ScenarioError as exc:
            problems.append(str(exc))
    return cls(**kwargs), problems


def _coerce(raw: Any, tp: Any, where: str) -> Any:
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        return _coerce(raw, args[0], where)
    if origin is tuple:
        if not isinstance(raw, list | tuple):
            raw = [raw]
        (elem, _) = get_args(tp)
        return tuple(_coerce(x, elem, where) for x in raw)
    if tp is float:
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ScenarioError(f"{where} must be a number, got {raw!r:.40}")
        try:
            x = float(raw)
        except OverflowError:  # an integer of hundreds of digits
            raise ScenarioError(
                f"{where} is an integer of {len(str(abs(raw)))} digits, beyond any float; "
                "give a number below 1e308"
            ) from None
        if not math.isfinite(x):
            raise ScenarioError(f"{where} must be finite, got {raw!r}")
        return x
    if tp is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ScenarioError(f"{where} must be an integer, got {raw!r}")
        return raw
    if tp is bool:
        if not isinstance(raw, bool):
            raise ScenarioError(f"{where} must be true or false, got {raw!r}")
        return raw
    if tp is str:
        if not isinstance(raw, str):
            raise ScenarioError(f"{where} must be a string, got {raw!r}")
        return raw
    raise ScenarioError(f"{where}: unsupported type {tp}")  # pragma: no cover


def _choice(key: str, value: str, options: tuple[str, ...]) -> None:
    if value not in options:
        raise ScenarioError(
            f"{key} = {value!r} is not valid{did_you_mean(value, options)}; choose one of "
            f"{', '.join(options)}"
        )


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ScenarioError(message)


MAX_CONTROL_SAMPLES = 1e9  # a run longer than this is a typo, not an experiment
MAX_GAMMA = 1e12  # the H-infinity search bound (gamma**2 must not overflow)


def _sample_budget(key: str, duration: float, rate: float) -> None:
    samples = duration * rate
    if not samples <= MAX_CONTROL_SAMPLES:
        raise ScenarioError(
            f"{key} = {duration!r} s at simulation.control_rate_hz = {rate!r} Hz is "
            f"{samples:.3g} control samples (more than {MAX_CONTROL_SAMPLES:.0e}); shorten the "
            "run or lower the rate"
        )


def _positive(key: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ScenarioError(f"{key} must be a finite number > 0, got {value!r}")


def _scenario_dir() -> Path:
    try:
        return Path(str(resources.files("pegasus.scenarios")))
    except ModuleNotFoundError:  # pragma: no cover - source tree on sys.path
        return Path(__file__).resolve().parent / "scenarios"


def bundled_scenarios() -> list[str]:
    """Names of the scenarios that ship with the package ("paper", "panda", "ur5")."""
    return sorted(f.stem for f in _scenario_dir().glob("*.toml"))


def scenario_path(name: str) -> Path:
    """Path of a bundled scenario by name: "paper", "ur5" or "panda"."""
    p = _scenario_dir() / f"{name}.toml"
    if not p.is_file():
        known = bundled_scenarios()
        raise ScenarioError(
            f"no bundled scenario {name!r}{did_you_mean(name, known)}; bundled: "
            f"{', '.join(known)} (or give the path of a .toml file)"
        )
    return p


def paper_scenario_path() -> Path:
    """Path of the bundled paper scenario ``paper.toml``."""
    return scenario_path("paper")


def paper_scenario() -> Scenario:
    """The paper's experiment (Tables 1-2 plus the documented choices)."""
    return Scenario.from_toml(paper_scenario_path())


def load_scenario(path: str | Path | None = None) -> Scenario:
    """A scenario file, a bundled scenario name ("ur5"), or the paper's when None."""
    if path is None:
        return paper_scenario()
    p = Path(path)
    if not p.exists() and p.suffix == "" and "/" not in str(path):
        return Scenario.from_toml(scenario_path(str(path)))
    return Scenario.from_toml(p)


# ------------------------------------------------------------------------------ building
@dataclass
class ScenarioSetup:
    """Everything a run needs, built from a scenario (SI units, radians)."""

    scenario: Scenario
    robot: Any
    wall: Any
    friction: Any
    q0: FloatArray
    v0: FloatArray
    q_d: FloatArray
    force_ref: float
    controller: Any
    synthesis: Any
    kind: str
    mode: str
    torque_disturbance: Any
    friction_disturbance: Any
    sensor_noise: Any


def build(
    scenario: Scenario, *, controller: str | None = None, mode: str | None = None
) -> ScenarioSetup:
    """Build robot, wall, friction, set point, H-infinity design and controller.

    Args:
        scenario: the scenario.
        controller: override of ``controller.kind`` (smc-hinf, smc, computed-torque, pd).
        mode: override of ``controller.mode`` (output, full).
    """
    from pegasus.control.baselines import ComputedTorqueController, PDGravityController
    from pegasus.control.hinf import hinf_synthesis, reduced_design_model
    from pegasus.control.reference import (
        check_initial_clearance,
        desired_configuration,
        pegasus_desired_configuration,
    )
    from pegasus.control.sliding_mode import SlidingModeController, SlidingModeGains
    from pegasus.disturbances import Sinusoid, WhiteNoise
    from pegasus.dynamics import DahlFriction, RobotModel, Wall, load_pegasus
    from pegasus.observer.hinf_observer import HinfObserver

    kind = controller or scenario.controller.kind
    _choice("--controller", kind, CONTROLLERS)
    _choice("--mode", mode or scenario.controller.mode, MODES)
    md = cast(Literal["full", "output"], mode or scenario.controller.mode)
    rs = scenario.robot
    if rs.model == "pegasus":
        robot = load_pegasus()
        if rs.tip_frame is not None:
            robot = robot.with_tip_frame(rs.tip_frame)
    elif rs.model == "urdf":
        robot = RobotModel.from_urdf(
            str(rs.urdf),
            str(rs.tip_frame),
            package_dirs=rs.package_dirs,
            locked_joints=rs.locked_joints,
            lock_grippers=rs.lock_grippers,
            fixed_base=rs.fixed_base,
        )
    else:
        robot = RobotModel.from_example_robot_data(
            rs.model, str(rs.tip_frame), locked_joints=rs.locked_joints,
            lock_grippers=rs.lock_grippers, fixed_base=rs.fixed_base,
        )
    n = robot.n
    neutral = None if rs.model == "pegasus" else np.degrees(robot.neutral()).tolist()
    lists = resolve_per_joint(scenario, n, neutral_deg=neutral)

    def per_joint(key: str, values: tuple[float, ...]) -> tuple[float, ...]:
        return lists[key]  # checked (every problem at once) by resolve_per_joint

    ws = scenario.wall
    if ws.point_m is not None and ws.normal is not None:
        wall = Wall(
            point=ws.point_m, normal=ws.normal, stiffness=ws.stiffness_N_m, damping=ws.damping_N_s_m
        )
    else:
        wall = Wall.paper(float(ws.x0_m), ws.stiffness_N_m, ws.damping_N_s_m)  # type: ignore[arg-type]
    cs0 = scenario.controller
    _positive("controller.model_stiffness_scale", cs0.model_stiffness_scale)
    model_wall = wall
    if cs0.model_stiffness_scale != 1.0 or cs0.model_wall_offset_m != 0.0:
        model_wall = Wall(point=wall.p - cs0.model_wall_offset_m * wall.n, normal=wall.n,
                          stiffness=wall.stiffness * cs0.model_stiffness_scale,
                          damping=wall.damping)
    fs = scenario.friction
    friction = None
    if fs.enabled:
        friction = DahlFriction(
            per_joint("friction.sigma0", fs.sigma0),
            per_joint("friction.sigma1", fs.sigma1),
            per_joint("friction.coulomb", fs.coulomb),
        )
    q0 = np.radians(per_joint("initial.q_deg", scenario.initial.q_deg))
    v0 = (
        np.zeros(n)
        if scenario.initial.v_deg_s is None
        else np.radians(per_joint("initial.v_deg_s", scenario.initial.v_deg_s))
    )
    ref = scenario.reference
    if ref.q_d_deg is not None:
        q_d = np.radians(per_joint("reference.q_d_deg", ref.q_d_deg))
    elif rs.model == "pegasus":
        q_d = pegasus_desired_configuration(
            ref.force_N, model_wall, q_d1=math.radians(ref.q_d1_deg),
            q_d3=math.radians(ref.q_d3_deg),
        )
    else:
        q_d = desired_configuration(robot, model_wall, ref.force_N, q_init=q0,
                                    contact_point=ref.contact_point_m,
                                    posture_weight=ref.posture_weight)
    if not ref.allow_initial_contact:
        check_initial_clearance(robot, q0, wall)

    Ts = 1.0 / scenario.simulation.control_rate_hz
    cs = scenario.controller
    synthesis = None
    ctrl: Any
    if kind in ("smc-hinf", "smc"):
        gains = SlidingModeGains(
            per_joint("controller.lambda", cs.lambda_),
            per_joint("controller.mu", cs.mu),
            per_joint("controller.nu", cs.nu),
            per_joint("controller.beta", cs.beta),
        )
        attenuator = None
        if kind == "smc-hinf":
            hs = scenario.hinf
            plant = reduced_design_model(
                gains.nu, gains.mu, np.linalg.inv(robot.mass_matrix(q_d)), hs.rho
            )
            synthesis = hinf_synthesis(
                plant, hs.gamma, gamma_factor=hs.gamma_factor, epsilon=hs.epsilon
            )
            minv = (lambda q: np.linalg.inv(robot.mass_matrix(q))) if hs.g1 == "nonlinear" else None
            attenuator = HinfObserver(
                synthesis,
                q_d,
                Ts,
                g1=hs.g1,  # type: ignore[arg-type]
                inverse_mass_matrix=minv,
                xi0=hs.xi0,  # type: ignore[arg-type]
            )
        ctrl = SlidingModeController(
            robot,
            q_d,
            gains,
            wall=model_wall,
            friction=friction,
            mode=md,
            attenuator=attenuator,
            beta_mode=cs.beta_mode,  # type: ignore[arg-type]
            switching=cs.switching,  # type: ignore[arg-type]
            boundary_layer=per_joint("controller.boundary_layer", cs.boundary_layer),
            velocity_bandwidth=cs.velocity_bandwidth_rad_s,
            contact_feedforward=cs.contact_feedforward,  # type: ignore[arg-type]
            printed_law=cs.printed_law,
        )
    elif kind == "computed-torque":
        ctrl = ComputedTorqueController(
            robot,
            q_d,
            per_joint("controller.ct_kp", cs.ct_kp),
            per_joint("controller.ct_kd", cs.ct_kd),
            wall=model_wall,
            friction=friction,
            mode=md,
            velocity_bandwidth=cs.velocity_bandwidth_rad_s,
        )
    elif kind in ("impedance", "admittance", "parallel"):
        ctrl = _task_space_controller(kind, cs, robot, q_d, model_wall, ref.force_N, md)
    else:
        ctrl = PDGravityController(
            robot,
            q_d,
            per_joint("controller.pd_kp", cs.pd_kp),
            per_joint("controller.pd_kd", cs.pd_kd),
            wall=model_wall,
            force_ref=ref.force_N,
            mode=md,
            velocity_bandwidth=cs.velocity_bandwidth_rad_s,
        )

    ds = scenario.disturbances
    w1 = w2 = w0 = None
    amp1 = per_joint("disturbances.w1_amplitude_N_m", ds.w1_amplitude_N_m)
    if any(a != 0 for a in amp1):
        w1 = Sinusoid(
            amp1,
            ds.w1_omega_rad_s,
            np.radians(per_joint("disturbances.w1_phase_deg", ds.w1_phase_deg)),
        )
    amp2 = per_joint("disturbances.w2_amplitude_N_m_s", ds.w2_amplitude_N_m_s)
    if any(a != 0 for a in amp2):
        w2 = Sinusoid(amp2, ds.w2_omega_rad_s)
    if ds.w0_std_rad > 0:
        w0 = WhiteNoise(ds.w0_std_rad, Ts, seed=ds.w0_seed, n=n)
    return ScenarioSetup(
        scenario,
        robot,
        wall,
        friction,
        q0,
        v0,
        q_d,
        ref.force_N,
        ctrl,
        synthesis,
        kind,
        md,
        w1,
        w2,
        w0,
    )


def _task_space_controller(kind: str, cs: ControllerSpec, robot: Any, q_d: FloatArray,
                           wall: Any, force: float, mode: str) -> Any:
    """The impedance, admittance or parallel baseline of ``cs`` (gains in its keys)."""
    common: dict[str, Any] = dict(posture_stiffness=cs.posture_stiffness_N_m_rad,
                  posture_damping=cs.posture_damping_N_m_s_rad, mode=mode,
                  velocity_bandwidth=cs.velocity_bandwidth_rad_s)
    if kind == "impedance":
        from pegasus.control.impedance import ImpedanceController

        return ImpedanceController(
            robot, q_d, wall.n, stiffness_normal=cs.impedance_stiffness_normal_N_m,
            stiffness_tangent=cs.impedance_stiffness_tangent_N_m,
            damping_normal=cs.impedance_damping_normal_N_s_m,
            damping_tangent=cs.impedance_damping_tangent_N_s_m, force_ref=force, **common)
    if kind == "admittance":
        from pegasus.control.admittance import AdmittanceController

        return AdmittanceController(
            robot, q_d, wall.n, mass=cs.admittance_mass_kg, damping=cs.admittance_damping_N_s_m,
            stiffness=cs.admittance_stiffness_N_m, force_ref=force,
            inner_stiffness=cs.admittance_inner_stiffness_N_m,
            inner_damping=cs.admittance_inner_damping_N_s_m, **common)
    from pegasus.control.parallel import ParallelForcePositionController

    return ParallelForcePositionController(
        robot, q_d, wall.n, position_stiffness=cs.parallel_stiffness_N_m,
        damping=cs.parallel_damping_N_s_m, force_ref=force, force_gain=cs.parallel_force_gain,
        force_integral_gain=cs.parallel_force_integral_gain_1_s, **common)


@dataclass
class ScenarioRun:
    """The outcome of `run_scenario`: the result, its metrics and the setup."""

    setup: ScenarioSetup
    result: Any
    metrics: dict[str, Any]
    error: PegasusError | None = None


def run_scenario(
    scenario: Scenario,
    *,
    controller: str | None = None,
    mode: str | None = None,
    duration: float | None = None,
    options: IntegratorOptions | None = None,
) -> ScenarioRun:
    """Build and simulate a scenario; metrics per `pegasus.metrics.closed_loop_metrics`.

    ``options`` replaces the integrator options (default: the scenario's rtol and atol,
    the other `IntegratorOptions` defaults). A diverged run raises `SimulationDiverged`
    with the partial result attached.
    """
    from pegasus.metrics import closed_loop_metrics
    from pegasus.simulator import IntegratorOptions, simulate

    if duration is not None:
        _positive("--duration", duration)
        _sample_budget("--duration", duration, scenario.simulation.control_rate_hz)
    setup = build(scenario, controller=controller, mode=mode)
    sim = scenario.simulation
    t0 = time.perf_counter()
    run_metadata = {
        "scenario": scenario.name,
        "scenario_toml": scenario.to_toml(),
        "controller": setup.kind,
        "mode": setup.mode,
        "q_d": setup.q_d.copy(),
        "force_ref_N": setup.force_ref,
    }
    try:
        result = simulate(
            setup.robot,
            q0=setup.q0,
            v0=setup.v0,
            duration=duration or sim.duration_s,
            wall=setup.wall,
            friction=setup.friction,
            controller=setup.controller,
            control_rate=sim.control_rate_hz,
            torque_disturbance=setup.torque_disturbance,
            friction_disturbance=setup.friction_disturbance,
            sensor_noise=setup.sensor_noise,
            options=options or IntegratorOptions(rtol=sim.rtol, atol=sim.atol),
            allow_initial_penetration=scenario.reference.allow_initial_contact,
        )
    except SimulationDiverged as exc:  # the partial run keeps what produced it (a saved file)
        if exc.result is not None:
            exc.result.metadata.update(run_metadata)
        raise
    result.info.setdefault("wall_time_s", time.perf_counter() - t0)
    result.metadata.update(run_metadata)
    metrics = closed_loop_metrics(
        result,
        setup.q_d,
        setup.force_ref,
        window=sim.metrics_window_s,
        settling_band=sim.settling_band_N,
    )
    if setup.synthesis is not None:
        metrics["gamma"] = float(setup.synthesis.gamma)
        metrics["gamma_min"] = float(setup.synthesis.gamma_min)
    else:
        metrics["gamma"] = None
        metrics["gamma_min"] = None
    metrics["controller"] = setup.kind
    metrics["mode"] = setup.mode
    return ScenarioRun(setup, result, metrics)
