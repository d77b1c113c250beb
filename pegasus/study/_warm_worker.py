"""Preloaded by the sweep's fork server: imports and warms what every run needs, once.

`pegasus.study.sweep.make_executor` starts local workers from a multiprocessing fork server
that imports this module first; each worker is then a fork of a process that has already
imported pegasus, Pinocchio and SciPy and loaded the numba kernels (a 0.05 s paper run),
instead of paying ~1 s for that itself. Importing it anywhere else only costs that time.
"""

from __future__ import annotations

import warnings


def _warm() -> None:
    from pegasus.scenario import paper_scenario, run_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            run_scenario(paper_scenario(), duration=0.05)
        except Exception:  # noqa: BLE001 - warming is best effort; a worker reports real errors
            pass


_warm()
