"""`running_quantile` and `running_median` equal pandas' centred rolling ones, bit for bit,
and so does the loop they replaced (`running_quantile_loop`, `running_median_loop`, kept
here as the reference): the tests of pandas run for both, and random inputs compare the
two."""

from __future__ import annotations

import math
from bisect import bisect_left, insort
from collections.abc import Callable

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vag.pipeline.detectors._running import (
    _check,
    _WaveletMatrix,
    running_median,
    running_quantile,
)


def running_quantile_loop(values: np.ndarray, window: int, quantile: float, *,
                          min_periods: int = 1) -> np.ndarray:
    """`running_quantile` by a loop over the windows, each one's values kept sorted as it
    slides (the reference)."""
    if not 0.0 <= quantile <= 1.0:
        raise ValueError(f"quantile must be in [0, 1], not {quantile}")

    def pick(live: list[float]) -> float:
        count = len(live)
        if count == 1:
            return live[0]
        position = quantile * (count - 1)
        k = int(position)
        if position == k:
            return live[k]
        low, high = live[k], live[k + 1]
        return low + (high - low) * (position - k)

    return _running(values, window, min_periods, pick)


def running_median_loop(values: np.ndarray, window: int, *, min_periods: int = 1
                        ) -> np.ndarray:
    """`running_median` by a loop over the windows (the reference)."""

    def pick(live: list[float]) -> float:
        middle = len(live) // 2
        return live[middle] if len(live) % 2 else (live[middle - 1] + live[middle]) / 2

    return _running(values, window, min_periods, pick)


def _running(values: np.ndarray, window: int, min_periods: int,
             pick: Callable[[list[float]], float]) -> np.ndarray:
    """`pick` of each centred window's values, sorted (NaN left out)."""
    _check(window, min_periods)
    vals = np.asarray(values, dtype=np.float64).tolist()
    n = len(vals)
    out = [math.nan] * n
    offset = (window - 1) // 2  # sample i's window: vals[i + offset + 1 - window : i + offset + 1]
    live = sorted(v for v in vals[:offset] if v == v)  # its values, sorted; NaN left out
    for i in range(n):
        enter = i + offset  # one value enters the window and one leaves it, when they exist
        if enter < n:
            v = vals[enter]
            if v == v:  # not NaN
                insort(live, v)
        if enter >= window:
            v = vals[enter - window]
            if v == v:
                del live[bisect_left(live, v)]
        if live and len(live) >= min_periods:
            out[i] = pick(live)
    return np.array(out, dtype=np.float64)


#: The selection by a wavelet matrix, and the loop that is its reference.
QUANTILES = [running_quantile, running_quantile_loop]
MEDIANS = [running_median, running_median_loop]


def _pandas(values: np.ndarray, window: int, q: float) -> np.ndarray:
    return (pd.Series(values).rolling(window, center=True, min_periods=1).quantile(q)
            .to_numpy())


@pytest.mark.parametrize("running_quantile", QUANTILES)
@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("window", [1, 2, 3, 4, 7, 40, 400])
def test_equals_pandas(seed, window, running_quantile):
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
@pytest.mark.parametrize("running_quantile", QUANTILES)
def test_empty_silent_constant_and_all_missing(values, window, running_quantile):
    got = running_quantile(values, window, 0.1)
    assert got.shape == values.shape
    assert np.array_equal(got, _pandas(values, window, 0.1), equal_nan=True)


@pytest.mark.parametrize("running_quantile", QUANTILES)
def test_ties_and_runs(running_quantile):
    values = np.repeat([1.0, 3.0, 2.0, 2.0, 5.0], 37)
    for window in (6, 37, 100):
        for q in (0.1, 0.5):
            assert np.array_equal(running_quantile(values, window, q),
                                  _pandas(values, window, q))


@pytest.mark.parametrize("running_quantile", QUANTILES)
def test_errors(running_quantile):
    with pytest.raises(ValueError, match="window must be >= 1"):
        running_quantile(np.ones(3), 0, 0.5)
    with pytest.raises(ValueError, match=r"quantile must be in \[0, 1\]"):
        running_quantile(np.ones(3), 3, 1.5)


@pytest.mark.parametrize("running_quantile", QUANTILES)
def test_equals_pandas_on_the_detector_frames(running_quantile):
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


@pytest.mark.parametrize(("running_quantile", "running_median"),
                         list(zip(QUANTILES, MEDIANS, strict=True)))
@pytest.mark.parametrize("seed", range(40))
def test_min_periods_and_the_median_equal_pandas(seed, running_quantile, running_median):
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


@pytest.mark.parametrize("running_median", MEDIANS)
def test_min_periods_errors(running_median):
    with pytest.raises(ValueError, match="min_periods must be >= 1"):
        running_median(np.ones(3), 3, min_periods=0)
    with pytest.raises(ValueError, match="min_periods must be >= 1"):
        running_quantile(np.ones(3), 3, 0.5, min_periods=0)


@st.composite
def _series(draw):
    """Values with ties, runs of NaN and of one value, and a window, `min_periods` and a
    quantile: tiny windows, windows longer than the series, all of it missing."""
    n = draw(st.integers(0, 120))
    levels = draw(st.lists(st.floats(-1e6, 1e6, allow_nan=False, width=64), min_size=1,
                           max_size=6))  # few distinct values: ties
    values = np.array(draw(st.lists(st.one_of(st.sampled_from(levels),
                                              st.floats(0, 10, allow_nan=False),
                                              st.just(np.nan)),
                                    min_size=n, max_size=n)), dtype=np.float64)
    for _ in range(draw(st.integers(0, 3))):  # runs of NaN or of one value
        a = draw(st.integers(0, max(0, n - 1)))
        values[a:a + draw(st.integers(0, 40))] = draw(st.sampled_from([np.nan, levels[0]]))
    window = draw(st.integers(1, 150))
    min_periods = draw(st.integers(1, window))
    quantile = draw(st.one_of(st.sampled_from([0.0, 0.01, 0.5, 1.0]), st.floats(0, 1)))
    return values, window, min_periods, quantile


@settings(max_examples=400, deadline=None)
@given(_series())
def test_selection_equals_the_loop_and_pandas(case):
    values, window, min_periods, quantile = case
    rolling = pd.Series(values, dtype=np.float64).rolling(window, center=True,
                                                          min_periods=min_periods)
    got = running_quantile(values, window, quantile, min_periods=min_periods)
    assert np.array_equal(got, running_quantile_loop(values, window, quantile,
                                                     min_periods=min_periods), equal_nan=True)
    assert np.array_equal(got, rolling.quantile(quantile).to_numpy(), equal_nan=True)
    got = running_median(values, window, min_periods=min_periods)
    assert np.array_equal(got, running_median_loop(values, window, min_periods=min_periods),
                          equal_nan=True)
    assert np.array_equal(got, rolling.median().to_numpy(), equal_nan=True)


@pytest.mark.parametrize("m", [1, 2, 3, 5, 64, 65, 300])
def test_wavelet_matrix_kth_of_every_range(m):
    """Every range's every order statistic, against a sort."""
    ranks = np.random.default_rng(m).permutation(m)
    matrix = _WaveletMatrix(ranks)
    lo, hi = np.triu_indices(m + 1, 1)
    if m > 100:  # a sample of the ranges
        pick = np.random.default_rng(0).choice(lo.size, 3000, replace=False)
        lo, hi = lo[pick], hi[pick]
    size = hi - lo
    for frac in (0.0, 0.3, 0.999):
        k = (frac * size).astype(np.int64)
        want = [np.sort(ranks[a:b])[j] for a, b, j in zip(lo, hi, k, strict=True)]
        assert np.array_equal(matrix.kth(lo, hi, k), want)


def test_an_hour_of_frames_equals_the_loop():
    """72 000 frames (an hour of 50 ms frames) with the shipped window of 400."""
    rng = np.random.default_rng(3)
    values = np.abs(rng.standard_normal(72_000)) * np.linspace(0.5, 2, 72_000)
    values[rng.random(values.size) < 0.4] = np.nan
    values[20_000:21_000] = np.nan
    assert np.array_equal(running_quantile(values, 400, 0.1),
                          running_quantile_loop(values, 400, 0.1), equal_nan=True)
    assert np.array_equal(running_median(values, 400, min_periods=40),
                          running_median_loop(values, 400, min_periods=40), equal_nan=True)
