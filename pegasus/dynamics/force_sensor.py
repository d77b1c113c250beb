"""A force sensor at the tip, sampled at the control rate: low-pass, bias, noise, saturation.

The measured quantity is the contact wrench's force at the tip frame, in world axes [N]
(`pegasus.dynamics.contact`: f_W = F n), or its scalar normal component F. One sample of
`ForceSensor.measure` at t_k = k Ts (Ts = 1 / control rate) is, in this order:

1. the first-order low-pass H(s) = 1 / (tau s + 1), tau = 1 / (2 pi f_c), discretised exactly
   for a zero-order-held input (the force held over each sample interval):

       y_k = filter state at t_k,   y_{k+1} = a y_k + (1 - a) u_k,   a = exp(-2 pi f_c Ts),

   so a unit step applied at t_0 reads 1 - exp(-2 pi f_c t_k) at the samples (y_0 = 0, the
   sensor starts unloaded). The held input makes the filtered reading one sample late: in
   z, H(z) = (1 - a) z^-1 / (1 - a z^-1) (`discrete_lowpass`). Without a cut-off
   (``cutoff_hz = None``) the reading is the force at t_k, without delay;
2. plus the bias [N] (per axis);
3. plus white Gaussian noise of std ``noise_std_N`` [N] per axis, seeded
   (``numpy.random.default_rng(seed)``), so a seed gives the same readings;
4. clipped to [-range, range] per axis. A clipped sample is never silent: `ForceSensor`
   counts them (``saturated_samples``, ``saturated_axes``) and flags the last one
   (``saturated``).

In a run, `pegasus.simulate(..., force_sensor=ForceSensorSpec(...))` (scenario section
``[force_sensor]``) reads the true contact force f_W = F n at every control sample through
this model into ``Measurement.measured_force``; one reading is
`pegasus.integration.kernels_sensor._k_force_sensor`, which `ForceSensor.measure` and both
loops of the simulator call, with the noise of `noise_samples` (the same numbers as the
per-reading draws of `ForceSensor`).

The defaults are the rig's where the paper gives them (section 5: an FC2231 load cell of
Measurement Specialties, 0-50 lbf, so ``range_N`` = 50 lbf = 222.41 N) and an ideal sensor
otherwise (no noise, no bias, no filter: the paper states none of them). The FC2231 is a
uniaxial compression cell; the model clips every world axis at the same range, which for the
paper's wall (normal along x, the wall only pushes) is the cell's range on the one axis that
carries load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pegasus.errors import SensorError, ShapeError
from pegasus.integration.kernels_sensor import SensorParams, _k_force_sensor, sensor_state

FloatArray = NDArray[np.float64]

LBF_N = 4.4482216152605
"""One pound-force in newtons (exact by definition: 0.45359237 kg x 9.80665 m/s^2)."""

FC2231_RANGE_N = 50.0 * LBF_N
"""Range of the rig's load cell, FC2231, 0-50 lbf [N] (paper, section 5): 222.41 N."""

SECTION = "force_sensor"
"""Scenario section of the sensor's keys (the error messages name ``force_sensor.<key>``)."""


def _key(name: str) -> str:
    return f"{SECTION}.{name}"


def _finite(name: str, x: object) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float | np.floating | np.integer):
        raise SensorError(_key(name), f"must be a number, got {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise SensorError(_key(name), f"must be finite, got {v!r}; give a finite number")
    return v


@dataclass(frozen=True)
class ForceSensorSpec:
    """Parameters of the tip force sensor (the rig's load cell by default).

    Attributes:
        noise_std_N: standard deviation of the white Gaussian noise per axis, >= 0 [N].
        bias_N: constant offset added to every reading [N]: one value for every axis, or one
            per axis (three for a world-axes reading).
        range_N: saturation, > 0 [N]: each axis of a reading is clipped to [-range, range].
            Default: the FC2231's 50 lbf = 222.41 N.
        cutoff_hz: cut-off frequency f_c of the first-order low-pass, > 0 and below the
            control loop's Nyquist rate [Hz] (checked by `ForceSensor`, which knows the
            rate); None: no filter.
        seed: seed of the noise generator, an integer >= 0.
    """

    noise_std_N: float = 0.0
    bias_N: float | tuple[float, ...] = 0.0
    range_N: float = FC2231_RANGE_N
    cutoff_hz: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        std = _finite("noise_std_N", self.noise_std_N)
        if std < 0:
            raise SensorError(
                _key("noise_std_N"), f"must be >= 0 N, got {std}; use 0 for a noiseless sensor"
            )
        object.__setattr__(self, "noise_std_N", std)
        raw = self.bias_N
        if isinstance(raw, list | tuple | np.ndarray):
            vals = tuple(_finite("bias_N", b) for b in raw)
            if len(vals) not in (1, 3):
                raise SensorError(
                    _key("bias_N"),
                    f"takes one value or three (x, y, z), got {len(vals)}: {vals}",
                )
            object.__setattr__(self, "bias_N", vals[0] if len(vals) == 1 else vals)
        else:
            object.__setattr__(self, "bias_N", _finite("bias_N", raw))
        rng = _finite("range_N", self.range_N)
        if rng <= 0:
            raise SensorError(
                _key("range_N"),
                f"must be > 0 N, got {rng}; the rig's load cell is {FC2231_RANGE_N:.2f} N "
                "(50 lbf)",
            )
        object.__setattr__(self, "range_N", rng)
        if self.cutoff_hz is not None:
            fc = _finite("cutoff_hz", self.cutoff_hz)
            if fc <= 0:
                raise SensorError(
                    _key("cutoff_hz"),
                    f"must be > 0 Hz, got {fc}; leave it out (None) for no filter",
                )
            object.__setattr__(self, "cutoff_hz", fc)
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise SensorError(_key("seed"), f"must be an integer >= 0, got {seed!r}")
        object.__setattr__(self, "seed", int(seed))

    def bias_vector(self, axes: int) -> FloatArray:
        """The bias as an array of ``axes`` entries [N] (a scalar bias broadcast).

        Raises:
            SensorError: a three-axis bias for a one-axis (normal force) reading.
        """
        b = np.asarray(self.bias_N, dtype=float).reshape(-1)
        if b.size == 1:
            return np.full(axes, float(b[0]))
        if b.size != axes:
            raise SensorError(
                _key("bias_N"),
                f"has {b.size} values but the reading has {axes} axis; give one value",
            )
        return b.copy()


def check_cutoff(cutoff_hz: float | None, control_rate_hz: float) -> None:
    """Raise `SensorError` unless the cut-off is below the control loop's Nyquist rate.

    Args:
        cutoff_hz: the low-pass cut-off f_c [Hz], or None (no filter: always valid).
        control_rate_hz: the rate the sensor is sampled at [Hz], finite and > 0.
    """
    rate = _rate(control_rate_hz)
    if cutoff_hz is None:
        return
    nyquist = 0.5 * rate
    if not cutoff_hz < nyquist:
        raise SensorError(
            _key("cutoff_hz"),
            f"{cutoff_hz:g} Hz is at or above the Nyquist rate of the {rate:g} Hz control "
            f"loop ({nyquist:g} Hz): a sampled filter cannot have that bandwidth; choose a "
            f"cut-off below {nyquist:g} Hz (a tenth of it or less keeps the phase lag small) "
            "or raise simulation.control_rate_hz",
        )


def _rate(control_rate_hz: float) -> float:
    if isinstance(control_rate_hz, bool) or not isinstance(
        control_rate_hz, int | float | np.floating | np.integer
    ):
        raise SensorError(
            "simulation.control_rate_hz", f"must be a number, got {control_rate_hz!r}"
        )
    rate = float(control_rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise SensorError(
            "simulation.control_rate_hz", f"must be a finite number > 0 Hz, got {rate!r}"
        )
    return rate


@dataclass(frozen=True)
class DiscreteLowpass:
    """The sampled first-order low-pass: y_{k+1} = a y_k + (1 - a) u_k, read y_k.

    H(z) = (1 - a) z^-1 / (1 - a z^-1), a = exp(-2 pi f_c Ts). ``a = 0`` (no cut-off given)
    stands for "no filter" only through `ForceSensor`, which then reads the force without the
    one-sample delay; `frequency_response` of a filter with a = 0 is the pure delay z^-1.

    Attributes:
        a: the pole, in [0, 1).
        sample_time_s: Ts [s].
        cutoff_hz: f_c [Hz] of the continuous filter it discretises (None: no filter).
    """

    a: float
    sample_time_s: float
    cutoff_hz: float | None

    @property
    def dc_gain(self) -> float:
        """H(1): the steady-state reading of a unit constant force (1: it reads exactly)."""
        return float(self.frequency_response(0.0).real)

    @property
    def time_constant_s(self) -> float:
        """The time constant tau = 1 / (2 pi f_c) [s] (0 without a filter)."""
        return 0.0 if self.cutoff_hz is None else 1.0 / (2.0 * math.pi * self.cutoff_hz)

    @property
    def ramp_lag_s(self) -> float:
        """Steady-state lag behind a ramp [s]: Ts / (1 - a) (the group delay at DC).

        The continuous filter lags by tau; the sampled one by tau + Ts / 2 to first order in
        Ts / tau (the held input adds half a sample on average, the read-out the rest).
        Without a filter, 0.
        """
        if self.cutoff_hz is None:
            return 0.0
        return self.sample_time_s / (1.0 - self.a)

    def frequency_response(self, f_hz: ArrayLike) -> NDArray[np.complex128]:
        """H(exp(j 2 pi f Ts)) at frequencies ``f_hz`` [Hz] (any shape; 1 without a filter)."""
        f = np.asarray(f_hz, dtype=float)
        if self.cutoff_hz is None:
            return np.ones(f.shape, dtype=np.complex128)
        zinv = np.exp(-2j * np.pi * f * self.sample_time_s)
        return np.asarray((1.0 - self.a) * zinv / (1.0 - self.a * zinv), dtype=np.complex128)

    def bandwidth_hz(self) -> float | None:
        """The -3 dB frequency of the sampled filter [Hz] (near f_c when f_c << the rate).

        Solves |H|^2 = 1/2: cos(w Ts) = (4a - 1 - a^2) / (2a). None if |H| stays above
        1/sqrt(2) up to the Nyquist rate (a <= 3 - 2 sqrt 2) or there is no filter.
        """
        if self.cutoff_hz is None or self.a == 0.0:
            return None
        c = (4.0 * self.a - 1.0 - self.a**2) / (2.0 * self.a)
        if c < -1.0:
            return None
        return math.acos(min(1.0, c)) / (2.0 * math.pi * self.sample_time_s)

    def step_response(self, k: ArrayLike) -> FloatArray:
        """Unit-step reading at samples ``k`` (step at k = 0): 1 - a^k (1 without a filter)."""
        kk = np.asarray(k, dtype=float)
        if self.cutoff_hz is None:
            return np.ones_like(kk)
        return 1.0 - self.a**kk


def discrete_lowpass(cutoff_hz: float | None, control_rate_hz: float) -> DiscreteLowpass:
    """The exact zero-order-hold discretisation of 1 / (tau s + 1) at the control rate.

    Args:
        cutoff_hz: f_c [Hz], below the Nyquist rate control_rate_hz / 2; None: no filter.
        control_rate_hz: sample rate [Hz].

    Returns:
        The `DiscreteLowpass` (pole a = exp(-2 pi f_c / rate); 0 without a filter).

    Raises:
        SensorError: a cut-off at or above the Nyquist rate, or a bad rate.
    """
    check_cutoff(cutoff_hz, control_rate_hz)
    ts = 1.0 / float(control_rate_hz)
    if cutoff_hz is None:
        return DiscreteLowpass(0.0, ts, None)
    fc = float(cutoff_hz)
    return DiscreteLowpass(math.exp(-2.0 * math.pi * fc * ts), ts, fc)


def sensor_params(spec: ForceSensorSpec, control_rate_hz: float, axes: int = 3) -> SensorParams:
    """The constants `_k_force_sensor` reads for ``spec`` sampled at ``control_rate_hz``.

    Raises:
        SensorError: a cut-off at or above the Nyquist rate, a bad rate, a bias of the wrong
            length.
    """
    lp = discrete_lowpass(spec.cutoff_hz, control_rate_hz)
    return SensorParams(True, lp.cutoff_hz is not None, lp.a, spec.bias_vector(axes),
                        spec.range_N, spec.noise_std_N > 0.0)


def noise_samples(spec: ForceSensorSpec, samples: int, axes: int = 3) -> FloatArray:
    """The noise of the first ``samples`` readings [N], shape (samples, axes), from the seed.

    Row k is what `ForceSensor` adds at its k-th reading (``numpy.random.default_rng(seed)
    .normal(0, std, axes)`` drawn reading after reading gives the same numbers as one draw of
    shape (samples, axes)); zeros for a noiseless sensor.
    """
    if spec.noise_std_N == 0.0:
        return np.zeros((samples, axes))
    return np.random.default_rng(spec.seed).normal(0.0, spec.noise_std_N, (samples, axes))


class ForceSensor:
    """The sensor's state: filter, noise generator and saturation count.

    Each reading is one call of `pegasus.integration.kernels_sensor._k_force_sensor`, the
    function the simulator's loops call too.

    Args:
        spec: the parameters.
        control_rate_hz: the rate `measure` is called at [Hz] (one call per control sample).
        axes: 3 for a world-axes force vector (default), 1 for the scalar normal force.

    Attributes:
        params: the constants of the reading (`SensorParams`).
        samples: readings taken so far.
        saturated: whether the last reading was clipped.
    """

    def __init__(self, spec: ForceSensorSpec, control_rate_hz: float, *, axes: int = 3) -> None:
        if axes not in (1, 3):
            raise SensorError("axes", f"must be 1 (normal force) or 3 (world x, y, z), got {axes}")
        self.spec = spec
        self.filter = discrete_lowpass(spec.cutoff_hz, control_rate_hz)
        self.control_rate_hz = float(control_rate_hz)
        self.axes = axes
        self.params = sensor_params(spec, control_rate_hz, axes)
        self.reset()

    def reset(self) -> None:
        """Back to the start: unloaded filter, the seed's first noise sample, no count."""
        self._state = sensor_state(self.axes)
        self._rng = np.random.default_rng(self.spec.seed)
        self._zero = np.zeros(self.axes)
        self.samples = 0
        self.saturated = False

    @property
    def saturated_samples(self) -> int:
        """Readings with at least one axis clipped at the range."""
        return int(self._state[self.axes])

    @property
    def saturated_axes(self) -> NDArray[np.int64]:
        """Per axis, how many of its readings were clipped, shape (axes,)."""
        return self._state[self.axes + 1 :].astype(np.int64)

    @overload
    def measure(self, force: float) -> float: ...

    @overload
    def measure(self, force: ArrayLike) -> FloatArray | float: ...

    def measure(self, force: ArrayLike) -> FloatArray | float:
        """One reading at the current sample; advances the sensor by one sample time.

        Args:
            force: the true force at this sample [N]: shape (3,) world axes for ``axes=3``,
                a scalar (or shape (1,)) for ``axes=1``.

        Returns:
            The measured force [N]: shape (3,) for ``axes=3``, a float for ``axes=1``.

        Raises:
            ShapeError: wrong shape or a non-finite entry.
        """
        u = np.asarray(force, dtype=float).reshape(-1)
        if u.size != self.axes:
            raise ShapeError(
                f"ForceSensor.measure: the sensor reads {self.axes} axis(es), got a force of "
                f"{u.size} values; pass {'a (3,) world vector' if self.axes == 3 else 'a scalar'}"
            )
        if not np.all(np.isfinite(u)):
            raise ShapeError(f"ForceSensor.measure: non-finite force {u.tolist()} N")
        w = self._rng.normal(0.0, self.spec.noise_std_N, self.axes) if self.params.noisy \
            else self._zero
        y = np.empty(self.axes)
        self.saturated = bool(_k_force_sensor(self.params, self._state, u, w, y))
        self.samples += 1
        return float(y[0]) if self.axes == 1 else y

    @property
    def saturation_fraction(self) -> float:
        """Share of the readings so far that were clipped (0 before the first)."""
        return self.saturated_samples / self.samples if self.samples else 0.0
