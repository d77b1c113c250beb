"""The force sensor's sample, written once: the compiled loop, the Python loop and `ForceSensor`.

What: `_k_force_sensor` is one reading of the tip force sensor of
`pegasus.dynamics.force_sensor` (its docstring gives the model and the order of the steps)::

    y_k = x_k (filter state; u_k itself without a filter),  x_{k+1} = u_k + a (x_k - u_k),
    r_k = clip(y_k + b + w_k, -range, range)      per axis,

with u_k the true force at sample k [N], a = exp(-2 pi f_c Ts) the filter's pole, b the bias
[N] and w_k the noise sample [N] (drawn from the seed before the run).

Why one function: the compiled sample loop (`pegasus.integration.kernels._k_samples`) calls
it as a numba kernel, the Python loop of `pegasus.simulate` (a Python controller, the
"reference" method) and `pegasus.dynamics.force_sensor.ForceSensor` call the same function
as Python; the paths cannot drift apart. Its operations (``+``, ``-``, ``*``, comparisons) are exact
IEEE operations in both, so both give the same readings bit for bit
(`tests/test_force_sensor_sim.py`).

How: the constants are a `SensorParams` named tuple, the state a float64 array of
``2 axes + 1`` entries (`sensor_state`): the filter states, the count of saturated readings
and the count per axis. No import of numba here (`pegasus.integration.kernels` compiles it).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class SensorParams(NamedTuple):
    """The sensor's constants, as `_k_force_sensor` reads them.

    Attributes:
        on: False for a run without a sensor (the reading is then zeros; the loop skips it).
        filtered: True with a low-pass (a cut-off given), False to read u_k without delay.
        a: the filter's pole exp(-2 pi f_c Ts), in [0, 1) (unused unfiltered).
        bias: the bias per axis [N], shape (axes,).
        range_N: the saturation level [N] (> 0): each axis is clipped to [-range, range].
        noisy: True if the noise samples are drawn (noise std > 0); False: the loop passes
            a row of zeros.
    """

    on: bool
    filtered: bool
    a: float
    bias: FloatArray
    range_N: float
    noisy: bool


def no_sensor(axes: int = 3) -> SensorParams:
    """The `SensorParams` of a run without a sensor (same types, so the same compiled loop)."""
    return SensorParams(False, False, 0.0, np.zeros(axes), np.inf, False)


def sensor_state(axes: int = 3) -> FloatArray:
    """A fresh state: unloaded filter (x_0 = 0), no saturated reading; shape (2 axes + 1,)."""
    return np.zeros(2 * axes + 1)


def _k_force_sensor(p: Any, state: Any, u: Any, w: Any, out: Any) -> bool:
    """One reading of the sensor into ``out``; advances its state by one sample.

    Args:
        p: the `SensorParams`.
        state: [filter x (axes), saturated readings (1), saturated readings per axis (axes)],
            advanced in place.
        u: the true force at this sample [N], shape (axes,).
        w: the noise sample of this reading [N], shape (axes,) (zeros for a noiseless sensor).
        out: the reading [N], shape (axes,), written.

    Returns:
        True if at least one axis was clipped at the range.
    """
    axes = u.shape[0]
    r = p.range_N
    clipped = False
    for m in range(axes):
        if p.filtered:
            y = state[m]
            state[m] = u[m] + p.a * (state[m] - u[m])  # x_{k+1} = a x_k + (1 - a) u_k
        else:
            y = u[m]
        y = y + p.bias[m]
        y = y + w[m]
        if y > r:
            y = r
            clipped = True
            state[axes + 1 + m] += 1.0
        elif y < -r:
            y = -r
            clipped = True
            state[axes + 1 + m] += 1.0
        out[m] = y
    if clipped:
        state[axes] += 1.0
    return clipped
