"""`running_quantile` and `running_median` equal pandas' centred rolling ones, bit for bit."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from vag.pipeline.detectors._running import running_median, running_quantile


def _pandas(values: np.ndarray, window: int, q: float) -> np.ndarray:
    return (pd.Series(values).rolling(window, center=True, min_periods=1).quantile(q)
            .to_numpy())


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("window", [1, 2, 3, 4, 7, 40, 400])
def test_equals_pandas(seed, window):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 1500))
    values = np.abs(rng.standard_normal(n)) * np.exp(rng.normal(0, 2))
    ties = rng.random(n) < 0.3
    values[ties] = np.round(values[ties], 1)  # equal values
    values[rng.random(n) < 0.1] = np.nan  # digital silence, left out
    for q in (0.0, 0.01, 0.1, 0.5, 0.9, 1.0, float(rng.random())):
        got = running_quantile(values, window, q)
        assert got.dtype == np.float64
        assert np.array_equal(got, _pandas(values, window, q), equal_nan=True), q


@pytest.mark.parametrize("values", [np.zeros(0), np.array([np.nan]), np.full(50, np.nan),
                                    np.zeros(30), np.full(30, 2.5), np.array([3.0]),
                                    np.r_[np.full(300, np.nan), 1.0, np.full(300, np.nan)]])
@pytest.mark.parametrize("window", [1, 5, 400])
def test_empty_silent_constant_and_all_missing(values, window):
    got = running_quantile(values, window, 0.1)
    assert got.shape == values.shape
    assert np.array_equal(got, _pandas(values, window, 0.1), equal_nan=True)


def test_ties_and_runs():
    values = np.repeat([1.0, 3.0, 2.0, 2.0, 5.0], 37)
    for window in (6, 37, 100):
        for q in (0.1, 0.5):
            assert np.array_equal(running_quantile(values, window, q),
                                  _pandas(values, window, q))


def test_errors():
    with pytest.raises(ValueError, match="window must be >= 1"):
        running_quantile(np.ones(3), 0, 0.5)
    with pytest.raises(ValueError, match=r"quantile must be in \[0, 1\]"):
        running_quantile(np.ones(3), 3, 1.5)


def test_equals_pandas_on_the_detector_frames():
    """The noise level's own input: per-frame medians of a detection function, with the
    window the shipped config gives (20 s of 50 ms frames)."""
    from vag.pipeline.detect import _plan, _resolve
    from vag.pipeline.detectors import DETECTORS, _engine

    plan = _plan(20_000.0, _resolve("envelope", {}))
    rng = np.random.default_rng(1)
    x = rng.standard_normal(round(45 * plan.sampling_rate)) * np.linspace(1, 3, 900_000)
    det = DETECTORS["envelope"]
    c = _engine.collect(_engine.process_block(x[a:b], a, s, e, x.size, plan, det.function,
                                              det.onset_fraction)
                        for a, s, e, b in _engine.block_spans(x.size, plan))
    window = max(1, round(plan.noise_window_s / (plan.frame_len / plan.sampling_rate)))
    for values in (c.frame_median, c.frame_mad):
        values = values.copy()
        values[100:180] = np.nan
        got = running_quantile(values, window, plan.noise_quantile)
        assert np.array_equal(got, _pandas(values, window, plan.noise_quantile),
                              equal_nan=True)


@pytest.mark.parametrize("seed", range(40))
def test_min_periods_and_the_median_equal_pandas(seed):
    """`_quiet_quantile`'s running median of the quiet frames (NaN elsewhere) with
    ``min_periods``; an even count's median is ``(a + b) / 2`` in pandas, which the 0.5
    quantile's ``a + (b - a) / 2`` misses in the last bit on some of these inputs."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 900))
    window = int(rng.integers(1, 300))
    min_periods = int(rng.integers(1, window + 1))
    values = np.abs(rng.standard_normal(n)) * np.exp(rng.normal(0, 3))
    values[rng.random(n) < rng.random()] = np.nan
    rolling = pd.Series(values).rolling(window, center=True, min_periods=min_periods)
    assert np.array_equal(running_median(values, window, min_periods=min_periods),
                          rolling.median().to_numpy(), equal_nan=True)
    assert np.array_equal(running_quantile(values, window, 0.3, min_periods=min_periods),
                          rolling.quantile(0.3).to_numpy(), equal_nan=True)


def test_min_periods_errors():
    with pytest.raises(ValueError, match="min_periods must be >= 1"):
        running_median(np.ones(3), 3, min_periods=0)
