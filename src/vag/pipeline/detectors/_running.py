"""A running quantile without pandas, equal to pandas' to the bit.

``pandas.Series(values).rolling(window, center=True, min_periods=1).quantile(q)`` is what
the detector's noise level takes (`_engine._noise_quantile`); importing pandas (with
pyarrow) costs ~0.35 s per process, more than the whole detection of a two-minute session.
`running_quantile` gives the same numbers: the same centred windows, NaN skipped, and the
same linear interpolation between the two order statistics, computed in the same order
(``lo + (hi - lo) * fraction``), from a sorted list of the window's values kept up to
date as the window slides (what pandas' skiplist holds).
"""

from __future__ import annotations

from bisect import bisect_left, insort

import numpy as np


def running_quantile(values: np.ndarray, window: int, quantile: float) -> np.ndarray:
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

    Returns
    -------
    np.ndarray [shape=(n,), float64]
        NaN where a window holds no value.
    """
    if window < 1:
        raise ValueError(f"window must be >= 1, not {window}")
    if not 0.0 <= quantile <= 1.0:
        raise ValueError(f"quantile must be in [0, 1], not {quantile}")
    vals = np.asarray(values, dtype=np.float64).tolist()
    n = len(vals)
    out = np.full(n, np.nan)
    offset = (window - 1) // 2
    live: list[float] = []  # the window's values, sorted
    lo = hi = 0  # the current window is vals[lo:hi]
    for i in range(n):
        start, stop = max(i + 1 + offset - window, 0), min(i + 1 + offset, n)
        for v in vals[hi:stop]:
            if v == v:  # not NaN
                insort(live, v)
        for v in vals[lo:start]:
            if v == v:
                del live[bisect_left(live, v)]
        lo, hi = start, stop
        count = len(live)
        if count == 0:
            continue
        if count == 1:
            out[i] = live[0]
            continue
        position = quantile * (count - 1)
        k = int(position)
        if position == k:
            out[i] = live[k]
        else:
            low, high = live[k], live[k + 1]
            out[i] = low + (high - low) * (position - k)
    return out
