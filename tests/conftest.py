"""Shared fixtures and the named tolerances of the test suite.

Tolerances (each with its justification):

* MACHINE: 1e-12 — algebraic identities evaluated in double precision on O(1) quantities
  (tip positions in m, matrices of norm < 1): a few ulps times the number of operations.
* FD_RTOL: 1e-6 — central finite differences with step 1e-6 have truncation error O(h^2)
  ~ 1e-12 times third derivatives and round-off ~ eps/h ~ 1e-10, relative to O(1e-2) entries.
* EVENT_RTOL: 1e-6 — the issue's bound for analytic contact timing; the integrator runs at
  rtol 1e-10 in those tests so its local error is far below it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

MACHINE = 1e-12
FD_RTOL = 1e-6
EVENT_RTOL = 1e-6

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def pegasus_robot():
    import pegasus

    return pegasus.load_pegasus()


@pytest.fixture(scope="session")
def slider_urdf() -> Path:
    return DATA / "slider.urdf"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_configurations(robot, rng: np.random.Generator, count: int = 20) -> np.ndarray:
    """Configurations drawn uniformly in [-pi, pi] per joint (or the joint limits if tighter)."""
    lo = np.full(robot.n, -np.pi)
    hi = np.full(robot.n, np.pi)
    return rng.uniform(lo, hi, size=(count, robot.n))


#: the one-time note of a first compile (pegasus.integration.compile_clock.announce); it may
#: precede an error line on a machine whose kernel cache is still cold
COMPILE_NOTE = "pegasus: compiling kernels once"


def stderr_lines(text: str) -> list[str]:
    """The lines of a CLI's stderr, without the first-compile note."""
    return [ln for ln in text.strip().splitlines() if not ln.startswith(COMPILE_NOTE)]
