"""Running quantiles and medians without pandas, equal to pandas' to the bit.

``pandas.Series(values).rolling(window, center=True, min_periods=m).quantile(q)`` and
``.median()`` are what the detector's noise level takes (`_engine._noise_quantile`,
`_engine._quiet_quantile`); importing pandas (with pyarrow) costs ~0.35 s per process,
more than the whole detection of a two-minute session. `running_quantile` and
`running_median` give the same numbers: the same centred windows, NaN skipped, the same
`min_periods`, and the same arithmetic on the order statistics (``lo + (hi - lo) *
fraction``; a median's ``(a + b) / 2``), from a sorted list of the window's values kept
up to date as the window slides (what pandas' skiplist holds).
"""

from __future__ import annotations

import math
from bisect import bisect_left, insort
from collections.abc import Callable

import numpy as np


def running_quantile(values: np.ndarray, window: int, quantile: float, *,
                     min_periods: int = 1) -> np.ndarray:
    """The `quantile` of `values` over a centred window of `window` samples, NaN skipped.

    Parameters
    ----------
    values : np.ndarray [shape=(n,)]
        NaN where a value is missing.
    window : int
        Samples, >= 1; sample i's window is ``values[i - window + 1 + (window - 1) // 2 :
        i + 1 + (window - 1) // 2]``, cut at both ends (pandas' ``center=True``).
    quantile : float
        In [0, 1]; linear interpolation between order statistics.
    min_periods : int
        Fewest values a window must hold (pandas' ``min_periods``), >= 1.

    Returns
    -------
    np.ndarray [shape=(n,), float64]
        NaN where a window holds fewer than `min_periods` values.
    """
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


def running_median(values: np.ndarray, window: int, *, min_periods: int = 1) -> np.ndarray:
    """The median of `values` over a centred window, NaN skipped: pandas' ``rolling(window,
    center=True, min_periods=min_periods).median()`` to the bit (an even count's median is
    the mean of the middle two, ``(a + b) / 2``, not the 0.5 quantile's ``a + (b - a) / 2``,
    which differs in the last bit). Parameters as `running_quantile`."""

    def pick(live: list[float]) -> float:
        middle = len(live) // 2
        return live[middle] if len(live) % 2 else (live[middle - 1] + live[middle]) / 2

    return _running(values, window, min_periods, pick)


def _running(values: np.ndarray, window: int, min_periods: int,
             pick: Callable[[list[float]], float]) -> np.ndarray:
    """`pick` of each centred window's values, sorted (NaN left out)."""
    if window < 1:
        raise ValueError(f"window must be >= 1, not {window}")
    if min_periods < 1:
        raise ValueError(f"min_periods must be >= 1, not {min_periods}")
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
