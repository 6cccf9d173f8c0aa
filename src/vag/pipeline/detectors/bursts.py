"""Bursts: runs of slip events close enough in time to be one stick-slip episode."""

from __future__ import annotations

import operator
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

_TIME, _CANDIDATE = operator.itemgetter(0), operator.itemgetter(1)


@dataclass(frozen=True, eq=False)
class Bursts:
    """Stick-slip bursts.

    Attributes
    ----------
    start_s, end_s : np.ndarray [shape=(n_bursts,)]
        Times of the first and the last event of each burst, s.
    n_events : np.ndarray [shape=(n_bursts,), int]
        Slip events (= stick-slip cycles) in each burst, inferred slips included.
    n_inferred : np.ndarray [shape=(n_bursts,), int], optional
        Of those, the slips inferred from the burst's period (not detected); zeros when
        not given.
    counted_by : tuple of str, optional
        How each burst was counted: ``"events"`` (its detected slips, a regular run) or
        ``"period"`` (accepted for its period, or with missed slips filled in); all
        ``"events"`` when not given.
    """

    start_s: np.ndarray
    end_s: np.ndarray
    n_events: np.ndarray
    n_inferred: np.ndarray | None = None
    counted_by: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        n = int(np.asarray(self.start_s).size)
        if self.n_inferred is None:
            object.__setattr__(self, "n_inferred", np.zeros(n, dtype=np.int64))
        if self.counted_by is None:
            object.__setattr__(self, "counted_by", ("events",) * n)

    @property
    def n_bursts(self) -> int:
        """Number of bursts."""
        return int(self.start_s.size)

    @property
    def duration_s(self) -> np.ndarray:
        """end_s - start_s [shape=(n_bursts,)], s."""
        return self.end_s - self.start_s


def slip_times(slips: Sequence[tuple[float, int]]) -> np.ndarray:
    """The times of (time s, candidate) pairs, as ``np.array([t for t, _ in slips])``
    (float64), at a third of its cost (period tracking turns such lists into arrays
    hundreds of times per stream)."""
    return np.fromiter(map(_TIME, slips), dtype=np.float64, count=len(slips))


def slip_candidates(slips: Sequence[tuple[float, int]]) -> np.ndarray:
    """The candidate indices of (time s, candidate) pairs (int64; -1 for an inferred
    slip), as `slip_times`."""
    return np.fromiter(map(_CANDIDATE, slips), dtype=np.int64, count=len(slips))


def median(values: np.ndarray) -> float:
    """``float(np.median(values))`` of a 1-d float64 array, bit for bit, at a third of its
    cost on the few to few hundred values period tracking takes medians of (its gaps and
    scores, many times per stream): one selection at the middle, the lower middle of an
    even count the largest below it, and their mean as numpy's: summed from 0.0, ``(0.0 +
    a + b) / 2`` (so a median of -0.0 is 0.0, as there). NaN anywhere (or no values) goes
    to `np.median` itself."""
    n = values.size
    if n == 0 or np.isnan(values).any():
        return float(np.median(values))
    h = n // 2
    part = np.partition(values, h)
    if n % 2:  # (in Python floats: the same IEEE arithmetic, an overflow to inf silent)
        return 0.0 + float(part[h])
    return (0.0 + float(part[:h].max()) + float(part[h])) / 2


def nanmedian_rows(values: np.ndarray) -> np.ndarray:
    """``np.nanmedian(values, axis=1)`` of a 2-d float64 array of rows under 600 wide,
    bit for bit, at a twentieth of its cost on the windows of gaps period tracking takes
    them of (for such rows numpy sorts a masked copy, in Python-level steps): each row
    sorted (NaN last) and the sum of its middle two halved, of an odd count the middle one
    twice; NaN for a row of NaN only (without numpy's warning). Infinite values, or wider
    rows, go to `np.nanmedian` itself."""
    rows, width = values.shape
    if width >= 600 or np.isinf(values).any():
        return np.nanmedian(values, axis=1)
    ordered = np.sort(values, axis=1)
    count = width - np.count_nonzero(np.isnan(values), axis=1)
    h = count // 2
    low = np.where(count % 2 == 1, h, h - 1)
    r = np.arange(rows)
    out = (ordered[r, np.maximum(low, 0)] + ordered[r, np.minimum(h, width - 1)]) / 2
    out[count == 0] = np.nan
    return out


def quantile(values: np.ndarray, q: float) -> float:
    """``float(np.quantile(values, q))`` (method ``"linear"``) of a 1-d float64 array of
    finite values, bit for bit, at a quarter of its cost on the few hundred values the
    noise level takes it of (twice per pass): numpy's own steps without its checks and
    dispatch, the virtual index ``(n - 1) q``, the same partition (so a -0.0 or 0.0 lands
    where it does there), beyond the last value the last (the fraction then measured from
    -1, as there), and numpy's ``_lerp`` (from the upper value where the fraction is at
    least one half). Non-finite values, no values or `q` outside [0, 1] go to
    `np.quantile` itself."""
    n = values.size
    if n == 0 or not 0.0 <= q <= 1.0 or not np.isfinite(values).all():
        return float(np.quantile(values, q))
    v = (n - 1) * q
    lo = -1 if v >= n - 1 else int(v // 1.0)
    hi = -1 if lo < 0 else lo + 1
    part = np.partition(values, sorted({0, -1, lo, hi}))
    a, b = float(part[lo]), float(part[hi])
    fraction = v - lo
    diff = b - a
    return b - diff * (1.0 - fraction) if fraction >= 0.5 else a + diff * fraction


def irregularity(times_s: np.ndarray) -> float:
    """Median |difference of successive gaps| over the median gap of a run of events.

    Stick-slip's period changes slowly, so successive gaps are alike (< 0.35 in the
    model's start transients, ~0 on a plateau, robust to the odd missed or extra slip);
    for events at random times (noise peaks, clicks) it is ~0.7-0.9. 0 for fewer than
    three events.
    """
    gaps = np.diff(np.asarray(times_s, dtype=float))
    if gaps.size < 2:
        return 0.0
    return float(median(np.abs(np.diff(gaps))) / max(median(gaps), 1e-300))


def group_bursts(times_s: np.ndarray, *, max_gap_s: float, min_events: int,
                 max_irregularity: float = np.inf) -> tuple[np.ndarray, Bursts]:
    """Group sorted event times into bursts.

    A burst is a maximal run of events in which each gap to the next is at most
    `max_gap_s`, with at least `min_events` events and an `irregularity` of at most
    `max_irregularity`. Stick-slip repeats every few ms to a few tens of ms, regularly;
    isolated clicks and noise peaks are rare and irregular.

    Parameters
    ----------
    times_s : np.ndarray [shape=(n,)]
        Event times, s, non-decreasing.
    max_gap_s : float
        s.
    min_events : int
    max_irregularity : float
        Largest `irregularity` of a burst (default: no limit).

    Returns
    -------
    burst_ids : np.ndarray [shape=(n,), int]
        0-based burst of each event, -1 when not in a burst.
    bursts : Bursts
    """
    times = np.asarray(times_s, dtype=float)
    if times.size == 0:
        empty = np.empty(0)
        return np.empty(0, dtype=np.int64), Bursts(empty, empty.copy(),
                                                   np.empty(0, dtype=np.int64))
    run = np.concatenate(([0], np.cumsum(np.diff(times) > max_gap_s)))
    sizes = np.bincount(run)
    first = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    last = np.cumsum(sizes) - 1
    good = sizes >= min_events
    if np.isfinite(max_irregularity):
        for r in np.flatnonzero(good):  # one per candidate burst, not per event
            good[r] = irregularity(times[first[r]:last[r] + 1]) <= max_irregularity
    label = np.where(good, np.cumsum(good) - 1, -1)
    burst_ids = label[run].astype(np.int64)
    return burst_ids, Bursts(start_s=times[first[good]], end_s=times[last[good]],
                             n_events=sizes[good].astype(np.int64))
