"""The commands of the ``pegasus`` command line: model, simulate, replay, compare and synth.

(``check`` is in `pegasus.cli_support`; ``sweep``, ``tune`` and ``rebounds`` in
`pegasus.study.cli`.)

Each ``cmd_*`` takes the parsed arguments and returns the exit status; `pegasus.cli` builds
the parser and turns errors into one line on stderr.

The exit statuses and the terminal-safe text helpers (``_clean``, ``_one_line``) shared with
`pegasus.cli` live here too.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from pegasus.cli_support import (
    choices,
    joint_table,
    scenario_from_args,
)
from pegasus.errors import PegasusError, SimulationDiverged

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_DIVERGED",
    "cmd_compare",
    "cmd_model",
    "cmd_replay",
    "cmd_simulate",
    "cmd_synth",
]


EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3


def _one_line(exc: BaseException) -> str:
    return _clean(" ".join(str(exc).split()))


def _clean(text: Any) -> str:
    """``text`` safe for a terminal: control characters (ANSI escapes) shown escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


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


def cmd_model(args: argparse.Namespace) -> int:
    """``pegasus model``: a robot model summary (joints, masses, tip frame, M)."""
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
        robot = RobotModel.from_urdf(args.urdf, args.tip_frame, fixed_base=args.fixed_base,
                                     lock_grippers=not args.keep_grippers)
    else:
        if args.tip_frame is None:
            raise PegasusError("--robot needs --tip-frame NAME (the frame that touches the wall)")
        robot = RobotModel.from_example_robot_data(args.robot, args.tip_frame,
                                                   fixed_base=args.fixed_base,
                                                   lock_grippers=not args.keep_grippers)
    summary = robot.summary()
    if args.json:
        _print_json(summary, "-")
        return 0
    print(
        f"robot        {_clean(summary['name'])}  ({summary['dof']} joints, "
        f"{summary['coordinates']} coordinates)"
    )
    print(f"tip frame    {_clean(summary['tip_frame'])}")
    print(f"gravity      {summary['gravity_m_s2']} m/s^2")
    print(joint_table([{**j, "name": _clean(j["name"])} for j in summary["joints"]]))
    print(
        "link masses  "
        + ", ".join(f"{k}: {v:.4g} kg" for k, v in summary["link_masses_kg"].items())
    )
    print(f"tip at q=0   {np.round(summary['tip_position_m'], 6).tolist()} m")
    print("M(q=0) [kg m^2] =")
    with np.printoptions(precision=6, suppress=True):
        print(np.array(summary["mass_matrix"]))
    return 0


JSON_KEYS = (
    "rebounds",
    "contacts",
    "first_impact_time_s",
    "impact_velocity_m_s",
    "peak_force_N",
    "final_force_N",
    "force_error_N",
    "force_ripple_N",
    "joint_error_rad",
    "joint_error_deg",
    "settling_time_s",
    "gamma",
    "gamma_min",
    "control_rate_hz",
    "wall_time_s",
    "real_time_factor",
    "compile_time_s",
    "initial_contact",
    "controller",
    "mode",
    "duration_s",
    "rhs_evaluations",
    "status",
)


def cmd_simulate(args: argparse.Namespace) -> int:
    """``pegasus simulate``: run a scenario (default: the paper's experiment)."""
    from pegasus.scenario import run_scenario

    scenario = scenario_from_args(args)
    try:
        run = run_scenario(
            scenario, controller=args.controller, mode=args.mode, duration=args.duration
        )
    except SimulationDiverged as exc:
        if args.save and exc.result is not None:
            from pegasus.results import save_result

            save_result(exc.result, args.save)  # the partial trajectory, status "diverged"
        if args.json and exc.result is not None:
            from pegasus.metrics import basic_metrics

            _print_json(basic_metrics(exc.result) | {"error": _one_line(exc)}, args.json)
        raise
    if args.save:
        from pegasus.results import save_result

        for key in ("gamma", "gamma_min"):
            if run.metrics.get(key) is not None:
                run.result.metadata[key] = run.metrics[key]
        save_result(run.result, args.save)
    metrics = {k: run.metrics.get(k) for k in JSON_KEYS}
    metrics["scenario"] = scenario.name
    metrics["q_d_rad"] = run.setup.q_d.tolist()
    metrics["events"] = [
        {"kind": e.kind, "time_s": e.time, "normal_velocity_m_s": e.normal_velocity}
        for e in run.result.events
    ]
    if args.plot:
        from pegasus.viz.figures import plot_result

        plot_result(run.result, args.plot)
    if args.html:
        from pegasus.viz.meshcat_viewer import export_html

        export_html(run.result, args.html)
    if args.json:
        _print_json(metrics, args.json)
    if args.json != "-":
        _print_summary(metrics, args)
    return 0


def _print_summary(m: dict[str, Any], args: argparse.Namespace) -> None:
    import numpy as np

    def fmt(x: Any, spec: str = ".4g") -> str:
        return "-" if x is None else format(x, spec)

    print(
        f"scenario {_clean(m['scenario'])}: {m['controller']} ({m['mode']} feedback), "
        f"{m['duration_s']:g} s at {m['control_rate_hz']:g} Hz"
    )
    print(
        f"  contacts {m['contacts']}, rebounds {m['rebounds']}, first impact "
        f"{fmt(m['first_impact_time_s'])} s at {fmt(m['impact_velocity_m_s'])} m/s"
    )
    print(
        f"  peak force {fmt(m['peak_force_N'])} N, final force {fmt(m['final_force_N'], '.4f')}"
        f" N (error {fmt(m['force_error_N'], '+.4f')} N), settling {fmt(m['settling_time_s'])} s"
    )
    err = np.round(m["joint_error_deg"], 4).tolist()
    print(f"  joint errors over the last second {err} deg")
    if m["gamma"] is not None:
        print(f"  H-infinity gamma {m['gamma']:.6g} (gamma_min {m['gamma_min']:.6g})")
    compiling = m.get("compile_time_s") or 0.0
    extra = f"; numba compile and cache load {compiling:.3g} s more" if compiling >= 0.05 else ""
    print(
        f"  wall time {m['wall_time_s']:.3g} s ({m['real_time_factor']:.3g}x real time{extra})"
    )
    for flag, what in (
        (args.plot, "figure"),
        (args.html, "animation"),
        (getattr(args, "save", None), "result"),
    ):
        if flag:
            print(f"  wrote {what} {flag}")


def cmd_replay(args: argparse.Namespace) -> int:
    """``pegasus replay``: re-render a saved result (.npz) without re-simulating."""
    from pegasus.metrics import basic_metrics, closed_loop_metrics
    from pegasus.results import load_result

    result = load_result(args.result)
    md = result.metadata
    diverged = result.status != "ok"
    if md.get("q_d") is not None and md.get("force_ref_N") is not None and len(result.t):
        window, band = _metric_settings(md.get("scenario_toml"))
        m = closed_loop_metrics(
            result, md["q_d"], float(md["force_ref_N"]), window=window, settling_band=band
        )
    else:
        m = basic_metrics(result)
    for key in ("gamma", "gamma_min", "controller", "mode"):
        m.setdefault(key, md.get(key))
    metrics: dict[str, Any] = {k: m.get(k) for k in JSON_KEYS}
    metrics["scenario"] = md.get("scenario", "-")
    q_d = md.get("q_d")
    metrics["q_d_rad"] = None if q_d is None else [float(x) for x in q_d]
    metrics["events"] = [
        {"kind": e.kind, "time_s": e.time, "normal_velocity_m_s": e.normal_velocity}
        for e in result.events
    ]
    if args.plot:
        from pegasus.viz.figures import plot_result

        plot_result(result, args.plot, allow_diverged=diverged)
    if args.html:
        from pegasus.viz.meshcat_viewer import export_html

        export_html(result, args.html, allow_diverged=diverged)
    if args.json:
        _print_json(metrics, args.json)
    if args.json == "-":
        return 0
    saved = md.get("result_file", {})
    print(
        f"result {_clean(args.result)}: scenario {_clean(metrics['scenario'])}, status "
        f"{_clean(result.status)}, saved {_clean(saved.get('created_utc', '-'))} by pegasus "
        f"{_clean((saved.get('versions') or {}).get('pegasus', '-'))}"
    )
    print(
        f"  {metrics['duration_s']:g} s at {metrics['control_rate_hz']:g} Hz, contacts "
        f"{metrics['contacts']}, rebounds {metrics['rebounds']}, peak force "
        f"{metrics['peak_force_N']:.4g} N"
    )
    if metrics.get("final_force_N") is not None:
        print(f"  final force {metrics['final_force_N']:.4f} N")
    for flag, what in ((args.plot, "figure"), (args.html, "animation")):
        if flag:
            print(f"  wrote {what} {flag}")
    return 0


def _metric_settings(scenario_toml: Any) -> tuple[float, float]:
    """(metrics_window_s, settling_band_N) of a stored scenario, or the defaults."""
    from pegasus.errors import ResultError
    from pegasus.scenario import Scenario, SimulationSpec

    default = SimulationSpec()
    if isinstance(scenario_toml, str):
        try:
            sim = Scenario.from_toml_text(scenario_toml).simulation
        except PegasusError as exc:  # never silently fall back to other metric windows
            raise ResultError(
                f"the result's stored scenario cannot be read ({_one_line(exc)}); its metric "
                "window is unknown: re-run the scenario with this pegasus"
            ) from None
        return sim.metrics_window_s, sim.settling_band_N
    return default.metrics_window_s, default.settling_band_N


def cmd_compare(args: argparse.Namespace) -> int:
    """``pegasus compare``: run every controller and mode on a scenario; print a table."""
    from pegasus.errors import PegasusError as _Err
    from pegasus.scenario import CONTROLLERS, MODES, run_scenario

    kinds = choices("--controllers", args.controllers, CONTROLLERS)
    modes = choices("--modes", args.modes, MODES)
    scenario = scenario_from_args(args)
    rows = []
    results = {}
    for kind in kinds:
        for mode in modes:
            try:
                run = run_scenario(scenario, controller=kind, mode=mode, duration=args.duration)
                m = run.metrics
                rows.append({k: m.get(k) for k in JSON_KEYS})
                results[f"{kind.strip()} ({mode.strip()})"] = run.result
            except _Err as exc:
                rows.append(
                    {"controller": kind, "mode": mode, "status": "failed", "error": _one_line(exc)}
                )
    if args.json:
        _print_json(rows, args.json)
    if args.plot and results:
        from pegasus.viz.figures import plot_result

        first = next(iter(results.values()))
        plot_result(first, args.plot, comparison=results)
    failed = [r for r in rows if r.get("status") == "failed"]
    status = EXIT_BAD_INPUT if failed else 0
    if failed:
        print(
            f"pegasus: error: {len(failed)} of {len(rows)} runs failed: "
            + "; ".join(f"{r['controller']} ({r['mode']}): {r['error']}" for r in failed),
            file=sys.stderr,
        )
    if args.json == "-":
        return status
    print(
        f"scenario {_clean(scenario.name)}: final force over the last second, joint errors "
        "max |q - q_d| over the last second"
    )
    print(
        "| controller | mode | final force [N] | joint errors [deg] | rebounds | contacts "
        "| peak force [N] | settling [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r.get("status") == "failed":
            print(f"| {r['controller']} | {r['mode']} | failed: {r['error']} | | | | | |")
            continue
        err = ", ".join(f"{e:.3f}" for e in (r["joint_error_deg"] or []))
        st = "-" if r["settling_time_s"] is None else f"{r['settling_time_s']:.3f}"
        print(
            f"| {r['controller']} | {r['mode']} | {r['final_force_N']:.3f} | {err} | "
            f"{r['rebounds']} | {r['contacts']} | {r['peak_force_N']:.2f} | {st} |"
        )
    return status


def cmd_synth(args: argparse.Namespace) -> int:
    """``pegasus synth``: the H-infinity synthesis of a scenario (gamma_min, checks)."""
    import numpy as np

    from pegasus.scenario import build

    scenario = scenario_from_args(args)
    setup = build(scenario, controller="smc-hinf")
    syn = setup.synthesis
    gains = setup.controller.gains
    out = syn.as_dict() | {
        "rho": scenario.hinf.rho,
        "nu": list(gains.nu),
        "mu": list(gains.mu),
        "q_d_rad": setup.q_d.tolist(),
        "closed_loop_hinf_norm": syn.closed_loop_hinf_norm(),
        "sliding_poles": [
            [[float(z.real), float(z.imag)] for z in row] for row in gains.sliding_poles()
        ],
        "lemma1_valid_lyapunov_min_eig": float(np.linalg.eigvalsh(gains.lyapunov_matrix()).min()),
    }
    if args.json:
        _print_json(out, args.json)
        return 0
    print(f"H-infinity design on the (x2, x3) model (scenario {_clean(scenario.name)})")
    print(f"  rho = {out['rho']:g}, nu = {out['nu']}, mu = {out['mu']}")
    print(f"  q_d = {np.round(np.degrees(setup.q_d), 4).tolist()} deg")
    print(
        f"  gamma_min = {syn.gamma_min:.7g}, gamma = {syn.gamma:.7g}, closed-loop "
        f"||T_zw||_inf = {out['closed_loop_hinf_norm']:.7g}"
    )
    print(
        f"  A1 spectral abscissa {syn.abscissa_a1:.4g}, A2 {syn.abscissa_a2:.4g}; "
        f"min eig P {syn.min_eig_p:.4g}, Z {syn.min_eig_z:.4g}"
    )
    print(f"  Riccati residuals P {syn.residual_p:.2e}, Z {syn.residual_z:.2e}")
    return 0
