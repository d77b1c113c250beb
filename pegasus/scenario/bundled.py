"""The scenarios shipped in ``pegasus/scenarios/`` and how a name or a path is loaded."""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pegasus.errors import ScenarioError
from pegasus.scenario_tools import did_you_mean

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover
    pass
from pegasus.scenario.definition import Scenario

FloatArray = NDArray[np.float64]

__all__ = [
    "bundled_scenarios",
    "load_scenario",
    "paper_scenario",
    "paper_scenario_path",
    "scenario_path",
]


def _scenario_dir() -> Path:
    try:
        return Path(str(resources.files("pegasus.scenarios")))
    except ModuleNotFoundError:  # pragma: no cover - source tree on sys.path
        return Path(__file__).resolve().parent.parent / "scenarios"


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
