"""Controllers: the sliding mode with H-infinity attenuator, its synthesis, baselines.

The task-space contact baselines are exported lazily (importing them compiles nothing, but
they import the compiled kernels' module, which imports `pegasus.control.compiled`):
`ImpedanceController`, `AdmittanceController`, `ParallelForcePositionController`.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "ImpedanceController": "pegasus.control.impedance",
    "AdmittanceController": "pegasus.control.admittance",
    "ParallelForcePositionController": "pegasus.control.parallel",
}
__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'pegasus.control' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
