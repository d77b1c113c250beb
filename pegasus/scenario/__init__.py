"""Scenarios: one typed, validated TOML file per experiment, and the runner.

A scenario holds every number of a run: the robot, the wall, the initial posture, the desired
force, friction, the controller and its gains, the H-infinity design, the disturbances, the
tip force sensor (the optional ``[force_sensor]``: without it, no sensor) and the simulation
settings. Keys carry their unit in the name; angles are in degrees in the file
(``_deg`` keys) and converted to radians when parsed: radians inside. An unknown section or
key, a wrong type or a non-finite number raises `ScenarioError` naming the key and the valid
ones. The paper's scenario ships with the package (`paper_scenario`); its choices are argued in
docs/paper-notes.md.

The package has one module per concept: :mod:`~pegasus.scenario.sections` (the file's
tables as dataclasses), :mod:`~pegasus.scenario.parsing` (typed values and check helpers),
:mod:`~pegasus.scenario.definition` (the `Scenario`), :mod:`~pegasus.scenario.bundled` (the
shipped scenarios), :mod:`~pegasus.scenario.builder` (scenario -> setup) and
:mod:`~pegasus.scenario.runner` (setup -> simulated run and metrics).
"""

from __future__ import annotations

from pegasus.scenario.builder import ScenarioSetup, build
from pegasus.scenario.bundled import (
    bundled_scenarios,
    load_scenario,
    paper_scenario,
    paper_scenario_path,
    scenario_path,
)
from pegasus.scenario.definition import Scenario
from pegasus.scenario.runner import ScenarioRun, run_scenario
from pegasus.scenario.sections import (
    CONTROLLERS,
    MODES,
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
)

__all__ = [
    "CONTROLLERS",
    "MODES",
    "SimulationSpec",
    "RobotSpec",
    "WallSpec",
    "InitialSpec",
    "ReferenceSpec",
    "FrictionSpec",
    "ControllerSpec",
    "HinfSpec",
    "DisturbanceSpec",
    "ForceSensorSection",
    "Scenario",
    "bundled_scenarios",
    "scenario_path",
    "paper_scenario_path",
    "paper_scenario",
    "load_scenario",
    "ScenarioSetup",
    "build",
    "ScenarioRun",
    "run_scenario",
]
