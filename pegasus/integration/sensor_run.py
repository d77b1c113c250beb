"""The force sensor of one run: its constants, state and noise, and the reading at a sample.

`pegasus.integration.run_loop._Run` owns one `_SensorRun`. The Python loop calls `read`; the
compiled loop (`pegasus.integration.kernels._k_samples`) gets the same arrays (`loop_args`)
and calls the same `_k_force_sensor` as a numba kernel, so the two loops advance one sensor.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pegasus.dynamics.force_sensor import ForceSensorSpec, noise_samples, sensor_params
from pegasus.integration.kernels_sensor import _k_force_sensor, no_sensor, sensor_state

FloatArray = NDArray[np.float64]


class _SensorRun:
    """The sensor over a run of ``n_samples + 1`` control samples (None: no sensor).

    Attributes:
        params: the `SensorParams` (``on`` False without a sensor).
        state: the filter and saturation counts (`sensor_state`), shape (7,).
        noise: the noise of every sample, drawn from the seed before the run, shape
            (n_samples + 1, 3) ((1, 3) zeros for a noiseless sensor), so both loops read the
            same numbers.
        true: scratch for the true force F n at a sample [N], shape (3,).
        reading: the last reading [N], shape (3,) (zeros without a sensor); an event row
            records it (held between samples like the torque).
    """

    def __init__(self, spec: ForceSensorSpec | None, control_rate: float, n_samples: int) -> None:
        self.spec = spec
        if spec is None:
            self.params, self.noise = no_sensor(), np.zeros((1, 3))
        else:
            self.params = sensor_params(spec, control_rate)
            self.noise = noise_samples(spec, n_samples + 1 if self.params.noisy else 1)
        self.state = sensor_state()
        self.true = np.zeros(3)
        self.reading = np.zeros(3)

    def read(self, k: int, force: float, normal: FloatArray | None) -> FloatArray:
        """The reading at sample k of the true force ``force`` n [N] (a copy, (3,)).

        ``normal``: the real wall's unit normal, None without a wall (no force).
        """
        if self.params.on:
            for m in range(3):
                self.true[m] = force * normal[m] if normal is not None else 0.0
            w = self.noise[k] if self.params.noisy else self.noise[0]
            _k_force_sensor(self.params, self.state, self.true, w, self.reading)
        return self.reading.copy()

    def loop_args(self) -> tuple[Any, ...]:
        """The arguments of `_k_samples` for the sensor: params, state, noise, true, reading."""
        return self.params, self.state, self.noise, self.true, self.reading

    def info(self) -> dict[str, Any]:
        """The entries of ``result.info``: ``force_sensor`` and its saturation count.

        ``force_sensor``: the parameters as JSON data (None without a sensor);
        ``force_sensor_saturated_samples``: readings with an axis clipped so far.
        """
        spec = self.spec
        desc = None if spec is None else {
            "noise_std_N": spec.noise_std_N,
            "bias_N": list(spec.bias_N) if isinstance(spec.bias_N, tuple) else spec.bias_N,
            "range_N": spec.range_N,
            "cutoff_hz": spec.cutoff_hz,
            "seed": spec.seed,
        }
        return {"force_sensor": desc, "force_sensor_saturated_samples": int(self.state[3])}
