"""The ``pegasus`` command line.

Every error is one line on stderr, ``pegasus: error: ...``, and a non-zero exit status (2 for
bad input, 3 for a diverged simulation); never a traceback.

This module builds the parser and runs a command; the commands themselves are in
`pegasus.cli_commands` (``check`` and the argument helpers in `pegasus.cli_support`, the
study commands in `pegasus.study.cli`).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from typing import NoReturn

from pegasus.cli_commands import (
    EXIT_BAD_INPUT,
    EXIT_DIVERGED,
    _clean,
    _one_line,
    cmd_compare,
    cmd_model,
    cmd_replay,
    cmd_simulate,
    cmd_synth,
)
from pegasus.cli_support import (
    add_set,
    cmd_check,
)
from pegasus.errors import PegasusError, SimulationDiverged


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``pegasus`` command."""
    parser = _Parser(
        prog="pegasus",
        description="Simulate and control robot arms that strike a position constraint.",
    )
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("model", help="print a robot model summary (joints, masses, M)")
    p.add_argument("--urdf", metavar="PATH", help="a URDF file (default: the Pegasus arm)")
    p.add_argument("--robot", metavar="NAME", help="an example-robot-data robot, e.g. ur5")
    p.add_argument("--tip-frame", metavar="NAME", help="the frame that touches the wall")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--fixed-base", action="store_true", help="bolt a floating base down")
    p.add_argument(
        "--keep-grippers", action="store_true", help="do not lock the gripper joints"
    )
    p.set_defaults(func=cmd_model)

    from pegasus.scenario import CONTROLLERS, MODES, bundled_scenarios

    names = ", ".join(bundled_scenarios())
    scenario_help = (
        f"a scenario file, or a bundled scenario: {names} (default: paper, the paper's "
        "experiment)"
    )
    p = sub.add_parser("check", help="check a URDF (inertias, limits, mimic joints, meshes)")
    p.add_argument("urdf", metavar="URDF", help="the URDF file")
    p.add_argument("--tip-frame", metavar="NAME", help="also load it with this tip frame")
    p.add_argument(
        "--package-dir", action="append", metavar="DIR", help="where package:// meshes live"
    )
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("simulate", help="run a scenario (default: the paper's experiment)")
    p.add_argument("scenario", nargs="?", metavar="SCENARIO.toml|NAME", help=scenario_help)
    p.add_argument(
        "--controller",
        choices=CONTROLLERS,
        help=f"the control law: {', '.join(CONTROLLERS)} (default: the scenario's)",
    )
    p.add_argument(
        "--mode",
        choices=MODES,
        help="output: only q measured (the rig); full: true velocity and friction",
    )
    p.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    p.add_argument("--json", metavar="PATH|-", help="write the metrics as JSON (- = stdout)")
    p.add_argument("--plot", metavar="PNG", help="write the paper's figures to a PNG file")
    p.add_argument("--html", metavar="HTML", help="write a self-contained Meshcat animation")
    p.add_argument(
        "--save", metavar="PATH", help="write the result to a .npz file (see `pegasus replay`)"
    )
    add_set(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("replay", help="re-render a saved result (.npz) without re-simulating")
    p.add_argument("result", metavar="RESULT.npz", help="a file written by simulate --save")
    p.add_argument("--json", metavar="PATH|-", help="write the metrics as JSON (- = stdout)")
    p.add_argument("--plot", metavar="PNG", help="write the paper's figures to a PNG file")
    p.add_argument("--html", metavar="HTML", help="write a self-contained Meshcat animation")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("compare", help="run every controller and mode on a scenario: table")
    p.add_argument("scenario", nargs="?", metavar="SCENARIO.toml|NAME", help=scenario_help)
    p.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        help=f"comma-separated controllers among {', '.join(CONTROLLERS)} (default: all)",
    )
    p.add_argument(
        "--modes", default=",".join(MODES), help=f"comma-separated modes among {', '.join(MODES)}"
    )
    p.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    p.add_argument("--json", metavar="PATH|-", help="write the rows as JSON (- = stdout)")
    p.add_argument("--plot", metavar="PNG", help="write the comparison figure to a PNG file")
    add_set(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("synth", help="H-infinity synthesis of a scenario (gamma_min, checks)")
    p.add_argument("scenario", nargs="?", metavar="SCENARIO.toml|NAME", help=scenario_help)
    p.add_argument("--json", metavar="PATH|-", help="write the design as JSON (- = stdout)")
    add_set(p)
    p.set_defaults(func=cmd_synth)
    from pegasus.study.cli import add_commands as _add_study_commands

    _add_study_commands(sub)
    return parser


def _version() -> str:
    from pegasus import __version__

    return f"pegasus {__version__}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pegasus`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            status = int(args.func(args))
        except BrokenPipeError:  # `pegasus model | head`: the reader is gone, stop quietly
            _silence_stdout()
            return EXIT_BROKEN_PIPE
        except SimulationDiverged as exc:
            return _fail(f"simulation diverged: {_one_line(exc)}", caught, EXIT_DIVERGED)
        except (PegasusError, OSError, ValueError, RecursionError) as exc:
            return _fail(_one_line(exc), caught, EXIT_BAD_INPUT)
        except KeyboardInterrupt:
            print("pegasus: interrupted", file=sys.stderr)
            return 130
    for w in _unique(caught):  # one line each, no source line
        print(f"pegasus: warning: {w}", file=sys.stderr)
    return status


EXIT_BROKEN_PIPE = 141  # as a process killed by SIGPIPE (128 + 13)


def _unique(caught: list[warnings.WarningMessage]) -> list[str]:
    return list(dict.fromkeys(_clean(" ".join(str(w.message).split())) for w in caught))


def _fail(message: str, caught: list[warnings.WarningMessage], status: int) -> int:
    """The error line, with the warnings that came before it folded in (one line)."""
    notes = _unique(caught)
    extra = f" (after warning: {'; '.join(notes)})" if notes else ""
    print(f"pegasus: error: {message}{extra}", file=sys.stderr)
    return status


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
