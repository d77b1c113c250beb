"""Helpers of the ``pegasus`` command line (`pegasus.cli` uses them).

Scenarios with ``--set``, lists of names with suggestions, the ``check`` command, the joint
table and one-line warnings.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from pegasus.errors import PegasusError


def one_line(exc: BaseException) -> str:
    """An exception's message on one line."""
    return " ".join(str(exc).split())


def joint_table(joints: list[dict[str, Any]]) -> str:
    """The joints as aligned columns, as wide as the longest name and type."""
    wn = max([len("name")] + [len(j["name"]) for j in joints])
    wt = max([len("type")] + [len(j["type"]) for j in joints])
    pad = " " * len("joints       ")
    head = f"{'name':<{wn}}  {'type':<{wt}}  {'lower [rad]':>11}  {'upper [rad]':>11}"
    lines = [f"joints       {head}"]
    for j in joints:
        lines.append(
            f"{pad}{j['name']:<{wn}}  {j['type']:<{wt}}  {j['lower']:>11.4f}  {j['upper']:>11.4f}"
        )
    return "\n".join(lines)


def scenario_from_args(args: argparse.Namespace) -> Any:
    """The scenario named on the command line, with its ``--set`` overrides applied."""
    from pegasus.scenario import load_scenario
    from pegasus.scenario_tools import parse_overrides

    scenario = load_scenario(args.scenario)
    sets = getattr(args, "set", None) or []
    if sets:
        scenario = scenario.replace(**parse_overrides(sets))
    return scenario


def choices(flag: str, text: str, valid: Sequence[str]) -> list[str]:
    """A comma-separated list of ``valid`` names, or `ScenarioError` naming every bad one."""
    from pegasus.errors import ScenarioError
    from pegasus.scenario_tools import did_you_mean

    items = [x.strip() for x in text.split(",") if x.strip()]
    bad = [f"{x!r}{did_you_mean(x, valid)}" for x in items if x not in valid]
    if bad or not items:
        what = f"unknown {', '.join(bad)}" if bad else "an empty list"
        raise ScenarioError(f"{flag}: {what}; choose from {', '.join(valid)}")
    return items


def add_set(p: argparse.ArgumentParser) -> None:
    """Add the repeatable ``--set KEY=VALUE`` option to a subcommand."""
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario field (file names and units), e.g. --set "
        "controller.mu=[7,9,9] --set simulation.duration_s=2; repeatable",
    )


def cmd_check(args: argparse.Namespace) -> int:
    """``pegasus check URDF``: every finding; exit 1 if there is any, 0 if none."""
    import warnings
    from pathlib import Path

    from pegasus.dynamics import RobotModel
    from pegasus.dynamics.urdf_check import check_urdf_text, yourdfpy_findings
    from pegasus.errors import ModelFileNotFound, ModelWarning

    path = Path(args.urdf)
    if not path.is_file():
        raise ModelFileNotFound(f"URDF file {str(path)!r} does not exist; pass a .urdf file")
    text = path.read_text(errors="replace")
    dirs = args.package_dir or []
    findings = [str(f) for f in check_urdf_text(text, source=str(path), base_dir=path.parent,
                                                package_dirs=dirs)]
    extra = yourdfpy_findings(path)
    if extra is None:
        note = "yourdfpy not installed (pip install 'pegasus[check]' adds its validation)"
    else:
        note = "yourdfpy validation run"
        findings += [str(f) for f in extra]
    loaded = "not loaded (no --tip-frame)"
    if args.tip_frame is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ModelWarning)  # the findings above, once
            try:
                robot = RobotModel.from_urdf(path, args.tip_frame, package_dirs=dirs)
                loaded = f"loads in pegasus: {robot.n} joints {robot.joint_names}"
            except PegasusError as exc:
                loaded = "does not load in pegasus"
                findings.append(f"load: {one_line(exc)}")
    for f in findings:
        print(f"{path}: {f}")
    print(f"{path}: {len(findings)} finding(s); {loaded}; {note}")
    return 1 if findings else 0


def show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    """Warnings on the command line: one ``pegasus: warning: ...`` line on stderr."""
    print(f"pegasus: warning: {' '.join(str(message).split())}", file=file or sys.stderr)
