"""The tip force sensor model against its closed forms (pegasus.dynamics.force_sensor)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pegasus.dynamics.force_sensor import (
    FC2231_RANGE_N,
    ForceSensor,
    ForceSensorSpec,
    check_cutoff,
    discrete_lowpass,
)
from pegasus.errors import ParameterError, SensorError, ShapeError

RATE = 1000.0  # the paper's control rate [Hz]

# Tolerance of the filter's step response against 1 - exp(-2 pi fc t): the recursion
# y <- u + a (y - u) loses at most one rounding per sample on O(1) values, so after 3000
# samples the error is below 3000 eps ~ 7e-13.
STEP_ATOL = 1e-12


def test_defaults_are_the_rig_load_cell_and_an_ideal_sensor_otherwise() -> None:
    """Range = FC2231's 50 lbf (the paper, section 5) = 222.41 N; no noise, bias or filter."""
    spec = ForceSensorSpec()
    assert spec.range_N == pytest.approx(222.41108, abs=1e-5)
    assert FC2231_RANGE_N == pytest.approx(50 * 0.45359237 * 9.80665, rel=1e-15)
    assert (spec.noise_std_N, spec.bias_N, spec.cutoff_hz) == (0.0, 0.0, None)
    s = ForceSensor(spec, RATE)
    f = np.array([-25.0, 3.0, 0.5])
    np.testing.assert_array_equal(s.measure(f), f)  # ideal below the range: exact, no delay
    assert s.saturated_samples == 0


@pytest.mark.parametrize("fc", [1.0, 5.0, 50.0, 400.0])
def test_filter_step_response_is_the_continuous_one_at_the_samples(fc: float) -> None:
    """A step held from t0 reads F (1 - exp(-2 pi fc t_k)) at t_k = k Ts (exact ZOH)."""
    step = 10.0
    s = ForceSensor(ForceSensorSpec(cutoff_hz=fc), RATE, axes=1)
    k = np.arange(3000)
    y = np.array([s.measure(step) for _ in k])
    expected = 1.0 - np.exp(-2 * math.pi * fc * k / RATE)
    np.testing.assert_allclose(y / step, expected, rtol=0, atol=STEP_ATOL)
    np.testing.assert_allclose(s.filter.step_response(k), expected, rtol=0, atol=STEP_ATOL)


def test_filter_vector_axes_are_independent() -> None:
    """Each world axis is filtered on its own: a step on x leaves y and z at zero."""
    s = ForceSensor(ForceSensorSpec(cutoff_hz=20.0), RATE)
    out = np.array([s.measure([5.0, 0.0, -2.0]) for _ in range(50)])
    a = math.exp(-2 * math.pi * 20.0 / RATE)
    np.testing.assert_allclose(out[:, 0], 5.0 * (1 - a ** np.arange(50)), atol=1e-12)
    np.testing.assert_array_equal(out[:, 1], 0.0)
    np.testing.assert_allclose(out[:, 2], -2.0 * (1 - a ** np.arange(50)), atol=1e-12)


def test_frequency_response_is_the_filter_steady_state_sine() -> None:
    """A sine through the stateful filter settles to |H| and arg H of `frequency_response`.

    The response at sample k of u_k = sin(w k Ts) is Im(H(e^{jwTs}) e^{jwkTs}) plus a
    transient a^k; after 2000 samples at fc = 10 Hz (a^2000 ~ 1e-55) the transient is gone.
    """
    fc, f = 10.0, 37.0
    lp = discrete_lowpass(fc, RATE)
    s = ForceSensor(ForceSensorSpec(cutoff_hz=fc), RATE, axes=1)
    k = np.arange(2400)
    y = np.array([s.measure(math.sin(2 * math.pi * f * kk / RATE)) for kk in k])
    h = complex(lp.frequency_response(f))
    expected = np.imag(h * np.exp(2j * np.pi * f * k / RATE))
    np.testing.assert_allclose(y[2000:], expected[2000:], atol=1e-12)
    assert lp.dc_gain == pytest.approx(1.0, abs=1e-15)
    # against the continuous filter at low frequency: |H| -> 1 / sqrt(1 + (f/fc)^2)
    assert abs(lp.frequency_response(1.0)) == pytest.approx(1 / math.sqrt(1.01), rel=1e-3)


def test_bandwidth_and_ramp_lag_closed_forms() -> None:
    """-3 dB point solves |H|^2 = 1/2; the ramp lag is Ts / (1 - a) ~ tau + Ts / 2."""
    lp = discrete_lowpass(50.0, RATE)
    bw = lp.bandwidth_hz()
    assert bw is not None and abs(bw - 50.0) < 0.02 * 50.0  # near the continuous f_c
    assert abs(lp.frequency_response(bw)) ** 2 == pytest.approx(0.5, rel=1e-12)
    tau, ts = 1 / (2 * math.pi * 50.0), 1 / RATE
    assert lp.ramp_lag_s == pytest.approx(tau + ts / 2, rel=(ts / tau) ** 2)
    # a ramp through the stateful filter lags by exactly ramp_lag_s in steady state
    s = ForceSensor(ForceSensorSpec(cutoff_hz=50.0), RATE, axes=1)
    k = np.arange(1000)
    y = np.array([s.measure(float(kk) / RATE) for kk in k])  # u = t (1 N/s)
    np.testing.assert_allclose(k[-1] / RATE - y[-1], lp.ramp_lag_s, rtol=1e-9)
    # a filter so fast its gain stays above -3 dB up to Nyquist (a <= 3 - 2 sqrt 2)
    assert discrete_lowpass(450.0, RATE).bandwidth_hz() is None
    assert discrete_lowpass(None, RATE).bandwidth_hz() is None


def test_saturation_clips_per_axis_and_counts_every_clipped_sample() -> None:
    """Readings beyond the range are clipped to +-range per axis, flagged and counted."""
    s = ForceSensor(ForceSensorSpec(range_N=100.0), RATE)
    np.testing.assert_array_equal(s.measure([150.0, -250.0, 50.0]), [100.0, -100.0, 50.0])
    assert s.saturated and s.saturated_samples == 1
    np.testing.assert_array_equal(s.saturated_axes, [1, 1, 0])
    np.testing.assert_array_equal(s.measure([99.0, 0.0, 0.0]), [99.0, 0.0, 0.0])
    assert not s.saturated and s.saturated_samples == 1 and s.samples == 2
    assert s.saturation_fraction == 0.5
    # the rig's cell at its default range: 300 N (a stiff-wall impact peak) reads 222.41 N
    rig = ForceSensor(ForceSensorSpec(), RATE, axes=1)
    assert rig.measure(300.0) == FC2231_RANGE_N and rig.saturated_samples == 1
    # the bias is added before the clip
    b = ForceSensor(ForceSensorSpec(bias_N=5.0, range_N=100.0), RATE, axes=1)
    assert b.measure(98.0) == 100.0 and b.saturated


def test_seeded_noise_statistics_and_bias() -> None:
    """Noise of std sigma plus bias b: over N samples the mean is b and the std sigma.

    For N iid normal samples the sample mean has std sigma / sqrt(N) and the sample std has
    std ~ sigma / sqrt(2 (N - 1)); the bounds are 5 of those (two-sided probability of a
    failing seed ~ 6e-7, and the seed is fixed).
    """
    n, sigma = 20000, 0.8
    bias = (1.5, -0.5, 0.0)
    s = ForceSensor(ForceSensorSpec(noise_std_N=sigma, bias_N=bias, seed=7), RATE)
    y = np.array([s.measure([10.0, 0.0, -3.0]) for _ in range(n)])
    mean_expected = np.array([11.5, -0.5, -3.0])
    assert np.all(np.abs(y.mean(axis=0) - mean_expected) < 5 * sigma / math.sqrt(n))
    assert np.all(np.abs(y.std(axis=0, ddof=1) - sigma) < 5 * sigma / math.sqrt(2 * (n - 1)))
    # the axes draw independent noise: sample correlation within 5 / sqrt(N)
    c = np.corrcoef(y.T)
    assert np.all(np.abs(c[np.triu_indices(3, 1)]) < 5 / math.sqrt(n))


def test_same_seed_same_readings_other_seed_other_readings_reset_replays() -> None:
    """The noise is a function of the seed alone; reset() replays the sequence."""
    spec = ForceSensorSpec(noise_std_N=0.3, cutoff_hz=30.0, seed=3)
    f = [[20.0 * math.sin(0.01 * k), 0.0, 1.0] for k in range(300)]
    a, b = ForceSensor(spec, RATE), ForceSensor(spec, RATE)
    ya = np.array([a.measure(x) for x in f])
    yb = np.array([b.measure(x) for x in f])
    np.testing.assert_array_equal(ya, yb)
    a.reset()
    np.testing.assert_array_equal(np.array([a.measure(x) for x in f]), ya)
    c = ForceSensor(ForceSensorSpec(noise_std_N=0.3, cutoff_hz=30.0, seed=4), RATE)
    assert not np.array_equal(np.array([c.measure(x) for x in f]), ya)


@pytest.mark.parametrize(
    ("kwargs", "key", "fix"),
    [
        ({"noise_std_N": -0.1}, "force_sensor.noise_std_N", ">= 0"),
        ({"noise_std_N": math.nan}, "force_sensor.noise_std_N", "finite"),
        ({"range_N": -5.0}, "force_sensor.range_N", "> 0"),
        ({"range_N": 0.0}, "force_sensor.range_N", "222.41"),
        ({"range_N": math.inf}, "force_sensor.range_N", "finite"),
        ({"bias_N": math.inf}, "force_sensor.bias_N", "finite"),
        ({"bias_N": (1.0, 2.0)}, "force_sensor.bias_N", "three"),
        ({"cutoff_hz": 0.0}, "force_sensor.cutoff_hz", "None"),
        ({"cutoff_hz": -3.0}, "force_sensor.cutoff_hz", "> 0"),
        ({"seed": -1}, "force_sensor.seed", ">= 0"),
        ({"seed": 1.5}, "force_sensor.seed", "integer"),
        ({"noise_std_N": "loud"}, "force_sensor.noise_std_N", "number"),
    ],
)
def test_bad_spec_is_a_sensor_error_naming_the_key(kwargs, key, fix) -> None:
    """Every invalid parameter raises SensorError (a ParameterError) naming its key."""
    with pytest.raises(SensorError) as info:
        ForceSensorSpec(**kwargs)
    assert isinstance(info.value, ParameterError) and isinstance(info.value, ValueError)
    assert info.value.key == key and str(info.value).startswith(key) and fix in str(info.value)


@pytest.mark.parametrize("fc", [500.0, 501.0, 2000.0])
def test_cutoff_at_or_above_nyquist_is_refused_at_construction(fc: float) -> None:
    """A cut-off >= rate / 2 is refused by the sensor (which knows the rate), with the fix."""
    spec = ForceSensorSpec(cutoff_hz=fc)
    with pytest.raises(SensorError, match=r"force_sensor.cutoff_hz: .*Nyquist.*below 500 Hz"):
        ForceSensor(spec, RATE)
    check_cutoff(499.0, RATE)  # just below is valid
    ForceSensor(spec, 2.0 * fc + 1.0)  # and so is the same cut-off at a faster loop


def test_bad_rate_axes_and_forces() -> None:
    """Rate, axes and force shape/finiteness are checked with typed errors."""
    with pytest.raises(SensorError, match="control_rate_hz"):
        ForceSensor(ForceSensorSpec(), 0.0)
    with pytest.raises(SensorError, match="control_rate_hz"):
        ForceSensor(ForceSensorSpec(), math.inf)
    with pytest.raises(SensorError, match="axes"):
        ForceSensor(ForceSensorSpec(), RATE, axes=2)
    with pytest.raises(SensorError, match="bias_N"):
        ForceSensor(ForceSensorSpec(bias_N=(1.0, 0.0, 0.0)), RATE, axes=1)
    s = ForceSensor(ForceSensorSpec(), RATE)
    with pytest.raises(ShapeError, match="3 axis"):
        s.measure(1.0)
    with pytest.raises(ShapeError, match="non-finite"):
        s.measure([math.nan, 0.0, 0.0])
    assert s.samples == 0  # a refused reading does not advance the sensor
