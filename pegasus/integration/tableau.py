"""The Dormand-Prince 5(4) Butcher tableau (Hairer, Norsett & Wanner, Table 5.2).

Seven stages at the fractions ``_C`` of the step, stage coefficients ``_A`` (lower
triangular, also dense as ``_DP_A`` for the stacked and compiled steps), fifth-order weights
``_B`` (the solution; its last stage is the first of the next step, FSAL) and ``_E`` = b5 - b4,
the weights of the embedded error estimate. Dimensionless. Shared by the pure-Python steps
(`pegasus.integration.dopri`) and the numba kernels (`pegasus.integration.kernels`), which
freeze these arrays as constants when they compile.
"""

from __future__ import annotations

import numpy as np

_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = [
    [],
    [1 / 5],
    [3 / 40, 9 / 40],
    [44 / 45, -56 / 15, 32 / 9],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
]
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
_E = _B - np.array(
    [5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40]
)


_DP_A = np.zeros((7, 7))
for _i, _row in enumerate(_A):
    _DP_A[_i, : len(_row)] = _row
