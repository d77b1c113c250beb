"""Helpers of the scenario files: did-you-mean, ``--set`` overrides, per-joint lists.

* `did_you_mean`: the closest valid names to a misspelt one (difflib), as a message tail.
* `parse_overrides`: ``["controller.mu=[7, 9, 9]", "robot.model=ur5"]`` -> a dict for
  `pegasus.scenario.Scenario.replace` (each value read as a TOML value, else as a string).
* `resolve_paths`: a scenario file's relative paths made relative to the file.
* `raise_problems`: one problem as `ScenarioError`, several as `ScenarioProblems`.
* `resolve_per_joint`: every per-joint list of a scenario at the robot's joint count n, or
  every length problem at once (`ScenarioProblems`). A list of one entry applies to every
  joint; a list left at its three-joint default (the Pegasus arm's) on a robot with n != 3
  joints becomes the first joint's value followed by the last value n - 1 times (Table 2's
  pattern: waist, then the elbow's value). The initial posture left at its default (the
  Pegasus's) becomes the robot's neutral configuration for any other robot.
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pegasus.errors import ScenarioError, ScenarioProblems

if TYPE_CHECKING:
    from pegasus.scenario import Scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: (section, field name, file key) of every per-joint list of a scenario.
PER_JOINT_KEYS: tuple[tuple[str, str, str], ...] = (
    ("initial", "q_deg", "initial.q_deg"),
    ("initial", "v_deg_s", "initial.v_deg_s"),
    ("reference", "q_d_deg", "reference.q_d_deg"),
    ("friction", "sigma0", "friction.sigma0"),
    ("friction", "sigma1", "friction.sigma1"),
    ("friction", "coulomb", "friction.coulomb"),
    ("controller", "lambda_", "controller.lambda"),
    ("controller", "mu", "controller.mu"),
    ("controller", "nu", "controller.nu"),
    ("controller", "beta", "controller.beta"),
    ("controller", "boundary_layer", "controller.boundary_layer"),
    ("controller", "pd_kp", "controller.pd_kp"),
    ("controller", "pd_kd", "controller.pd_kd"),
    ("controller", "ct_kp", "controller.ct_kp"),
    ("controller", "ct_kd", "controller.ct_kd"),
    ("disturbances", "w1_amplitude_N_m", "disturbances.w1_amplitude_N_m"),
    ("disturbances", "w1_phase_deg", "disturbances.w1_phase_deg"),
    ("disturbances", "w2_amplitude_N_m_s", "disturbances.w2_amplitude_N_m_s"),
)


def did_you_mean(name: str, valid: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``valid`` to ``name``, or ``""``."""
    close = difflib.get_close_matches(str(name), list(valid), n=2, cutoff=0.6)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` strings (the CLI's ``--set``) -> {dotted key: value}.

    VALUE is read as a TOML value (``3``, ``1e-7``, ``[7, 9, 9]``, ``true``, ``"a b"``);
    anything that is not one is a string (``robot.model=ur5``).

    Raises:
        ScenarioError: an item has no ``=`` or an empty key.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(
                f"--set {item!r} must be KEY=VALUE, e.g. --set controller.mu=[7,9,9] or "
                "--set simulation.duration_s=2"
            )
        raw = raw.strip()
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        out[key] = value
    return out


def resolve_per_joint(
    scenario: Scenario, n: int, *, neutral_deg: Sequence[float] | None = None
) -> dict[str, tuple[float, ...]]:
    """Every per-joint list of ``scenario`` with n entries, keyed by its file key.

    Args:
        scenario: the scenario.
        n: the robot's joint count.
        neutral_deg: the robot's neutral configuration [deg], shape (n,): the initial posture
            when ``initial.q_deg`` is left at its default (pass None for the Pegasus, whose
            default it is).

    Returns:
        {file key: tuple of n floats}; keys whose value is None (unset optional lists) are
        left out.

    Raises:
        ScenarioProblems: one or more lists have neither 1 nor n entries (all are named).
    """
    out: dict[str, tuple[float, ...]] = {}
    problems: list[str] = []
    for section, name, key in PER_JOINT_KEYS:
        spec = getattr(scenario, section)
        values = getattr(spec, name)
        if values is None:
            continue
        values = tuple(values)
        is_default = values == getattr(type(spec)(), name)  # the section's default
        if key == "initial.q_deg" and is_default and neutral_deg is not None:
            out[key] = tuple(float(x) for x in neutral_deg)
        elif len(values) == 1:
            out[key] = values * n
        elif len(values) == n:
            out[key] = values
        elif is_default and n >= 1:
            out[key] = (values[0],) + (values[-1],) * (n - 1)
        else:
            problems.append(f"{key} has {len(values)} entries; the robot has {n} joints (give "
                            f"{n} values, or one for every joint)")
    raise_problems(scenario.name, problems)
    return out


def raise_problems(source: str, problems: list[str]) -> None:
    """Raise the one problem as `ScenarioError`, several as `ScenarioProblems`."""
    if len(problems) == 1:
        raise ScenarioError(problems[0])
    if problems:
        raise ScenarioProblems(source, problems)


def resolve_paths(data: Any, base: Path) -> Any:
    """Relative ``robot.urdf`` and ``robot.package_dirs`` of a file, made relative to it."""
    robot = data.get("robot") if isinstance(data, dict) else None
    if not isinstance(robot, dict):
        return data

    def resolve(x: Any) -> Any:
        if not isinstance(x, str) or not x:
            return x
        p = Path(x).expanduser()
        return str(p if p.is_absolute() else (base / p).resolve())

    robot = dict(robot)
    if "urdf" in robot:
        robot["urdf"] = resolve(robot["urdf"])
    dirs = robot.get("package_dirs")
    if isinstance(dirs, list):
        robot["package_dirs"] = [resolve(x) for x in dirs]
    elif isinstance(dirs, str):
        robot["package_dirs"] = resolve(dirs)
    return dict(data) | {"robot": robot}
