"""The ``pegasus`` command line.

Every error is one line on stderr, ``pegasus: error: ...``, and a non-zero exit status (2 for
bad input, 3 for a diverged simulation); never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from pegasus.errors import PegasusError, SimulationDiverged

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def _print_json(obj: Any, dest: str | None) -> None:
    text = json.dumps(obj, indent=2, default=_json_default)
    if dest in (None, "-"):
        print(text)
    else:
        with open(dest, "w") as fh:
            fh.write(text + "\n")


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# ----------------------------------------------------------------------------- model
def _cmd_model(args: argparse.Namespace) -> int:
    import numpy as np

    from pegasus.dynamics import RobotModel, load_pegasus

    if args.urdf is None and args.robot is None:
        if args.tip_frame is not None:
            robot = load_pegasus().with_tip_frame(args.tip_frame)
        else:
            robot = load_pegasus()
    elif args.urdf is not None:
        if args.tip_frame is None:
            raise PegasusError("--urdf needs --tip-frame NAME (the frame that touches the wall)")
        robot = RobotModel.from_urdf(args.urdf, args.tip_frame)
    else:
        if args.tip_frame is None:
            raise PegasusError("--robot needs --tip-frame NAME (the frame that touches the wall)")
        robot = RobotModel.from_example_robot_data(args.robot, args.tip_frame)
    summary = robot.summary()
    if args.json:
        _print_json(summary, "-")
        return 0
    print(
        f"robot        {summary['name']}  ({summary['dof']} joints, "
        f"{summary['coordinates']} coordinates)"
    )
    print(f"tip frame    {summary['tip_frame']}")
    print(f"gravity      {summary['gravity_m_s2']} m/s^2")
    print("joints       name            type                         lower [rad]  upper [rad]")
    for j in summary["joints"]:
        print(
            f"             {j['name']:<15} {j['type']:<28} {j['lower']:>10.4f}  {j['upper']:>10.4f}"
        )
    print(
        "link masses  "
        + ", ".join(f"{k}: {v:.4g} kg" for k, v in summary["link_masses_kg"].items())
    )
    print(f"tip at q=0   {np.round(summary['tip_position_m'], 6).tolist()} m")
    print("M(q=0) [kg m^2] =")
    with np.printoptions(precision=6, suppress=True):
        print(np.array(summary["mass_matrix"]))
    return 0


# ----------------------------------------------------------------------------- main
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
    p.set_defaults(func=_cmd_model)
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
    try:
        return int(args.func(args))
    except SimulationDiverged as exc:
        print(f"pegasus: error: simulation diverged: {_one_line(exc)}", file=sys.stderr)
        return EXIT_DIVERGED
    except PegasusError as exc:
        print(f"pegasus: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (OSError, ValueError) as exc:
        print(f"pegasus: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("pegasus: interrupted", file=sys.stderr)
        return 130


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
