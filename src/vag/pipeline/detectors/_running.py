"""Running quantiles and medians without pandas, equal to pandas' to the bit.

``pandas.Series(values).rolling(window, center=True, min_periods=m).quantile(q)`` and
``.median()`` are what the detector's noise level takes (`_engine._noise_quantile`,
`_engine._quiet_quantile`); importing pandas (with pyarrow) costs ~0.35 s per process,
more than the whole detection of a two-minute session. `running_quantile` and
`running_median` give the same numbers: the same centred windows, NaN skipped, the same
`min_periods`, and the same arithmetic on the order statistics (``lo + (hi - lo) *
fraction``; a median's ``(a + b) / 2``).

The order statistics are selected exactly, for all windows at once, from a wavelet
matrix of the values' ranks (`_WaveletMatrix`: one bit of the rank per level, so a
window's k-th smallest takes ``log2(n)`` steps of array arithmetic over all windows);
before, a Python loop kept each window's values in a sorted list as it slid (what pandas'
skiplist holds): 1.6 ms for 1200 frames, the running quantile of a minute's noise level,
and 16 such calls per detection. That loop is the reference in
tests/pipeline/test_running_quantile.py (the tests compare both with pandas).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def running_quantile(values: np.ndarray, window: int, quantile: float, *,
                     min_periods: int = 1) -> np.ndarray:
    """The `quantile` of `values` over a centred window of `window` samples, NaN skipped.

    Parameters
    ----------
    values : np.ndarray [shape=(n,) or (rows, n)]
        NaN where a value is missing; each row on its own (one selection structure for
        all rows: the detector's medians and MADs of one set of frames at once).
    window : int
        Samples, >= 1; sample i's window is ``values[i - window + 1 + (window - 1) // 2 :
        i + 1 + (window - 1) // 2]``, cut at both ends (pandas' ``center=True``).
    quantile : float
        In [0, 1]; linear interpolation between order statistics.
    min_periods : int
        Fewest values a window must hold (pandas' ``min_periods``), >= 1.

    Returns
    -------
    np.ndarray [shape of `values`, float64]
        NaN where a window holds fewer than `min_periods` values.
    """
    if not 0.0 <= quantile <= 1.0:
        raise ValueError(f"quantile must be in [0, 1], not {quantile}")
    _check(window, min_periods)
    used, count, select = _windows(values, window, min_periods)
    out = np.full(used.shape, np.nan)
    if count.size:
        position = quantile * (count - 1)  # as pandas: the float, its integer part, the rest
        k = position.astype(np.int64)
        fraction = position - k
        low, high = select(k, np.minimum(k + 1, count - 1))
        with np.errstate(invalid="ignore", over="ignore"):
            out[used] = np.where(fraction == 0, low, low + (high - low) * fraction)
    return out if np.ndim(values) == 2 else out.ravel()


def running_median(values: np.ndarray, window: int, *, min_periods: int = 1) -> np.ndarray:
    """The median of `values` over a centred window, NaN skipped: pandas' ``rolling(window,
    center=True, min_periods=min_periods).median()`` to the bit (an even count's median is
    the mean of the middle two, ``(a + b) / 2``, not the 0.5 quantile's ``a + (b - a) / 2``,
    which differs in the last bit). Parameters as `running_quantile`."""
    _check(window, min_periods)
    used, count, select = _windows(values, window, min_periods)
    out = np.full(used.shape, np.nan)
    if count.size:
        low, high = select((count - 1) // 2, count // 2)
        with np.errstate(invalid="ignore", over="ignore"):
            out[used] = np.where(count % 2 == 1, low, (low + high) / 2)
    return out if np.ndim(values) == 2 else out.ravel()


def _check(window: int, min_periods: int) -> None:
    if window < 1:
        raise ValueError(f"window must be >= 1, not {window}")
    if min_periods < 1:
        raise ValueError(f"min_periods must be >= 1, not {min_periods}")


def _windows(values: np.ndarray, window: int, min_periods: int
             ) -> tuple[np.ndarray, np.ndarray,
                        Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]]:
    """Which windows hold `min_periods` values at least (shape (rows, n), one row for 1-d
    `values`), their counts of values, and ``select(k1, k2)``: their k1-th and k2-th
    smallest values (0-based, per window, each below its count; windows in row order).

    The rows' values are one sequence, row after row, ranked within their row (a stable
    sort by row, then value: each row's ranks a block of their own, in the order of its own
    stable sort), so that a window, a range inside its row, selects as the row alone would.
    """
    vals = np.asarray(values, dtype=np.float64)
    vals = vals.reshape(1, -1) if vals.ndim != 2 else vals
    rows, n = vals.shape
    finite = ~np.isnan(vals)
    before = np.zeros((rows, n + 1), dtype=np.int64)  # values before each position
    np.cumsum(finite, axis=1, out=before[:, 1:])
    per_row = before[:, -1]
    first = (np.cumsum(per_row) - per_row)[:, None]  # the row's first value in the sequence
    ends = np.arange(n) + ((window - 1) // 2 + 1)  # one past each window's last sample
    # the windows as ranges of the values (NaN left out); `take`, not ``before[:, i]``: a
    # slice and an index array together cost ~7x, and leave a layout that adds slowly
    hi = before.take(np.minimum(ends, n), axis=1)
    hi += first
    lo = before.take(np.maximum(ends - window, 0), axis=1)
    lo += first
    count = hi - lo
    used = count >= min_periods  # (>= 1)
    lo, hi, count = lo[used], hi[used], count[used]
    present = vals[finite]
    if rows == 1:
        order = np.argsort(present, kind="stable")
    else:  # each row's stable sort after the rows before (a lexsort by row, then value,
        # at two thirds of its cost)
        starts = first.ravel().tolist()
        order = np.concatenate([np.argsort(present[a:a + size], kind="stable") + a
                                for a, size in zip(starts, per_row.tolist(), strict=True)])
    ranks = np.empty(present.size, dtype=np.int64)
    ranks[order] = np.arange(present.size)
    matrix = _WaveletMatrix(ranks) if count.size else None
    ordered = present[order]

    def select(k1: np.ndarray, k2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        assert matrix is not None
        # consecutive windows over the same values (the samples that enter and leave the
        # window NaN: the busy frames of a noise level, half of them or more) select the
        # same: once per run
        new = np.ones(lo.size, dtype=bool)
        new[1:] = ((lo[1:] != lo[:-1]) | (hi[1:] != hi[:-1]) | (k1[1:] != k1[:-1])
                   | (k2[1:] != k2[:-1]))
        run = np.cumsum(new) - 1
        a, b, j1, j2 = lo[new], hi[new], k1[new], k2[new]
        # a k2 equal to its k1 (a median's odd count) is not selected again
        other = np.flatnonzero(j2 != j1)
        both = ordered[matrix.kth(np.concatenate((a, a[other])), np.concatenate((b, b[other])),
                                  np.concatenate((j1, j2[other])))]
        first = both[:a.size]
        second = first.copy()
        second[other] = both[a.size:]
        return first[run], second[run]

    return used, count, select


class _WaveletMatrix:
    """The k-th smallest of any range of a sequence of distinct ranks ``0 .. m - 1``.

    Level by level from the top bit of the ranks, the sequence is split stably into those
    with that bit 0 and those with it 1 (the next level's order), keeping per level the
    count of zeros before each position. A range's k-th smallest then follows the range
    down the levels: to the zeros when it holds more than k of them, else to the ones
    (k less the zeros); the range it ends in holds that rank only.
    """

    def __init__(self, ranks: np.ndarray) -> None:
        m = ranks.size
        self.zeros_before: list[tuple[np.ndarray, int]] = []  # per level, top first
        seq = ranks.astype(np.int32)
        for level in reversed(range(max(1, (m - 1).bit_length()))):
            zero = (seq & (1 << level)) == 0
            zeros = np.zeros(m + 1, dtype=np.int32)
            np.cumsum(zero, out=zeros[1:])
            self.zeros_before.append((zeros, int(zeros[-1])))
            seq = np.concatenate((seq[zero], seq[~zero]))
        self.last = seq  # the ranks in the order the last level leaves them

    def kth(self, lo: np.ndarray, hi: np.ndarray, k: np.ndarray) -> np.ndarray:
        """The `k`-th smallest (0-based) of ``ranks[lo:hi]``, per element (k < hi - lo)."""
        q = k.size
        ends = np.concatenate((lo, hi)).astype(np.int32)  # both ends of each range
        k = k.astype(np.int32)
        for zeros, total in self.zeros_before:
            z = zeros.take(ends)  # (take: indexing converts the int32 indices first)
            n_zeros = z[q:] - z[:q]
            one = k >= n_zeros
            k -= n_zeros * one
            ends = np.where(np.concatenate((one, one)), ends + (total - z), z)
        return self.last.take(ends[:q])
