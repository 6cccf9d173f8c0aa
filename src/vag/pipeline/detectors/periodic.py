"""Period-aware bursts: stick-slip as a train with a slowly varying period.

On a real knee half the slips of a burst can sink below the event threshold. The train is
still there: a missed slip leaves a gap near an integer multiple of the running period,
and a slip just below the threshold still has a peak of the detection function where the
period puts it. So, on the candidates of the whole stream (every local maximum of the
detection function with its score: peak minus noise baseline, in robust noise scales):

1. *runs* of events (score above ``threshold_sigma``) with gaps of at most
   ``max_event_gap_ms`` and at least ``min_burst_events`` events, as `group_bursts` forms;
2. per gap, the *local period*: gaps within +- `WINDOW_GAPS` of it are explained by the
   largest period P of which at least ``min_periodic_fraction`` of them are near a
   multiple k P, k <= ``max_missed_slips`` + 1, within ``period_tolerance`` P
   (`harmonic_period`; the largest, so P / 2, which explains as much, is not taken);
3. a run is a burst when it is regular (irregularity <= ``max_burst_irregularity``, the
   rule of `group_bursts`); otherwise, when that share of its gaps are k x P, its pieces
   between the other gaps are candidate bursts (so random events before or after a train
   do not join it);
4. *filling*: a gap of k periods holds k - 1 missed slips; each is looked for as a
   candidate scoring above ``gate_sigma`` within ``slot_tolerance_ms`` (at most
   ``period_tolerance`` of a period) of where the period puts it, and where there is none
   it is *inferred* at that expected time; a periodic (not regular) burst needs at least
   ``min_found_fraction`` of those missed slips found, not inferred (random events that
   happen to fit a period leave its slots empty);
5. *edges*: the train is followed beyond its first and last events by the period, with
   candidates scoring above ``edge_gate_sigma``, up to ``max_edge_missed_slips`` missed
   slips in a row (the inferred ones between found ones are kept);
6. *periodicity*, where single slips are invisible: frame-wise (``periodicity_window_s``)
   autocorrelation of the peaks scoring above ``periodicity_gate_sigma`` finds stretches
   with a period most peaks share (`_periodicity_bursts`); their slips are the peaks on
   that grid with the empty slots filled as in 4, so the count integrates the slip rate;
   from each burst found so far the periodicity goes on, frame by frame, on the peaks
   above ``gate_sigma`` (a friction patch's slips, too weak for the periodicity gate,
   `_anchored_stretches`), beyond chance (`_beyond_chance`);
7. *clean-up* (`_tidy`): found slips off a burst's grid leave it (`_on_grid`,
   `_off_grid_runs`), a burst counted by its period is cut where it loses the period
   (`_split_off_period`), each run of inferred slips is checked against one phase fitted
   over the found slips around it (`_refit_inferred`, `_fitted_grid`), a short group off
   the grid across an empty gap at either end leaves it (`_off_grid_ends`), and its ends
   are trimmed to found slips not beyond a run of inferred ones (`_trim`);
8. consecutive bursts of one period at most ``max_missed_slips`` + 1 periods apart are
   joined, keeping the phase (`_join`, `_whole_periods`; each end's period fitted over its
   found slips and weighted by its precision, `_period_weight`), a short piece off the
   phase right next to a long train is dropped (`_off_phase`), and bursts that overlap
   are merged.

Everything runs on the small per-candidate arrays after the block engine, so chunked
reading gives the same result bit for bit.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.stats import binom

from vag.pipeline.detectors._chirp import busy_times, chirp_slips_outside, chirp_trains
from vag.pipeline.detectors.bursts import (
    irregularity,
    median,
    nanmedian_rows,
    slip_candidates,
    slip_times,
)

#: Gaps on either side of a gap from which its local period is estimated.
WINDOW_GAPS = 8
#: A longer period is taken over a shorter one when it explains at most this share of the
#: gaps less (a gap or two of jitter in a window of 17).
OCTAVE_SLACK = 0.1
#: A slip followed beyond a train's first or last event must score at least this share of
#: the median score of the train's nearest found slips: a slip's amplitude does not depend
#: on the velocity and the gain drifts slowly, so a train does not end in much weaker slips,
#: but the background holds weak peaks in every slot (the commonest false event).
EDGE_SCORE_FRACTION = 0.5
#: A found slip inside a burst splitting a gap of one period into two parts both this far
#: (in periods) from a whole number is off the train's grid (a click or background peak
#: within the train), and is not one of its slips.
OFF_GRID = 0.25
#: A group of fewer than ``min_burst_events`` slips at a burst's end is no part of it where
#: the burst, missing its slots at its own rate, would leave the missed slots between the
#: group and the rest in a row less often than this (`_trim`, in the last clean-up).
END_GROUP_CHANCE = 0.05
#: The half-way slots of a train's grid are quiet when at most this share of them hold a
#: gated candidate (the background fills ~5 % of slots on the real recordings; a train
#: seen at twice its period fills 25-40 % of them at 0-3 dB).
QUIET_HALF_SLOTS = 0.1
#: A piece cut out of a run whose median gap is more than this many times that of the
#: run's longest piece is sparse: at most one slip in this many is seen there.
SPARSE_GAP = 2.0
#: A frame measured on the gated peaks (too few above ``periodicity_gate_sigma``) is
#: periodic only when peaks at random share its lag this rarely, over all lags tried.
PERIODICITY_CHANCE = 1e-4
#: A hole in a burst (`_filled_holes`): a gap of no whole number of its local period at
#: least this many shortest periods (``min_period_s``) long, where a train of another
#: period may hide.
HOLE_SLOTS = 4

#: The times (s, float64) and candidates (int64, -1 for an inferred slip) of a burst's slips
#: in order, as `slip_times` and `slip_candidates` read them from its list.
_Slips = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class PeriodRules:
    """The parameters of period-aware grouping (config [detect]), in s where a time."""

    gate: float
    edge_gate: float
    max_gap_s: float
    min_events: int
    max_irregularity: float
    period_tolerance: float
    slot_tolerance_s: float
    max_missed: int
    max_edge_missed: int
    min_periodic_fraction: float
    min_found_fraction: float
    min_period_s: float
    periodicity_gate: float
    periodicity_window_s: float
    periodicity_min_events: int
    periodicity_min_fraction: float
    #: Time constant of a slip transient's decay, 1 / (xi w_n) of the template (s): how
    #: long a strong peak hides the weaker ones after and before it (`_shadow`).
    decay_s: float


@dataclass(frozen=True, eq=False)
class TrackedEvents:
    """Events after period-aware grouping.

    Attributes
    ----------
    times_s : np.ndarray [shape=(n,)]
        Sorted event times, s (candidate onsets; expected times for inferred slips).
    candidate : np.ndarray [shape=(n,), int]
        Index into the candidates, -1 for an inferred slip.
    burst_ids : np.ndarray [shape=(n,), int]
        0-based burst, -1 for an isolated event.
    counted_by : tuple of str [n_bursts]
        ``"events"`` (a regular run of events, counted by them), ``"period"`` (accepted
        for its period or with missed slips filled in) or ``"periodicity"`` (found by the
        periodicity of the gated candidates where few slips pass the threshold; its count
        is the integral of its slip rate).
    """

    times_s: np.ndarray
    candidate: np.ndarray
    burst_ids: np.ndarray
    counted_by: tuple[str, ...]


def harmonic_period(gaps: np.ndarray, *, tolerance: float, max_multiple: int,
                    min_fraction: float, min_period_s: float) -> float:
    """The period P of which most of `gaps` (>= `min_fraction`) are k x P, or NaN.

    A gap g is k x P when k = round(g / P) is 1..`max_multiple` and |g / P - k| <=
    `tolerance`. The returned P is refined as the median of g / k over the explained gaps.
    """
    # (called on a train's 8 end gaps dozens of times per stream: the cost is the number of
    # numpy calls. A candidate repeated gives a row equal to its twin's, so the largest
    # good one is the same without `np.unique`; the median of the few g / k in floats as
    # `bursts.median`, which is np.median's to the bit)
    gaps = np.asarray(gaps, dtype=float)
    if gaps.size == 0:
        return float("nan")
    cand = np.divide.outer(gaps, np.arange(1, max_multiple + 1)).ravel()
    cand = np.sort(cand[cand >= min_period_s])
    if cand.size == 0:
        return float("nan")
    ratio = gaps / cand[:, None]
    k = np.rint(ratio)
    ok = (k >= 1) & (k <= max_multiple) & (np.abs(ratio - k) <= tolerance)
    frac = np.add.reduce(ok, axis=1) / gaps.size
    best = float(frac.max())
    if best < min_fraction:
        return float("nan")
    # the largest period that explains nearly as many gaps as the best one: P / 2 explains
    # every gap P does (so it is not taken), 2 P only the even multiples (so it is not taken)
    j = int(np.flatnonzero(frac >= best - OCTAVE_SLACK)[-1])  # cand is sorted
    v = sorted(g / q for g, q, o in zip(gaps.tolist(), k[j].tolist(), ok[j].tolist(),
                                        strict=True) if o)
    if not v:  # (only with min_fraction <= 0)
        return float("nan")
    h = len(v) // 2
    return 0.0 + v[h] if len(v) % 2 else (0.0 + v[h - 1] + v[h]) / 2


def local_periods(gaps: np.ndarray, rules: PeriodRules) -> np.ndarray:
    """Per gap, the local period (NaN where the neighbouring gaps show none), s."""
    gaps = np.asarray(gaps, dtype=float)
    n = gaps.size
    out = np.full(n, np.nan)
    if n == 0:
        return out
    tol = rules.period_tolerance
    # every gap's window at once, NaN-padded at the ends to 2 WINDOW_GAPS + 1; its median
    # from the sorted row (NaN sorts last; `np.median` of the window to the bit)
    padded = np.concatenate((np.full(WINDOW_GAPS, np.nan), gaps, np.full(WINDOW_GAPS, np.nan)))
    # (a strided view, read only; `as_strided` costs as much as the median below)
    windows = np.ndarray((n, 2 * WINDOW_GAPS + 1), buffer=padded,
                         strides=(padded.itemsize, padded.itemsize))
    windows.flags.writeable = False
    i = np.arange(n)
    size = np.minimum(i, WINDOW_GAPS) + np.minimum(n - 1 - i, WINDOW_GAPS) + 1
    ordered = np.sort(windows, axis=1)
    med = ordered[i, size // 2]
    even = np.flatnonzero(size % 2 == 0)  # at the ends only
    med[even] = (ordered[even, size[even] // 2 - 1] + med[even]) / 2
    # the usual case: a plateau of equal gaps (one median, no search)
    # (the windows' columns as rows: the counts summed over 2 WINDOW_GAPS + 1 rows of all
    # gaps, not along each window, at half the cost)
    near = np.abs(windows.T / med - 1.0) <= tol  # the padding: NaN, not near
    plateau = np.add.reduce(near, axis=0) / size >= rules.min_periodic_fraction
    out[plateau] = med[plateau]
    rest = np.flatnonzero(~plateau)
    if rest.size:  # the search, all windows at once
        out[rest] = _harmonic_periods(windows[rest], size[rest], tolerance=tol,
                                      max_multiple=rules.max_missed + 1,
                                      min_fraction=rules.min_periodic_fraction,
                                      min_period_s=rules.min_period_s)
    return out


def _local_periods(gaps: np.ndarray, rules: PeriodRules, memo: dict | None) -> np.ndarray:
    """`local_periods` of `gaps` (float64), kept in `memo` (`track_bursts`' one) by their
    bytes and looked up there (read-only): a regular run's gaps are its burst's in
    `_on_grid` when `_covered` and `_tidy` clean it up (12 of the 22 calls on the bench
    signal)."""
    if memo is None:
        return local_periods(gaps, rules)
    gaps = np.asarray(gaps, dtype=float)
    key = ("periods", gaps.tobytes())
    out = memo.get(key)
    if out is None:
        out = memo[key] = local_periods(gaps, rules)
        out.flags.writeable = False
    return out


def _harmonic_periods(windows: np.ndarray, size: np.ndarray, *, tolerance: float,
                      max_multiple: int, min_fraction: float, min_period_s: float,
                      rows_at_once: int = 256) -> np.ndarray:
    """`harmonic_period` of each row of `windows` (gaps, NaN where none; `size` of them
    per row), bit for bit, for `rows_at_once` rows at a time (bounded memory).

    The candidate periods of a row, sorted, with the repeats and those below
    `min_period_s` marked invalid (the row's ``np.unique``); the largest valid one that
    explains nearly as many gaps as the best, refined as the median of g / k over the gaps
    it explains (from the sorted row: NaN sorts last).
    """
    out = np.full(windows.shape[0], np.nan)
    multiples = np.arange(1, max_multiple + 1)
    for a in range(0, windows.shape[0], rows_at_once):
        g = windows[a:a + rows_at_once]
        r = np.arange(g.shape[0])
        cand = (g[:, :, None] / multiples).reshape(g.shape[0], -1)
        cand = np.sort(np.where(cand >= min_period_s, cand, np.nan), axis=1)
        valid = ~np.isnan(cand)
        valid[:, 1:] &= cand[:, 1:] != cand[:, :-1]
        ratio = g[:, None, :] / cand[:, :, None]
        k = np.rint(ratio)
        ok = (k >= 1) & (k <= max_multiple) & (np.abs(ratio - k) <= tolerance)
        frac = np.where(valid, np.count_nonzero(ok, axis=2) / size[a:a + rows_at_once, None],
                        -np.inf)
        best = frac.max(axis=1)
        good = frac >= (best - OCTAVE_SLACK)[:, None]
        j = good.shape[1] - 1 - np.argmax(good[:, ::-1], axis=1)  # the largest good one
        okj, kj = ok[r, j], k[r, j]
        refined = np.sort(np.divide(g, kj, out=np.full(g.shape, np.nan), where=okj), axis=1)
        n = np.count_nonzero(okj, axis=1)
        mid = refined[r, n // 2]
        med = np.where(n % 2, mid, (refined[r, np.maximum(n // 2 - 1, 0)] + mid) / 2)
        out[a:a + rows_at_once] = np.where(best >= min_fraction, med, np.nan)
    return out


def _best_in_slot(expected: float, window_s: float, times: np.ndarray, weak: np.ndarray,
                  scores: np.ndarray, floor: float = -np.inf) -> int:
    """The best-scoring gated candidate within `window_s` of `expected` (scoring above
    `floor`), or -1."""
    weak_s = times[weak]  # (once: `weak` holds thousands)
    lo = np.searchsorted(weak_s, expected - window_s, side="left")
    hi = np.searchsorted(weak_s, expected + window_s, side="right")
    if hi <= lo:
        return -1
    idx = weak[lo:hi]
    best = int(idx[np.argmax(scores[idx])])
    return best if scores[best] > floor else -1


def _fill(t0: float, t1: float, k: int, times: np.ndarray, weak: np.ndarray,
          scores: np.ndarray, rules: PeriodRules) -> list[tuple[float, int]]:
    """The k - 1 slips between events at `t0` and `t1` (found or inferred), in order."""
    out: list[tuple[float, int]] = []
    prev = t0
    for j in range(1, k):
        q = (t1 - prev) / (k - j + 1)  # re-phase on what was found so far
        expected = prev + q
        c = _best_in_slot(expected, min(rules.slot_tolerance_s, rules.period_tolerance * q),
                          times, weak, scores)
        if c >= 0 and times[c] < t1 - 0.5 * q:
            out.append((float(times[c]), c))
            prev = float(times[c])
        else:
            out.append((expected, -1))
            prev = expected
    return out


def _extend(start: float, period: float, direction: int, limit: float, times: np.ndarray,
            weak: np.ndarray, scores: np.ndarray, rules: PeriodRules, floor: float = -np.inf,
            *, to_limit: bool = False) -> list[tuple[float, int]]:
    """Slips beyond a burst's end (`direction` +1) or start (-1), up to `limit`, scoring
    above `floor`: slot by slot at `period`, each slot's best gated candidate taken (the
    grid re-phased on it) or the slot inferred, until ``max_edge_missed_slips`` + 1 slots
    in a row are empty (the inferred ones after the last found slip are not kept).
    `to_limit`: every slot up to `limit`, found or inferred (`_one_sided`)."""
    out: list[tuple[float, int]] = []
    pending: list[tuple[float, int]] = []
    prev, misses = start, 0
    window = min(rules.slot_tolerance_s, rules.period_tolerance * period)
    while to_limit or misses <= rules.max_edge_missed:
        expected = prev + direction * period
        if (expected - limit) * direction >= 0:
            break
        c = _best_in_slot(expected, window, times, weak, scores, floor)
        if c >= 0:
            out += [*pending, (float(times[c]), c)]
            pending, misses, prev = [], 0, float(times[c])
        else:
            pending.append((expected, -1))
            misses, prev = misses + 1, expected
    return out + pending if to_limit else out


def track_bursts(times_s: np.ndarray, scores: np.ndarray, strong: np.ndarray,
                 rules: PeriodRules, *, span_s: tuple[float, float]) -> TrackedEvents:
    """Events and period-aware bursts from all candidates of a stream.

    Parameters
    ----------
    times_s : np.ndarray [shape=(n_candidates,)]
        Candidate onsets, s, non-decreasing.
    scores : np.ndarray [shape=(n_candidates,)]
        (peak - noise baseline) / robust noise sd; -inf where no event may be taken.
    strong : np.ndarray [shape=(n_events,), int]
        Indices of the candidates that are events (above the threshold), in time order.
    rules : PeriodRules
    span_s : (float, float)
        First and last time at which a slip may be inferred (the recording), s.
    """
    times = np.asarray(times_s, dtype=float)
    scores = np.asarray(scores, dtype=float)
    strong = np.asarray(strong, dtype=np.int64)
    weak = np.flatnonzero(scores > rules.gate)
    bursts: list[list[tuple[float, int]]] = []
    periodic_flags: list[bool] = []
    counted: list[str] = []
    # `_tidy`'s pieces and the local periods of the gaps `_bursts_of_run` and `_on_grid` take
    # them of (`_local_periods`): a burst that no edge extends is tidied once, a regular run
    # of events that the clean-up, merging and joining left as it was is not tidied again,
    # and a run's gaps are its burst's until an edge or a fill changes them
    memo: dict = {}
    st = times[strong]
    if st.size:
        run = np.concatenate(([0], np.cumsum(np.diff(st) > rules.max_gap_s)))
        bounds = np.flatnonzero(np.diff(np.concatenate(([-1], run, [run[-1] + 1]))))
        for a, b in itertools.pairwise(bounds):
            if b - a < rules.min_events:
                continue
            for members, periodic in _bursts_of_run(strong[a:b], times, weak, scores, rules,
                                                    memo=memo):
                bursts.append(members)
                periodic_flags.append(periodic)
                counted.append("period" if periodic else "events")
    # where single slips are invisible: periodic stretches of the gated candidates
    covered = _covered(bursts, counted, times, weak, scores, rules, memo=memo)
    for members in _periodicity_bursts(times, np.flatnonzero(scores > rules.periodicity_gate),
                                       weak, scores, rules, covered):
        inside = _within(slip_times(members), covered, rules.slot_tolerance_s)
        members = list(itertools.compress(members, (~inside).tolist()))
        if len(members) >= rules.min_events:
            bursts.append(members)
            periodic_flags.append(True)
            counted.append("periodicity")
    order = sorted(range(len(bursts)), key=lambda n: bursts[n][0][0])
    bursts = [bursts[n] for n in order]
    periodic_flags = [periodic_flags[n] for n in order]
    counted = [counted[n] for n in order]
    edge = np.flatnonzero(scores > rules.edge_gate)
    # edges (beyond a train's end only stronger peaks: a background peak a period on is
    # the commonest false event), then merge what overlaps
    known: list[_Slips | None] = []  # (the slips of each burst no edge extends, for `_tidy`)
    for n, members in enumerate(bursts):
        ts = slip_times(members)
        gaps = np.diff(ts)
        p_start, p_end = median(gaps[:WINDOW_GAPS]), median(gaps[-WINDOW_GAPS:])
        before = bursts[n - 1][-1][0] if n else span_s[0]
        after = bursts[n + 1][0][0] if n + 1 < len(bursts) else span_s[1]
        cs = slip_candidates(members)
        found = cs[cs >= 0]
        head = _extend(ts[0], p_start, -1, max(before, ts[0] - rules.max_gap_s), times, edge,
                       scores, rules, _edge_floor(scores, found[:WINDOW_GAPS]))
        tail = _extend(ts[-1], p_end, +1, min(after, ts[-1] + rules.max_gap_s), times, edge,
                       scores, rules, _edge_floor(scores, found[-WINDOW_GAPS:]))
        if (head or tail) and counted[n] == "events":
            counted[n] = "period"
        bursts[n] = head[::-1] + members + tail
        known.append(None if head or tail else (ts, cs))
    bursts, counted = _merge(*_tidy(bursts, counted, times, weak, scores, rules, split=True,
                                    memo=memo, slips=known))
    bursts, counted = _join(bursts, counted, times, weak, scores, rules)
    bursts, counted = _filled_holes(bursts, counted, times, weak, scores, rules, memo=memo)
    bursts, counted = _bridged(bursts, counted, times, weak, scores, rules)
    # a periodicity burst of fewer than periodicity_min_events slips that no fill or bridge
    # took in is a burst only where it is regular by itself (step 5's rule): what is left
    # of a stretch once a threshold-seeded burst took its span may be the background
    # before it (abvag3 at 2.5 mm/s, 3 dB, seed 1: gaps of 7 and 27 ms against 11.3)
    keep = [kind != "periodicity" or len(m) >= rules.periodicity_min_events
            or irregularity(slip_times(m)) <= rules.max_irregularity
            for m, kind in zip(bursts, counted, strict=True)]
    bursts = list(itertools.compress(bursts, keep))
    counted = list(itertools.compress(counted, keep))
    bursts, counted = _tidy(bursts, counted, times, weak, scores, rules, split=False,
                            memo=memo)
    memo.clear()  # (what it holds is garbage from here on: not at the peak of _assemble)
    # start transients (the period shrinking as the knee speeds up): their slips around
    busy = busy_times(bursts)  # where no start transient can begin
    chirps = chirp_slips_outside(chirp_trains(
        times, scores, gate=rules.gate, min_period_s=rules.min_period_s,
        slot_s=rules.slot_tolerance_s, slot_fraction=rules.period_tolerance,
        busy_s=busy), bursts, busy)
    return _assemble(times, strong, bursts + chirps, counted + ["period"] * len(chirps))


def _within(t: np.ndarray, spans: list[tuple[float, float]], slack: float) -> np.ndarray:
    """Per time in `t`, whether it lies within `slack` of one of the `spans` (a, b): ``any(a
    - slack <= t <= b + slack for a, b in spans)``, for all times at once (the spans in
    order of a - slack, each time against the largest b + slack of those starting before
    it)."""
    if not spans:
        return np.zeros(t.size, dtype=bool)
    lo = np.array([a for a, _ in spans], dtype=float) - slack
    hi = np.array([b for _, b in spans], dtype=float) + slack
    order = np.argsort(lo, kind="stable")
    reach = np.maximum.accumulate(hi[order])
    j = np.searchsorted(lo[order], t, side="right")  # spans starting at or before t
    return (j > 0) & (reach[np.maximum(j - 1, 0)] >= t)


def _covered(bursts: list[list[tuple[float, int]]], counted: list[str], times: np.ndarray,
             weak: np.ndarray, scores: np.ndarray, rules: PeriodRules, *,
             memo: dict | None = None) -> list[tuple[float, float]]:
    """The spans the threshold-seeded `bursts` count, where no periodicity burst is looked
    for: each burst's span without the holes the clean-up (`_tidy`) cuts inside it. A run of
    events can span a whole motion while its period steps at a friction patch's edge; the
    patch's stretch that `_split_off_period` cuts out is left to the periodicity. What the
    clean-up trims off a burst's ends stays covered (background beyond a train's edge);
    a piece whose slips lie far apart (`_sparse_pieces`) covers nothing. `memo`: `_tidy`'s."""
    out: list[tuple[float, float]] = []
    for members, kind in zip(bursts, counted, strict=True):
        pieces = _tidy([members], [kind], times, weak, scores, rules, split=True,
                       memo=memo)[0]
        if len(pieces) < 2:
            out.append((members[0][0], members[-1][0]))
            continue
        inner = [t for q in pieces for t in (q[0][0], q[-1][0])][1:-1]
        ends = [members[0][0], *inner, members[-1][0]]
        spans = zip(ends[::2], ends[1::2], strict=True)
        out += [span for span, sparse in zip(spans, _sparse_pieces(pieces), strict=True)
                if not sparse]
    return out


def _tidy(bursts: list[list[tuple[float, int]]], counted: list[str], times: np.ndarray,
          weak: np.ndarray, scores: np.ndarray, rules: PeriodRules, *, split: bool,
          memo: dict | None = None, slips: list[_Slips | None] | None = None,
          ) -> tuple[list[list[tuple[float, int]]], list[str]]:
    """Each burst without its off-grid slips (`_on_grid`), cut where it loses its period
    (`_split_off_period`, with `split`; not a regular run of events, a train as it stands),
    its ends trimmed (`_trim`); pieces of fewer than ``min_burst_events`` dropped. `memo`:
    each burst's pieces by its slips, kind and whether it is cut, kept and looked up there
    (a burst is tidied on its own; `_covered` tidies most bursts as `track_bursts` does
    next, and a regular run that comes out as it went in is tidied again as it was).
    `slips`: per burst, its slips' times and candidates where known (else None)."""
    out: list[list[tuple[float, int]]] = []
    kinds: list[str] = []
    weak_s = times[weak]
    for members, kind, given in zip(bursts, counted, slips or [None] * len(bursts),
                                    strict=True):
        cut = split and kind != "events"  # (a regular run of events is never cut)
        # (the slips' bytes: a tuple of them would keep every slip of every burst alive,
        # +45 MB on a 2 h session)
        arrays = given
        if arrays is None and memo is not None:
            arrays = (slip_times(members), slip_candidates(members))
        key = (arrays[0].tobytes(), arrays[1].tobytes(), kind, cut) if memo is not None else None
        kept = memo.get(key) if memo is not None else None
        if kept is None:
            kept = _tidy_one(members, times, weak, weak_s, scores, rules, split=cut,
                             memo=memo, slips=arrays)
            if memo is not None:
                memo[key] = kept
        out += [list(q) for q in kept]
        kinds += [kind] * len(kept)
    return out, kinds


def _tidy_one(members: list[tuple[float, int]], times: np.ndarray, weak: np.ndarray,
              weak_s: np.ndarray, scores: np.ndarray, rules: PeriodRules, *, split: bool,
              memo: dict | None = None, slips: _Slips | None = None,
              ) -> list[list[tuple[float, int]]]:
    """The pieces `_tidy` keeps of one burst (`split`: cut where it loses its period;
    `memo`: `_tidy`'s; `slips`: the times and candidates of `members`, where known).

    Each step takes the slip arrays of its input from the step before where that step
    returned what it was given (the usual case: a train is left as it is), instead of
    reading them from the list again (445-slip bursts, ~15 us a read)."""
    members, period, slips = _on_grid_slips(members, rules, memo=memo, slips=slips)
    kept = _off_grid_runs(members, times, weak, scores, rules, period=period, slips=slips)
    if kept is not members:  # (slips re-filled: their arrays and periods read anew)
        members, slips, period = kept, None, None
    kept = _shifted_runs(members, times, weak, scores, rules, period=period, slips=slips,
                         memo=memo)
    if kept is not members:
        members, slips = kept, None
    pieces = _split_off_period(members, rules, slips=slips) if split else [members]
    whole = slips if len(pieces) == 1 and len(pieces[0]) == len(members) else None
    out: list[list[tuple[float, int]]] = []
    for piece in pieces:
        for q in _refit_inferred(piece, times, weak, weak_s, scores, rules, slips=whole):
            known = whole if q is piece else None
            ends = _off_grid_ends(q, weak_s, rules, slips=known)
            trimmed = _trim(ends, scores, rules, slips=known if ends is q else None,
                            groups=not split)
            if len(trimmed) >= rules.min_events:
                out.append(trimmed)
    return out


def _refit_inferred(members: list[tuple[float, int]], times: np.ndarray, weak: np.ndarray,
                    weak_s: np.ndarray, scores: np.ndarray, rules: PeriodRules, *,
                    slips: _Slips | None = None) -> list[list[tuple[float, int]]]:
    """`members` (sorted) with each run of inferred slips checked against one phase fitted
    over the found slips around it (`_fitted_grid` of up to `WINDOW_GAPS` found slips on
    either side): the run's found ends must be a whole number k of that period apart
    (within `OFF_GRID`), and the run then holds k - 1 slips (re-filled where it held
    another number: a local period of half the train's had put a slip half-way in each
    gap); where they are no whole number apart the burst is cut there (the slips were
    inferred on a period the found ones do not share). `slips`: as `_tidy_one`'s."""
    t, c = slips or (None, slip_candidates(members))
    f = np.flatnonzero(c >= 0)
    runs = np.flatnonzero(np.diff(f) > 1)  # found slips f[q], f[q + 1] with inferred between
    if runs.size == 0:
        return [members]
    tf = (slip_times(members) if t is None else t)[f]
    # the harmonic periods of every run's window of found gaps at once (as `local_periods`)
    pad = np.full(WINDOW_GAPS, np.nan)
    windows = np.lib.stride_tricks.sliding_window_view(
        np.concatenate((pad, np.diff(tf), pad)), 2 * WINDOW_GAPS + 1)[runs]
    size = np.minimum(runs, WINDOW_GAPS) + np.minimum(f.size - 2 - runs, WINDOW_GAPS) + 1
    guess = _harmonic_periods(windows, size, tolerance=rules.period_tolerance,
                              max_multiple=rules.max_missed + 1,
                              min_fraction=rules.min_periodic_fraction,
                              min_period_s=rules.min_period_s)
    pieces: list[list[tuple[float, int]]] = []
    piece = list(members[:f[0]])
    start = 0
    for q, p0 in zip(runs.tolist(), guess.tolist(), strict=True):
        p = _octave_above(tf[max(0, q - WINDOW_GAPS):q + WINDOW_GAPS + 2], weak_s, rules,
                          period=p0)
        r = (tf[q + 1] - tf[q]) / p if np.isfinite(p) else np.nan
        k = int(np.rint(r)) if np.isfinite(r) else 0
        piece += members[f[start]:f[q] + 1]
        if 1 <= k <= rules.max_missed + 1 and abs(r - k) <= OFF_GRID:
            if k != f[q + 1] - f[q]:
                piece += _fill(tf[q], tf[q + 1], k, times, weak, scores, rules)
            else:
                piece += members[f[q] + 1:f[q + 1]]
        else:
            pieces.append(piece)
            piece = []
        start = q + 1
    piece += members[f[start]:]
    pieces.append(piece)
    return pieces


def _split_off_period(members: list[tuple[float, int]], rules: PeriodRules, *,
                      slips: _Slips | None = None) -> list[list[tuple[float, int]]]:
    """A burst counted by its period, cut at the gaps that are no whole number of its local
    period (the median of the gaps within +- `WINDOW_GAPS`: filled in, a train's gaps are
    mostly one period), within `OFF_GRID`: background events around a train that a period
    of their own had tied to it. `slips`: as `_tidy_one`'s."""
    if len(members) < 4:
        return [members]
    t = slip_times(members) if slips is None else slips[0]
    gaps = np.diff(t)
    pad = np.full(WINDOW_GAPS, np.nan)
    windows = np.lib.stride_tricks.sliding_window_view(np.concatenate((pad, gaps, pad)),
                                                       2 * WINDOW_GAPS + 1)
    ratio = gaps / nanmedian_rows(windows)
    k = np.rint(ratio)
    ok = (k >= 1) & (k <= rules.max_missed + 1) & (np.abs(ratio - k) <= OFF_GRID)
    cut = np.concatenate(([0], np.flatnonzero(~ok) + 1, [len(members)]))
    return [members[a:b] for a, b in itertools.pairwise(cut) if b > a]


def _trim(members: list[tuple[float, int]], scores: np.ndarray, rules: PeriodRules, *,
          slips: _Slips | None = None, groups: bool = False) -> list[tuple[float, int]]:
    """`members` (sorted) from its first to its last *solid* slip (found, scoring at least
    `_edge_floor` of the burst's found slips), without the solid slips at either end that
    reach the rest of the train only across more than ``max_edge_missed_slips`` missed
    slots in a row, an inferred slip among them (a found slip below the floor is a missed
    slot there); with `groups` (the last clean-up, once pieces are merged and joined), also
    a group of fewer than ``min_burst_events`` solid slips across a run of missed slots
    that the burst's own share of missed slots leaves less often than `END_GROUP_CHANCE`
    (two of the recording's events after a train across five inferred slips: abvag11 at
    3.5 mm/s, 3 dB, ``--seed 2``; in the first clean-up a piece's ends are the train's own,
    and a sparse train holds such groups between its misses). The rules of following a
    train beyond its edges: a train does not end in much weaker slips, and an event several
    empty slots before a train is background that happens to sit on its grid; background
    events before a strong train, chained to it by gaps of at most ``max_event_gap_ms`` and
    gated peaks or inferred slips between, are both. `slips`: as `_tidy_one`'s."""
    c = slip_candidates(members) if slips is None else slips[1]
    found = c >= 0
    if not found.any():
        return []
    floor = _edge_floor(scores, c[found])
    solid = np.flatnonzero(found & (scores[np.maximum(c, 0)] >= floor)).tolist()
    if not solid:
        return []

    def missed(a: int, b: int) -> int:  # missed slots between solid slips a < b
        return 0 if found[a + 1:b].all() else b - a - 1

    # a train found in this share of its slots misses m in a row with chance (1 - share)^m
    miss = 1.0 - np.count_nonzero(found) / found.size

    def train_from(order: list[int], between: Callable[[int, int], int]) -> int:
        # where the train begins in `order` (solid slips from an end inward): past every
        # lone slip across more than max_edge_missed_slips missed slots; with `groups`, also
        # past a group of fewer than min_burst_events (too few to be a train of their own)
        # across missed slots that the burst's own misses leave in a row less often than
        # `END_GROUP_CHANCE` (a sparse train holds such groups between its misses)
        start = 0
        for j in range(len(order) - 1):
            g = j + 1 - start
            if g >= (rules.min_events if groups else 2):
                break
            m = between(order[j], order[j + 1])
            if m > rules.max_edge_missed and (g == 1 or miss**m < END_GROUP_CHANCE):
                start = j + 1
        return start

    lo = train_from(solid, missed)
    hi = len(solid) - 1 - train_from(solid[::-1], lambda b, a: missed(a, b))
    return members[solid[lo]:solid[hi] + 1] if lo < hi else []


def _edge_floor(scores: np.ndarray, found: list[int] | np.ndarray) -> float:
    """The least score of a slip followed beyond a train's edge (`EDGE_SCORE_FRACTION` of
    the median score of the train's `found` slips next to it)."""
    return EDGE_SCORE_FRACTION * median(scores[found]) if len(found) else -np.inf


def _on_grid(members: list[tuple[float, int]], rules: PeriodRules, *,
             memo: dict | None = None) -> tuple[list[tuple[float, int]], np.ndarray | None]:
    """`members` (sorted) without the found slips off the train's grid (`OFF_GRID`): an
    inner slip whose gaps to its neighbours are both no whole number of local periods
    while together they are one period (a click or a background peak inside the train);
    and the local periods of their gaps (`local_periods`; None where not computed). `memo`:
    `_local_periods`'."""
    members, period, _ = _on_grid_slips(members, rules, memo=memo)
    return members, period


def _on_grid_slips(members: list[tuple[float, int]], rules: PeriodRules, *,
                   memo: dict | None = None, slips: _Slips | None = None,
                   ) -> tuple[list[tuple[float, int]], np.ndarray | None, _Slips]:
    """`_on_grid`, and the times and candidates of the slips it returns; `slips`: those of
    `members`, where known (then, where they are in order as `sorted` puts them, the list
    is not sorted nor read again)."""
    t, c = slips or (None, None)
    if t is None or not _in_order(t, c):
        members = sorted(members)
        t, c = slip_times(members), slip_candidates(members)
    else:
        members = list(members)  # (a new list, as `sorted` gives)
    for _ in range(3):  # a removal can put a neighbour back on the grid; rarely more
        if len(members) < 3:
            return members, None, (t, c)
        gaps = np.diff(t)
        period = _local_periods(gaps, rules, memo)
        p = np.sqrt(period[:-1] * period[1:])  # at each inner member
        with np.errstate(invalid="ignore"):
            a, b = gaps[:-1] / p, gaps[1:] / p
        off = lambda r: np.abs(r - np.rint(r)) > OFF_GRID  # noqa: E731
        # in one period's gap (a motion's speed ramps stretch the gaps of its first and last
        # slips to 1.5-2.5 local periods: no slip there is taken for a click)
        whole = np.abs(a + b - 1) <= rules.period_tolerance
        found = c[1:-1] >= 0
        drop = np.flatnonzero(found & off(a) & off(b) & whole & np.isfinite(p)) + 1
        if drop.size == 0:
            return members, period, (t, c)
        drop = drop[np.concatenate(([True], np.diff(drop) > 1))]  # not two neighbours at once
        gone = set(drop.tolist())
        members = [m for n, m in enumerate(members) if n not in gone]
        keep = np.ones(t.size, dtype=bool)
        keep[drop] = False
        t, c = t[keep], c[keep]
    return members, None, (t, c)


def _in_order(t: np.ndarray, c: np.ndarray) -> bool:
    """Whether slips of times `t` and candidates `c` are in the order `sorted` gives their
    (time, candidate) pairs (by time, then candidate; a NaN time: no)."""
    dt = t[1:] - t[:-1]
    if (dt > 0).all():  # (the usual case: no two slips at one time)
        return True
    return bool(np.all((dt > 0) | ((dt == 0) & (c[1:] >= c[:-1]))))


def _off_grid_runs(members: list[tuple[float, int]], times: np.ndarray, weak: np.ndarray,
                   scores: np.ndarray, rules: PeriodRules, *, period: np.ndarray | None = None,
                   slips: _Slips | None = None) -> list[tuple[float, int]]:
    """`members` (sorted) with the slips that break an otherwise whole stretch of the grid
    re-filled: a stretch of two or three gaps whose first and last are no whole number of
    local periods (off by more than `OFF_GRID`), between gaps that are (within
    ``period_tolerance``), and whose sum is k whole periods (within `OFF_GRID`: the local
    period's error adds up over k). The train's grid holds on either side and across the
    stretch, so the one or two slips inside it are off the grid (a background transient
    and its echo between two slips of a train: novag44 and novag30 of the real-background
    benchmark, 11-14 noise sds, 5-6 ms from the slips), and the stretch holds k - 1 slips
    (`_fill`). `_on_grid` takes one such slip within one period's gap; this one also two,
    and those across missed slips, where the missed slots that the slips taken out do not
    mask hold weaker peaks as a burst's must (``min_found_fraction``). Only inside the
    train (whole gaps on both sides): at a motion's speed ramps, its ends, the gaps
    stretch to 1.5-2.5 local periods one after another, and a longer run of off gaps is a
    change of period, not a click. `period`: the local periods of the gaps where known
    (`_on_grid`'s); `slips`: as `_tidy_one`'s."""
    if len(members) < 5:
        return members
    t = slip_times(members) if slips is None else slips[0]
    gaps = np.diff(t)
    if period is None:
        period = local_periods(gaps, rules)
    with np.errstate(invalid="ignore"):
        r = np.nan_to_num(gaps / period, nan=-1.0)
    k = np.rint(r)
    whole = (k >= 1) & (np.abs(r - k) <= rules.period_tolerance)
    # (off the stretch's own period below where it spans n >= 2: the local one is within
    # a quarter period over n of it, so a gap less than half as far off is not off)
    near_off = (r > 0) & ((k < 1) | (np.abs(r - k) > OFF_GRID / 2))
    local_off = (r > 0) & _off(r)
    if np.count_nonzero(near_off[1:-1]) < 2:  # the commonest case: no stretch to look at
        return members
    cum = np.concatenate(([0.0], np.cumsum(gaps)))
    c_all = slip_candidates(members) if slips is None else slips[1]
    found_cum = np.concatenate(([0], np.cumsum(c_all >= 0)))
    spans: list[tuple[int, int, int]] = []  # (first gap, last gap + 1, whole periods)
    for size in (2, 3):  # every stretch of that many gaps at once
        a = np.arange(1, gaps.size - size)
        b = a + size
        p = np.sqrt(period[a - 1] * period[b])
        ratio = (cum[b] - cum[a]) / p
        n = np.rint(np.nan_to_num(ratio, nan=0.0))
        # the first and the last gap off the grid across the stretch: of its own period
        # where it spans two or more (the local one is a median of gaps, in whole samples
        # at 2 kHz: 0.5 ms is 6 % of 8 ms); across one period that is the stretch itself,
        # up to a quarter period off the train's, and the local period decides
        q = (cum[b] - cum[a]) / np.maximum(n, 1)
        # every slip inside found (inferred ones are `_refit_inferred`'s to check)
        inner = found_cum[b] - found_cum[a + 1] == size - 1
        with np.errstate(invalid="ignore"):  # (tied slips: a stretch of 0 s, no periods)
            off = np.where(n >= 2, _off(gaps[a] / q) & _off(gaps[b - 1] / q),
                           local_off[a] & local_off[b - 1])
        ok = (inner & off & whole[a - 1] & whole[b] & (n >= 1) & (n <= rules.max_missed + 1)
              & (np.abs(ratio - n) <= OFF_GRID))
        spans += zip(a[ok].tolist(), b[ok].tolist(), n[ok].astype(int).tolist(), strict=True)
    if not spans:
        return members
    out: list[tuple[float, int]] = []
    last = 0
    typical = median(scores[c_all[c_all >= 0]])
    for a, b, n in sorted(spans):
        if a < last:
            continue  # overlaps the stretch before
        fill = _fill(t[a], t[b], n, times, weak, scores, rules)
        if not _grid_shown(fill, t[a + 1:b], c_all[a + 1:b], typical, scores, rules):
            continue  # random events across a gap that happens to be whole
        out += members[last:a + 1] + fill
        last = b
    return out + members[last:]


def _shifted_runs(members: list[tuple[float, int]], times: np.ndarray, weak: np.ndarray,
                  scores: np.ndarray, rules: PeriodRules, *, period: np.ndarray | None = None,
                  slips: _Slips | None = None, memo: dict | None = None,
                  ) -> list[tuple[float, int]]:
    """`members` (sorted) with each run of slips shifted off the train's grid re-filled on
    the grid: a gap longer (shorter) than a whole number of local periods by more than
    ``slot_tolerance_ms`` (at most `OFF_GRID` periods), then whole gaps (within
    ``period_tolerance``), then a gap as much shorter (longer), the three together whole
    within ``period_tolerance``, with whole gaps on either side. The slips between are
    in phase with one another but not with the train around them, which holds across
    them: background events that chaining took for the train's slips, one period apart
    while the train's own, missed or left out, lie in the grid's slots (abvag24 at 2.5
    mm/s, 3 dB, of the real-background benchmark: three events 2.0-2.7 ms late, a strong
    one on the grid between them left out). A train's phase moves slip by slip with its
    speed and by the jitter of its onsets, not by a jump and back; a missed slip is only
    ever looked for within ``slot_tolerance_ms`` of its slot (`_fill`), so a run farther
    off is not the train. The run is re-filled (`_fill`) where the grid's slots that the
    slips taken out do not mask (`_shadow`) hold weaker peaks, as a burst's missed slots
    must (``min_found_fraction``). `period`, `slips`: as `_off_grid_runs`'; `memo`:
    `_local_periods`'."""
    if len(members) < 6:
        return members
    t, c = slips or (slip_times(members), slip_candidates(members))
    gaps = np.diff(t)
    if period is None:
        period = _local_periods(gaps, rules, memo)
    with np.errstate(invalid="ignore"):
        k = np.rint(gaps / period)
        off = gaps - k * period  # (s; NaN where no local period)
        shift = ((k >= 1) & (np.abs(off) > rules.slot_tolerance_s)
                 & (np.abs(off) <= OFF_GRID * period))
    first = np.flatnonzero(shift[1:-1]) + 1
    if first.size < 2 or not np.any(c >= 0):  # the commonest case: no run to look at
        return members
    dev = np.nan_to_num(off / period, nan=0.0)  # (periods)
    whole = (k >= 1) & (np.abs(dev) <= rules.period_tolerance)
    out: list[tuple[float, int]] = []
    last = 0
    typical = median(scores[c[c >= 0]])
    for a in first.tolist():
        if a < last:
            continue  # inside the run before
        b = a + 1  # the gap that brings the run back to the grid
        while b < gaps.size - 1 and b - a <= WINDOW_GAPS and whole[b]:
            b += 1
        if not (b < gaps.size - 1 and b - a <= WINDOW_GAPS and shift[b] and whole[a - 1]
                and whole[b + 1] and dev[a] * dev[b] < 0):
            continue
        span = t[b + 1] - t[a]
        p = math.sqrt(period[a - 1] * period[b + 1])
        n = round(span / p)
        if (not 2 <= n <= (b - a + 1) * (rules.max_missed + 1)
                or abs(span / p - n) > rules.period_tolerance):
            continue
        fill = _fill(t[a], t[b + 1], n, times, weak, scores, rules)
        if not _grid_shown(fill, t[a + 1:b + 1], c[a + 1:b + 1], typical, scores, rules):
            continue
        out += members[last:a + 1] + fill
        last = b + 1
    return out + members[last:] if last else members


def _grid_shown(fill: list[tuple[float, int]], gone_t: np.ndarray, gone_c: np.ndarray,
                typical: float, scores: np.ndarray, rules: PeriodRules) -> bool:
    """Whether the grid's slots of `fill` (`_fill`'s slips put in place of the slips at
    times `gone_t`, candidates `gone_c`, -1 for an inferred one) show the grid, as any
    burst's missed slips must: weaker peaks in ``min_found_fraction`` of them, counting
    only the slots outside the shadow (`_shadow`) of the found slips taken out (the
    train's `typical` score)."""
    ft, fc = slip_times(fill), slip_candidates(fill)
    reach = _shadow(scores[np.maximum(gone_c, 0)], typical, rules)
    reach[gone_c < 0] = 0.0  # (an inferred slip hides nothing)
    seen = (np.abs(ft[:, None] - gone_t[None, :]) > reach[None, :]).all(axis=1)
    return bool(np.sum(fc[seen] >= 0) >= rules.min_found_fraction * np.sum(seen))


def _off(r: np.ndarray) -> np.ndarray:
    """Whether gaps of `r` periods are off the grid: under one, or more than `OFF_GRID`
    from a whole number."""
    k = np.rint(r)
    return (k < 1) | (np.abs(r - k) > OFF_GRID)


def _shadow(score: np.ndarray, typical: float, rules: PeriodRules) -> np.ndarray:
    """How far (s) from peaks of `score` a slip scoring `typical` is no candidate.

    A candidate is the largest peak within ``min_separation_ms`` (`min_period_s`), and no
    bump on the decaying flank of a larger peak beyond that (`_engine._window_peaks`): the
    flank of a transient falls as exp(-|dt| / `decay_s`) on either side of its peak (the
    correlation of the template with itself), so a slip of the train's `typical` score
    does not show within ``decay_s ln(score / typical)`` beyond that separation. A slot in
    that shadow says nothing of whether the train goes on there."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.log(np.asarray(score, dtype=float) / typical)
    return rules.min_period_s + rules.decay_s * np.maximum(np.nan_to_num(ratio, nan=0.0), 0.0)


#: A gap of a train at a motion's speed ramps stretches to at most this many local periods
#: (its first and last slips; `_on_grid`): an empty gap longer than that which is no whole
#: number of periods is no stretch of missed slips of the train.
RAMP_GAPS = 2.5


def _off_grid_ends(members: list[tuple[float, int]], weak_s: np.ndarray, rules: PeriodRules,
                   *, slips: _Slips | None = None) -> list[tuple[float, int]]:
    """`members` (sorted) without a short end group (two to `WINDOW_GAPS` slips, no more
    than `RAMP_GAPS` periods apart) that reaches the train only across an empty gap of more
    than `RAMP_GAPS` periods that is no whole number of them (by more than `OFF_GRID`), the
    period and the grid's time at the gap fitted over the train's found slips next to it
    (`_fitted_grid`, as `_join`), where the train's gap next to it is whole (`_steady`).

    A train's phase does not jump while it slides (`_off_phase`, for a piece beside a train),
    so slips that many periods off its grid with none between are not its slips; the
    clean-up only cut such gaps inside a burst of four or more slips
    (`_split_off_period`), and a piece of three taken from the periodicity of a frame
    that the train's start reaches into merges with the train at their shared first slip
    (novag17 and novag11 at 2.5 mm/s of the real-background benchmark, ``--seed 1`` and
    ``2``: two of the recording's peaks 4.55 and 4.6 periods before the train's first).
    A lone slip beyond such a gap may be a motion's last, the knee slowing to a stop (3.8
    periods after the train in `eval_detect.py`'s 6 dB session at age 22): it is left to
    `_trim`. `slips`: as `_tidy_one`'s."""
    n = len(members)
    if n < 2 * WINDOW_GAPS + 2:
        return members
    t, c = slips or (slip_times(members), slip_candidates(members))
    gaps = np.diff(t)
    p_est = median(gaps)
    lo, hi = 0, n
    head = np.flatnonzero(gaps[:WINDOW_GAPS] > RAMP_GAPS * p_est)
    if head.size and head[-1] >= 1 and gaps[head[-1] - 1] <= RAMP_GAPS * p_est:
        i = int(head[-1])
        train = t[i + 1:][c[i + 1:] >= 0][:WINDOW_GAPS + 1]
        p, first, _, _ = _fitted_grid(train, weak_s, rules)
        r = (first - t[i]) / p if np.isfinite(p) else np.nan
        if r > RAMP_GAPS and abs(r - np.rint(r)) > OFF_GRID and _steady(gaps[i + 1], p, rules):
            lo = i + 1
    tail = np.flatnonzero(gaps[-WINDOW_GAPS:] > RAMP_GAPS * p_est)
    i = n - 1 - WINDOW_GAPS + int(tail[0]) if tail.size else n  # (n - 1 > WINDOW_GAPS gaps)
    if i <= n - 3 and gaps[i + 1] <= RAMP_GAPS * p_est:
        train = t[:i + 1][c[:i + 1] >= 0][-WINDOW_GAPS - 1:]
        p, _, last, _ = _fitted_grid(train, weak_s, rules)
        r = (t[i + 1] - last) / p if np.isfinite(p) else np.nan
        if r > RAMP_GAPS and abs(r - np.rint(r)) > OFF_GRID and _steady(gaps[i - 1], p, rules):
            hi = i + 1
    return members[lo:hi] if (lo, hi) != (0, n) else members


def _steady(gap: float, period: float, rules: PeriodRules) -> bool:
    """Whether a train's `gap` next to an empty one is one fitted `period` (within
    ``period_tolerance``): the train slides at a steady speed there. At a motion's start
    and end the period changes from slip to slip (`detectors._chirp`), and a grid fitted
    over those slips says nothing of the phase beyond them (the first and the last slips of
    motions of the sample recordings `young_crepitus` and `mixed`: 47.6 ms before a gap of
    30.4 ms; 50 ms after gaps of 22 and 28.5 ms, two of the fitted period)."""
    return abs(gap / period - 1) <= rules.period_tolerance


def _whole_periods(gap: float, p0: float, p1: float, rules: PeriodRules, *,
                   w0: float = 1.0, w1: float = 1.0) -> int:
    """k when `gap` is k = 1 .. ``max_missed_slips`` + 1 periods of a train whose period
    goes from `p0` to `p1` (within twice ``period_tolerance`` of each other), else 0.

    The phase may be off by twice ``period_tolerance`` (the timing of two weak end slips)
    plus what the change of period across the gap explains, never by more than
    `OFF_GRID`: two trains half a period out of phase are not one (joined, the slips
    between them would be inferred half-way between the true ones). The gap is measured
    in the mean of `p0` and `p1` weighted by `w0` and `w1`, the precision of each
    (`_period_weight`; equal by default).
    """
    if not (gap > 0 and p0 > 0 and p1 > 0) or abs(p0 / p1 - 1) > 2 * rules.period_tolerance:
        return 0
    if not w0 + w1 > 0:
        w0 = w1 = 1.0
    ratio = gap * (w0 + w1) / (w0 * p0 + w1 * p1)
    k = round(ratio)
    slack = min(OFF_GRID, 2 * rules.period_tolerance + k * abs(p0 - p1) / (p0 + p1))
    return k if 1 <= k <= rules.max_missed + 1 and abs(ratio - k) <= slack else 0


def _period_weight(t: list[float] | np.ndarray, period: float) -> float:
    """The precision of the least-squares period of found slips at times `t` (sorted),
    numbered on `period` as `_fitted_grid` numbers them: sum (n - mean n)^2, the inverse of
    the slope's variance per unit of onset jitter (0 where no period).

    A piece of three slips fits its period from two gaps, a train's end from eight: with
    the same onset jitter its period is 30 times less certain (sum 2 against 60), and a
    join that measures the gap between them in their plain mean period takes half of that
    error (novag43 at 1.5 mm/s, 3 dB, ``--seed 1`` of the real-background benchmark: a head
    piece of the recording's events at 18-21.5 ms gaps before a 17.4 ms train, its gap
    6.4 train periods, 6.0 of the mean: five slips inferred between)."""
    ts = np.asarray(t, dtype=float)
    if ts.size < 2 or not np.isfinite(period) or period <= 0:
        return 0.0
    n = _listed_slots(np.diff(ts).tolist(), period)
    if n is None:  # (a gap not finite)
        n = _slot_numbers(np.diff(ts) / period)
        return float(np.sum((n - n.mean()) ** 2))
    # (integers: their mean exact, as numpy's; the sum of squares numpy's own)
    return float(np.sum((np.array(n, dtype=float) - sum(n) / len(n)) ** 2))


def _fitted_grid(t: np.ndarray, weak_s: np.ndarray, rules: PeriodRules, *,
                 period: float | None = None) -> tuple[float, float, float, float]:
    """(period, first, last, half) of the found slips at times `t` (sorted) of a stretch of
    a train: the period and the grid's times at the first and the last of them, s, and the
    share of the grid's half-way slots that hold a gated candidate (NaN where their gaps
    show no period).

    Where slips are missed the gaps are 1, 2, 3 .. periods, so their median is no period
    (three of five gaps of two periods: two periods). The period P that explains most of
    them (`harmonic_period`) numbers the slips (n = the running sum of round(gap / P)),
    and the period and phase are the least-squares line of time over that number: one
    phase for the whole stretch, not re-phased at each slip (at 2 kHz, 5 mm/s, a slip's
    onset jitters by up to 0.2 periods). A gap that is no whole number of P (by more than
    `OFF_GRID`, of P and then of the period so fitted) is not numbered across: the
    stretches on either side keep their own phases and share the period
    (`_piecewise_grid`). Where every other slip is missed, P is twice the
    period (the gaps are even multiples of it): when the half-way slots of that grid hold
    gated candidates (times `weak_s`, sorted) as often as a burst's missed slots must
    (``min_found_fraction``), the period is P / 2, as a pitch tracker checks an octave
    below. `period`: that P where already known (`harmonic_period` of these gaps).
    """
    ts = np.asarray(t, dtype=float)
    gaps = np.diff(ts)
    p = period if period is not None else harmonic_period(
        gaps, tolerance=rules.period_tolerance, max_multiple=rules.max_missed + 1,
        min_fraction=rules.min_periodic_fraction, min_period_s=rules.min_period_s)
    fit = (p, ts[0], ts[-1], np.nan) if ts.size else (p, np.nan, np.nan, np.nan)
    listed = gaps.tolist()
    for _ in range(2):  # the period, then at most one octave below
        if not np.isfinite(p):
            return np.nan, np.nan, np.nan, np.nan
        whole = _listed_slots(listed, p, whole=True)
        if whole is not None:  # the usual case: one stretch, every gap whole (in floats)
            if whole[-1] < 2:
                return fit
            slope, phase, end, half = _line_grid(ts, np.array(whole, dtype=float))
        else:
            q = p
            for _ in range(2):  # numbered on p, then on the period of the stretches if split
                r = gaps / q
                n = _slot_numbers(r)
                # a gap that is no whole number of periods (by more than `OFF_GRID`) leaves
                # the phase across it open: the stretches on either side share the period
                seg = np.concatenate(([0], np.cumsum((np.rint(r) < 1)
                                                     | (np.abs(r - np.rint(r)) > OFF_GRID))))
                if seg[-1] == 0 or n[-1] < 2:
                    break
                phase, end, q, half = _piecewise_grid(ts, n, seg)
                if not np.isfinite(q):
                    return fit
            if n[-1] < 2:
                return fit
            if seg[-1] == 0:
                slope, phase, end, half = _line_grid(ts, n)
            else:
                slope = q
        w = min(rules.slot_tolerance_s, rules.period_tolerance * slope / 2)
        share = float(np.count_nonzero(_held(weak_s, half, w)) / half.size) if half.size else 0.0
        fit = (float(slope), float(phase), float(end), share)
        if share < rules.min_found_fraction or slope / 2 < rules.min_period_s:
            return fit
        p = slope / 2
    return float(p), fit[1], fit[2], np.nan


def _listed_slots(gaps: list[float], period: float, *, whole: bool = False
                  ) -> list[int] | None:
    """`_slot_numbers` of `gaps` (s) in `period`s, as ints; None where a ratio is not
    finite. `whole`: only where every gap is a whole number of them (rounded at least 1,
    within `OFF_GRID`: no stretch of `_fitted_grid` ends there), else None. In floats, as
    numpy rounds (half to even) and subtracts."""
    out = [0]
    n = 0
    try:
        for g in gaps:
            r = g / period
            k = round(r)
            if whole and (k < 1 or abs(r - k) > OFF_GRID):
                return None
            n += max(k, 1)
            out.append(n)
    except (ArithmeticError, ValueError):  # a zero period, a NaN or infinite ratio
        return None
    return out


def _line_grid(ts: np.ndarray, n: np.ndarray) -> tuple[float, float, float, np.ndarray]:
    """(period, phase, end, half-way slots) of the least-squares line of the found slips'
    times `ts` over their slot numbers `n` (floats of whole numbers, ``n[-1]`` >= 2): one
    phase for the whole stretch. The means as numpy's (`np.add.reduce` over the size)."""
    n_mean = np.add.reduce(n) / n.size
    t_mean = np.add.reduce(ts) / ts.size
    dn = n - n_mean
    slope = float(dn @ (ts - t_mean) / (dn @ dn))
    phase = float(t_mean - slope * n_mean)
    return slope, phase, phase + slope * n[-1], phase + (np.arange(n[-1]) + 0.5) * slope


def _slot_numbers(ratios: np.ndarray) -> np.ndarray:
    """The slot number of each found slip from its gaps in periods (`ratios`): the first at
    0, then the running sum of the rounded gaps (at least one slot each)."""
    return np.concatenate(([0.0], np.cumsum(np.maximum(np.rint(ratios), 1.0))))


def _held(weak_s: np.ndarray, slots: np.ndarray, w: float) -> np.ndarray:
    """Per slot time of `slots`, whether a gated candidate (times `weak_s`, sorted) lies
    within `w` of it."""
    if weak_s.size == 0:
        return np.zeros(np.shape(slots), dtype=bool)
    j = np.searchsorted(weak_s, slots - w)
    return (j < weak_s.size) & (weak_s[np.minimum(j, weak_s.size - 1)] <= slots + w)


def _piecewise_grid(t: np.ndarray, n: np.ndarray, seg: np.ndarray,
                    ) -> tuple[float, float, float, np.ndarray]:
    """(phase, end, period, half-way slots) of one period fitted over stretches of found
    slips (times `t`, numbers `n`, stretch `seg`, non-decreasing from 0) that each keep
    their own phase: the least-squares period of time over n within the stretches, the
    grid's time at the first and the last slip (of their own stretches), and the half-way
    slots inside the stretches. NaN for the period where no stretch holds two slips.

    A train whose slips are missed across a gap of 3.63 of its periods (novag49 at
    3.5 mm/s, 0 dB: found slips of a periodicity burst three periods apart, then eleven)
    numbered as if the gap were 4 bends the one line to 0.91 of the period, and a join
    across the gap then inferred slips on that wrong period (2 false events)."""
    cnt = np.bincount(seg).astype(float)
    n_bar = np.bincount(seg, n) / cnt
    t_bar = np.bincount(seg, t) / cnt
    dn = n - n_bar[seg]
    den = float(dn @ dn)
    if den == 0:
        return np.nan, np.nan, np.nan, np.empty(0)
    slope = float(dn @ (t - t_bar[seg]) / den)
    a = t_bar - slope * n_bar  # each stretch's phase
    m = np.arange(n[-1])
    i = np.searchsorted(n, m, side="right") - 1  # the found slip at or before slot m
    inside = seg[i] == seg[np.minimum(i + 1, n.size - 1)]
    half = a[seg[i[inside]]] + (m[inside] + 0.5) * slope
    return float(a[0]), float(a[seg[-1]] + slope * n[-1]), slope, half


def _octave_above(t: np.ndarray, weak_s: np.ndarray, rules: PeriodRules, *,
                  period: float | None = None) -> float:
    """The period of the found slips at times `t` (sorted) of a stretch of a train: that
    of `_fitted_grid`, or twice it where the grid's odd slots are the background's.

    One event of the recording half-way between two slips splits a one-period gap into two
    halves, and in a window of 2 `WINDOW_GAPS` + 1 gaps those two cost the train's period
    more than `OCTAVE_SLACK` of the explained gaps: `harmonic_period` then takes P / 2, and
    the fills put an inferred slip half-way in every gap (novag1 at 1.5 mm/s of the
    real-background benchmark, ``--seed 2``: 8 false events, 6 of them inferred). Numbered
    on the fitted period p (the first found slip at 0), a train of period p holds gated
    candidates (times `weak_s`, sorted) in its odd slots as often as in its even ones: which
    of its slips are missed does not depend on their parity. A train of period 2 p has its
    slips in the even slots only, and its odd slots (the half-way slots of the 2 p grid)
    hold what the background puts there. So the period is 2 p where the odd slots hold
    gated candidates less than ``min_found_fraction`` as often as the even ones (the share
    by which a burst's missed slots must show weaker peaks), the pitch tracker's check an
    octave above; only over at least 2 `WINDOW_GAPS` + 1 slots. Then the same a twelfth
    above: 3 p where the slots off every third hold gated candidates that much less often
    than those on it (background events a third and two thirds of a period after slips
    make p = P / 3 explain more gaps: novag35 at 1.5 mm/s, 0 dB, ``--seed 0``, five slips
    inferred in two periods, four of them false).
    """
    p, first, _, _ = _fitted_grid(t, weak_s, rules, period=period)
    ts = np.asarray(t, dtype=float)
    if not np.isfinite(p) or ts.size < 3 or not weak_s.size:
        return p
    n = _slot_numbers(np.diff(ts) / p)
    slots = first + np.arange(n[-1] + 1) * p
    if slots.size < 2 * WINDOW_GAPS + 1:
        return p
    held = _held(weak_s, slots, min(rules.slot_tolerance_s, rules.period_tolerance * p))
    for m in (2, 3):  # the octave above, then the twelfth
        on = np.arange(held.size) % m == 0
        if np.mean(held[~on]) < rules.min_found_fraction * np.mean(held[on]):
            return m * p
    return p


def _join(bursts: list[list[tuple[float, int]]], counted: list[str], times: np.ndarray,
          weak: np.ndarray, scores: np.ndarray, rules: PeriodRules,
          ) -> tuple[list[list[tuple[float, int]]], list[str]]:
    """Join consecutive bursts of one period at most ``max_missed_slips`` + 1 periods
    apart, the slips between them found or inferred (one train, cut where it was faint)."""
    if not bursts:
        return bursts, counted
    weak_s = times[weak]
    sparse = _sparse_beside(bursts, counted, weak_s, rules)
    bursts = [b for b, x in zip(bursts, sparse, strict=True) if not x]
    counted = [k for k, x in zip(counted, sparse, strict=True) if not x]
    if not bursts:
        return bursts, counted
    out, kinds = [sorted(bursts[0])], [counted[0]]
    for members, kind in zip(bursts[1:], counted[1:], strict=True):
        members = sorted(members)
        prev = out[-1]
        t0 = [m[0] for m in prev[-WINDOW_GAPS - 1:] if m[1] >= 0]
        t1 = [m[0] for m in members[:WINDOW_GAPS + 1] if m[1] >= 0]
        if (len(prev) > WINDOW_GAPS and len(members) > WINDOW_GAPS and members[0][0]
                - prev[-1][0] > _beyond_join(t0, t1, rules)):
            out.append(members)  # (as below: no grid to fit)
            kinds.append(kind)
            continue
        p0, _, end0, half0 = _fitted_grid(t0, weak_s, rules)
        p1, start1, _, half1 = _fitted_grid(t1, weak_s, rules)
        k = _whole_periods(members[0][0] - prev[-1][0], p0, p1, rules,
                           w0=_period_weight(t0, p0), w1=_period_weight(t1, p1))
        if k:
            bridge = _fill(prev[-1][0], members[0][0], k, times, weak, scores, rules)
            out[-1] = prev + bridge + members
            kinds[-1] = max(kinds[-1], kind, key=_RANK.get)
        elif len(prev) > 2 * WINDOW_GAPS + 1 and _off_phase(members, end0, p0, half0, rules):
            continue  # a fragment off the phase of the train before it
        elif len(members) > 2 * WINDOW_GAPS + 1 and _off_phase(prev, start1, p1, half1, rules,
                                                                after=False):
            out[-1], kinds[-1] = members, kind  # ... of the train after it
        else:
            out.append(members)
            kinds.append(kind)
    return out, kinds


def _beyond_join(t0: list[float], t1: list[float], rules: PeriodRules) -> float:
    """A gap (s) beyond which `_join` joins no trains whose found end slips are at times
    `t0` and `t1`, with no grid fitted: more than ``max_missed_slips`` + 1.5 of the longest
    gap between those slips (1 % over it, for rounding). The period `_fitted_grid` fits
    over slips is at most their longest gap (the harmonic period is a median of gaps over
    whole numbers; the least-squares slope over their slot numbers, a weighted mean of the
    slopes between pairs of slips, each at most the longest gap; the octave below half of
    it), and so is `_whole_periods`' weighted mean of two, so such a gap is more than
    ``max_missed_slips`` + 1.5 periods: no whole number it accepts. Between two trains
    longer than `WINDOW_GAPS` slips `_off_phase` looks at neither (the trains of a motion
    are seconds apart: most pairs)."""
    longest = max((b - a for t in (t0, t1) for a, b in itertools.pairwise(t)), default=0.0)
    return (rules.max_missed + 1.5) * 1.01 * longest


def _off_phase(fragment: list[tuple[float, int]], end: float, period: float, half: float,
               rules: PeriodRules, *, after: bool = True) -> bool:
    """Is `fragment` (sorted) a short piece (at most `WINDOW_GAPS` slips) of a train's
    period that lies within two periods `after` (or before) the end of a longer train of
    that `period` (its grid's time there, `end`: fitted over its end, so that an end slip
    off its phase does not set it), off its phase (no whole number of periods from it, by
    more than `OFF_GRID`)? A train's phase does not jump while it slides, so
    such a piece is background or weak peaks the period picked up between two trains
    (abvag19 at 5 mm/s, 6 dB: three slips half a period off, between trains of 229 and
    51 slips). Only where the train's half-way slots are quiet (`half`, the share of them
    holding a gated candidate, at most `QUIET_HALF_SLOTS`): a train seen at twice its
    period has its other slips there, and a piece of those is no background."""
    if len(fragment) > WINDOW_GAPS or not period > 0 or not half <= QUIET_HALF_SLOTS:
        return False
    gap = (fragment[0][0] - end) if after else (end - fragment[-1][0])
    ratio = gap / period
    if not 0 < ratio < 2 or abs(ratio - np.rint(ratio)) <= OFF_GRID:
        return False
    own = np.diff([m[0] for m in fragment]) / period
    return bool(np.all(np.abs(own - np.rint(own)) <= OFF_GRID) and np.all(np.rint(own) >= 1))


def _sparse_beside(bursts: list[list[tuple[float, int]]], counted: list[str],
                   weak_s: np.ndarray, rules: PeriodRules) -> list[bool]:
    """Per burst (in time order), whether it is a sparse short piece beside a train: at most
    `WINDOW_GAPS` slips, all found, not a regular run of events, within ``max_event_gap_ms``
    of a longer train (more than 2 `WINDOW_GAPS` + 1 slips), whose gaps, numbered on the
    period fitted over that train's found slips next to it (`_fitted_grid`), hold at least
    one missed slot per gap on average (`SPARSE_GAP`: at most one slip in two seen), and
    whose missed slots hold gated candidates (times `weak_s`, sorted) less often than a
    burst's missed slots must (``min_found_fraction``); a slot masked by a gated candidate
    within ``min_separation_ms`` but outside the slot (no weaker peak can show there) is
    not counted.

    A burst counted by its period holds a slip, found or inferred, in every slot of its
    grid: that is what its count means. A piece that the periodicity took from a frame the
    train's start reaches into, cut off at the empty gap before the train
    (`_split_off_period`), keeps whatever gaps the recording's peaks there have; judged on
    its own (`harmonic_period` takes the largest period that explains its gaps) it looks
    regular, but on the train's period, the only one it was found for, most of its slots
    are missed and show nothing (novag17 at 5 mm/s, 3 dB, ``--seed 2`` of the
    real-background benchmark: 12.5, 18 and 15 ms, 1.8-2.6 train periods, 80 ms before its
    first slip; abvag17 there: 19.5, 15, 14.5 and 20.5 ms, 129 ms before). A faint stretch
    of the train itself has gated candidates in its missed slots (its slips just below
    the threshold), and a piece of it with whole gaps is filled, not sparse."""
    out = [False] * len(bursts)
    big = [len(b) > 2 * WINDOW_GAPS + 1 for b in bursts]
    for n, (members, kind) in enumerate(zip(bursts, counted, strict=True)):
        if kind == "events" or len(members) > WINDOW_GAPS or len(members) < 2:
            continue  # (before reading the slips: most bursts are long trains)
        c = slip_candidates(members)
        if np.any(c < 0):
            continue
        t = slip_times(members)
        for m, after in ((n - 1, True), (n + 1, False)):
            if not (0 <= m < len(bursts) and big[m]):
                continue
            train = slip_times(bursts[m])[slip_candidates(bursts[m]) >= 0]
            train = train[-WINDOW_GAPS - 1:] if after else train[:WINDOW_GAPS + 1]
            if (t[0] - train[-1] if after else train[0] - t[-1]) > rules.max_gap_s:
                continue
            p, first, last, _ = _fitted_grid(train, weak_s, rules)
            if not np.isfinite(p):
                continue
            # the piece's phase on the train's grid (circular mean over its slips)
            phase = np.angle(np.mean(np.exp(2j * np.pi * (t - (last if after else first)) / p)))
            if abs(phase) / (2 * np.pi) <= OFF_GRID:
                continue
            gaps = np.diff(t)
            k = np.maximum(np.rint(gaps / p), 1).astype(int)
            if np.mean(k) < SPARSE_GAP:
                continue
            slots = np.concatenate([t[i] + gaps[i] * np.arange(1, k[i]) / k[i]
                                    for i in range(gaps.size)])
            w = min(rules.slot_tolerance_s, rules.period_tolerance * p)
            held = _held(weak_s, slots, w)
            seen = held | ~_held(weak_s, slots, rules.min_period_s)
            if np.sum(held) < rules.min_found_fraction * np.sum(seen):
                out[n] = True
                break
    return out


def _bursts_of_run(idx: np.ndarray, times: np.ndarray, weak: np.ndarray, scores: np.ndarray,
                   rules: PeriodRules, *, memo: dict | None = None,
                   ) -> list[tuple[list[tuple[float, int]], bool]]:
    """The bursts of one run of events: the whole run when it is regular, else its pieces
    between gaps that are no multiple of the local period. `memo`: `_local_periods`'."""
    rt = times[idx]
    gaps = np.diff(rt)
    k, fits = _gap_multiples(gaps, _local_periods(gaps, rules, memo), rules)
    if irregularity(rt) <= rules.max_irregularity:  # the regular run of the clean case
        members = _burst(rt, idx, k, fits, times, weak, scores, rules, regular=True)
        return [members] if members[0] else []
    if np.mean(fits) < rules.min_periodic_fraction:
        return []
    out: list[tuple[list[tuple[float, int]], bool]] = []
    last_b, last_p = -1, np.nan
    cut = np.concatenate(([0], np.flatnonzero(~fits) + 1, [idx.size]))
    for a, b in itertools.pairwise(cut):
        if b - a < rules.min_events:
            continue
        members, flag = _burst(rt[a:b], idx[a:b], k[a:b - 1], fits[a:b - 1], times, weak,
                               scores, rules, regular=False)
        if not members:
            continue
        p = median(gaps[a:b - 1] / k[a:b - 1])
        n = _whole_periods(rt[a] - rt[last_b - 1], last_p, p, rules) if last_b > 0 else 0
        if n:
            # two trains of one period on either side of odd gaps, at most max_missed + 1
            # periods apart: one burst, the span holding as many slips as its periods
            bridge = _fill(rt[last_b - 1], rt[a], n, times, weak, scores, rules)
            out[-1] = (out[-1][0] + bridge + members, True)
        else:
            out.append((members, flag))
        last_b, last_p = b, p
    return out


def _gap_multiples(gaps: np.ndarray, period: np.ndarray, rules: PeriodRules,
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Per gap, the whole number k of its local `period` nearest it (0 where the period is
    NaN) and whether the gap fits it: 1 <= k <= ``max_missed_slips`` + 1, within
    ``period_tolerance``."""
    with np.errstate(invalid="ignore"):
        ratio = gaps / period
    ratio = np.nan_to_num(ratio, nan=0.0)
    k = np.rint(ratio).astype(int)
    return k, (k >= 1) & (k <= rules.max_missed + 1) & (np.abs(ratio - k)
                                                        <= rules.period_tolerance)


def _burst(rt: np.ndarray, idx: np.ndarray, k: np.ndarray, fits: np.ndarray,
           times: np.ndarray, weak: np.ndarray, scores: np.ndarray, rules: PeriodRules, *,
           regular: bool) -> tuple[list[tuple[float, int]], bool]:
    """The slips of a run of events with gaps of `k` periods (empty when it is no burst)
    and whether it was counted by its period."""
    events = list(zip(rt.tolist(), idx.tolist(), strict=True))
    members: list[tuple[float, int]] = []
    slots: list[tuple[float, int]] = []
    start = 0
    for i in np.flatnonzero(fits & (k >= 2)).tolist():  # the gaps that hold missed slips
        members += events[start:i + 1]
        fill = _fill(rt[i], rt[i + 1], int(k[i]), times, weak, scores, rules)
        members += fill
        slots += fill
        start = i + 1
    members += events[start:]
    # The evidence for a train is in its gaps: where stick-slip put a slip below the
    # threshold there is mostly a weaker peak; random events leave the slots empty.
    found = sum(1 for _, c in slots if c >= 0)
    if found < rules.min_found_fraction * len(slots):
        if not regular:
            return [], False
        # a regular run whose gaps hold no weaker peaks: counted by its events, as is, and
        # of the gated peaks in its slots only those as strong as the train's slips can be
        # (`_edge_floor`, as beyond its edges: where the slots show no train, the weak
        # peaks in them are the background's)
        floor = _edge_floor(scores, idx)
        own = set(events)  # (a set: a run holds up to thousands of events)
        members = [m for m in members if m[1] >= 0 and (m in own or scores[m[1]] >= floor)]
        slots = []
    return members, (not regular) or bool(slots)


_RANK = {"events": 0, "period": 1, "periodicity": 2}


def _merge(bursts: list[list[tuple[float, int]]], counted: list[str],
           ) -> tuple[list[list[tuple[float, int]]], list[str]]:
    """The bursts in time order, those that overlap merged (each slip once)."""
    # (sorted: a burst's least and largest slip, and as it is returned where its slips are
    # distinct; sorting the sorted slips costs a third of `min`'s tuple comparisons)
    ordered = [sorted(members) for members in bursts]
    # [slips keyed (None while one burst's slips are all distinct), its sorted slips,
    # kind, the largest time]
    merged: list[list] = []
    starts = [members[0][0] for members in ordered]  # (t, c) pairs: the least t first
    for n in sorted(range(len(bursts)), key=starts.__getitem__):
        members, flag = bursts[n], counted[n]
        if merged and starts[n] <= merged[-1][3]:
            entry = merged[-1]
            if entry[0] is None:
                entry[0] = _keyed(entry[1])
            entry[0].update(_keyed(members))
            entry[2] = max(entry[2], flag, key=_RANK.get)
            entry[3] = max(entry[0].values())[0]
        elif _distinct(ordered[n]):  # its slips, keyed: the slips themselves
            merged.append([None, ordered[n], flag, ordered[n][-1][0]])
        else:
            keyed = _keyed(members)
            merged.append([keyed, None, flag, max(keyed.values())[0]])
    return ([members if keyed is None else sorted(keyed.values())
             for keyed, members, _, _ in merged], [e[2] for e in merged])


def _keyed(members: list[tuple[float, int]]) -> dict:
    """A burst's slips by their key: a found slip's candidate, an inferred one's time (to
    the microsecond); of slips with one key the last."""
    return {(m[1] if m[1] >= 0 else ("inf", round(m[0], 6))): m for m in members}


def _distinct(ordered: list[tuple[float, int]]) -> bool:
    """Whether no two of the sorted slips have one `_keyed` key (then the keyed slips are
    the slips themselves): found ones of increasing candidates (as a train's slips are;
    others are left to `_keyed` itself), inferred ones over 2 us apart (times that far
    apart round to different microseconds)."""
    c = slip_candidates(ordered)
    inferred = c < 0
    found = c[~inferred]
    if not (found[1:] > found[:-1]).all():
        return False
    return not inferred.any() or bool((np.diff(slip_times(ordered)[inferred]) > 2e-6).all())


def _assemble(times: np.ndarray, strong: np.ndarray, bursts: list[list[tuple[float, int]]],
              counted: list[str]) -> TrackedEvents:
    """Merge bursts that overlap; list every event (isolated strong ones too)."""
    bursts, counted = _merge(bursts, counted)
    members = list(itertools.chain.from_iterable(bursts))
    t_in, c_in = slip_times(members), slip_candidates(members)
    b_in = np.repeat(np.arange(len(bursts), dtype=np.int64), [len(m) for m in bursts])
    strong = np.asarray(strong, dtype=np.int64)
    taken = np.zeros(times.size, dtype=bool)
    taken[c_in[c_in >= 0]] = True
    alone = strong[~taken[strong]]  # strong events in no burst
    t = np.concatenate((t_in, times[alone]))
    c = np.concatenate((c_in, alone))
    b = np.concatenate((b_in, np.full(alone.size, -1, dtype=np.int64)))
    order = np.lexsort((c, t))  # by time, then candidate; stable (as sorted() was)
    return TrackedEvents(times_s=t[order], candidate=c[order], burst_ids=b[order],
                         counted_by=tuple(counted))


def _frame_period(t: np.ndarray, rules: PeriodRules) -> tuple[float, float]:
    """(period, share of events with a successor one period later) of one frame's events.

    The period is that of the pairwise lags (to the next 8 events) that most events share:
    an autocorrelation of the event train. Of lags explaining nearly as many events, the
    shortest is taken (2 P explains fewer: the slip after next must also be seen).
    """
    return _frame_periods(t, np.array([0]), np.array([t.size]), rules, gated=False)[0]


def _gated_frame_period(t: np.ndarray, rules: PeriodRules) -> tuple[float, float]:
    """(period, share) of one frame of gated peaks: the shortest lag that at least
    ``periodicity_min_fraction`` of them share, else `_frame_period`'s. Unlike the best
    share, this is the fundamental: the share of a long lag is taken over the frame's first
    peaks only, so in a patch the best is often a multiple (104 ms = 9 P at 11.6 ms with a
    share of 1.0 over 8 peaks, 0.8 for P over 16)."""
    return _frame_periods(t, np.array([0]), np.array([t.size]), rules, gated=True)[0]


#: Lags searched at once by `_frame_periods` (bounded memory: each lag is compared with the
#: candidates near it, at most 10, so ~5 MB per array of those comparisons).
LAGS_AT_ONCE = 1 << 16


def _frame_periods(t: np.ndarray, lo: np.ndarray, hi: np.ndarray, rules: PeriodRules, *,
                   gated: bool) -> list[tuple[float, float]]:
    """`_frame_period` (`gated`: `_gated_frame_period`) of each frame ``t[lo:hi]`` of the
    sorted times `t`, for many frames at once and bit for bit as one frame alone.

    A frame's search is a few dozen numpy calls on a few dozen peaks (~50 us, whatever its
    size): the frames of a stream one after another in the same calls cost a fraction of
    that each. As many frames at a time as hold at most `LAGS_AT_ONCE` lags (8 per peak,
    and one more per frame: the frames' number in a key of `_some_frame_periods` stays far
    below where its rounding reaches the margin there; at least one frame).
    """
    lo, hi = np.asarray(lo, dtype=np.int64), np.asarray(hi, dtype=np.int64)
    n = np.maximum(hi - lo, 0)
    lags = (8 * n + 1).tolist()
    out: list[tuple[float, float]] = []
    a = 0
    while a < n.size:
        b, total = a + 1, lags[a]
        while b < n.size and total + lags[b] <= LAGS_AT_ONCE:
            total += lags[b]
            b += 1
        out += _some_frame_periods(t, lo[a:b], n[a:b], hi[a:b], rules, gated=gated)
        a = b
    return out


def _some_frame_periods(t: np.ndarray, lo: np.ndarray, n: np.ndarray, hi: np.ndarray,
                        rules: PeriodRules, *, gated: bool) -> list[tuple[float, float]]:
    """`_frame_periods` of the frames ``t[lo:hi]`` (`n` peaks each) in one set of calls.

    Every frame's steps are those of one frame alone, on arrays that hold the frames one
    after another: the lags from each peak to the next 8 of its frame (NaN beyond its
    last); its candidate lags (those within the periodicity's range, rounded to a quarter
    of the slot tolerance, each once, in order); per candidate the share of the peaks that
    could show a successor that much later (not too near the frame's end) and do (a lag
    within the tolerance of it; 0 where too few could); the candidate chosen (`gated`: the
    first shared by ``periodicity_min_fraction``, else the first of the best share; else
    the first within `OCTAVE_SLACK` of the best) and the median of the lags that hit it.
    A frame alone compares every candidate with every lag; here each candidate is compared
    only with the lags near it (sorted, with a margin far above their rounding), where all
    its hits are.
    """
    frames = n.size
    out = [(float("nan"), 0.0)] * frames
    if n.sum() < 2:
        return out  # (no lag)
    frame, pos, lags = _frame_lags(t, lo, n, hi)
    flat = lags.ravel()
    limit = rules.periodicity_window_s / 2
    step = 0.25 * rules.slot_tolerance_s
    at = np.flatnonzero(~np.isnan(flat))  # (row 8 + lag) of every lag
    v, v_frame = flat[at], frame[at >> 3]
    inside = (v >= rules.min_period_s) & (v <= limit)
    # the candidates, frame after frame, each lag rounded once (exact integers as keys)
    span = int(limit / step) + 2  # more than any rounded lag
    keys = np.sort(v_frame[inside] * span + np.rint(v[inside] / step).astype(np.int64))
    keys = np.concatenate((keys[:1], keys[1:][keys[1:] != keys[:-1]]))
    cf = keys // span
    cand = (keys - cf * span).astype(float) * step
    if cand.size == 0:
        return out
    tol = np.minimum(rules.slot_tolerance_s, rules.period_tolerance * cand)
    # every lag near a candidate: the lags sorted by frame and value (one key, its rounding
    # far below `margin`), a candidate's from those within its tolerance and the margin (a
    # lag of another frame that lands there is more than `offset` from the candidate: no
    # hit)
    margin = 1e-9
    offset = 2 * (limit + rules.slot_tolerance_s) + 1.0
    key = v + v_frame * offset
    order = np.argsort(key)
    key = key[order]
    a = np.searchsorted(key, (cand - tol - margin) + cf * offset, side="left")
    b = np.searchsorted(key, (cand + tol + margin) + cf * offset, side="right")
    pair = np.repeat(np.arange(cand.size), b - a)
    near = order[np.arange(pair.size) - np.repeat(np.cumsum(b - a) - b, b - a)]
    c_near, t_near = cand[pair], tol[pair]
    hit = np.abs(v[near] - c_near) <= t_near  # the test itself, as on every lag
    # a peak counts once: at its first lag that hits (its lags increase, so those that hit
    # a candidate are consecutive)
    cell = at[near]
    before = np.where(cell & 7, flat[cell - 1], np.nan)
    fresh = hit & ~(np.abs(before - c_near) <= t_near)
    row = cell >> 3
    # peaks that could show a successor: sorted, those up to the frame's end less the lag
    # (`t` is sorted: counted by `searchsorted`, as the comparison with each)
    end = t[hi[cf] - 1] - cand + tol
    eligible = t[pos[row]] <= end[pair]
    lo_c = lo[cf]
    n_eligible = np.minimum(np.maximum(np.searchsorted(t, end, side="right"), lo_c),
                            hi[cf]) - lo_c
    share = (np.bincount(pair[fresh & eligible], minlength=cand.size)
             / np.maximum(n_eligible, 1))
    share[n_eligible < rules.periodicity_min_events // 2] = 0.0
    # the candidate chosen in each frame that has any: the first index of a condition per
    # frame as the least index where it holds (`cand.size` where nowhere)
    k = np.bincount(cf, minlength=frames)
    measured = np.flatnonzero(k)
    seg = (np.cumsum(k) - k)[measured]
    index = np.arange(cand.size)
    best = np.repeat(np.maximum.reduceat(share, seg), k[measured])

    def first(where: np.ndarray) -> np.ndarray:
        return np.minimum.reduceat(np.where(where, index, cand.size), seg)

    if gated:
        j = first(share >= rules.periodicity_min_fraction)
        j = np.where(j < cand.size, j, first(share == best))  # (no NaN: argmax's)
    else:
        j = first(share >= best - OCTAVE_SLACK)
    # the median of the lags that hit each chosen candidate, as `bursts.median` takes it:
    # the middle one, or the mean of the middle two summed from 0.0
    chosen = np.zeros(cand.size, dtype=bool)
    chosen[j] = True
    on = hit & chosen[pair]
    values, of = v[near[on]], cf[pair[on]]
    values = values[np.lexsort((values, of))]
    count = np.bincount(of, minlength=frames)[measured]
    period = cand[j]
    if values.size:  # (a frame with none keeps its candidate)
        mid = np.cumsum(count) - count + count // 2
        upper = values.take(mid, mode="clip")
        lower = values.take(np.maximum(mid - 1, 0), mode="clip")
        refined = np.where(count % 2, 0.0 + upper, (0.0 + lower + upper) / 2)
        period = np.where(count > 0, refined, period)
    for f, p, s in zip(measured.tolist(), period.tolist(), share[j].tolist(), strict=True):
        out[f] = (p, s)
    return out


def _frame_lags(t: np.ndarray, lo: np.ndarray, n: np.ndarray, hi: np.ndarray,
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The frames ``t[lo:hi]`` (`n` peaks each) one after another, a row per peak: its
    frame, its index into `t`, and its `_next_lags` in its frame [shape=(rows, 8)] (the
    same differences of the same times; NaN beyond the frame's last peak)."""
    first_row = np.cumsum(n) - n
    frame = np.repeat(np.arange(n.size), n)
    pos = np.arange(frame.size) - first_row[frame] + lo[frame]
    ahead = pos[:, None] + np.arange(1, 9)
    lags = t.take(ahead, mode="clip") - t[pos][:, None]
    lags[ahead >= hi[frame][:, None]] = np.nan
    return frame, pos, lags


def _shares_at(t: np.ndarray, lo: np.ndarray, hi: np.ndarray, lags: list[float],
               rules: PeriodRules) -> list[tuple[float, float]]:
    """`_share_at` of each frame ``t[lo:hi]`` (at least one peak each) of the sorted times
    `t` at its lag of `lags`, for many frames at once and bit for bit as one alone (a
    frame's few dozen peaks cost what its numpy calls do)."""
    lo, hi = np.asarray(lo, dtype=np.int64), np.asarray(hi, dtype=np.int64)
    frames = lo.size
    if frames == 0:
        return []
    lag = np.array(lags, dtype=float)
    frame, pos, near = _frame_lags(t, lo, hi - lo, hi)
    tol = np.minimum(rules.slot_tolerance_s, rules.period_tolerance * lag)
    hit = np.abs(near - lag[frame][:, None]) <= tol[frame][:, None]
    eligible = t[pos] <= (t[hi - 1] - lag + tol)[frame]
    n_eligible = np.bincount(frame[eligible], minlength=frames)
    seen = np.bincount(frame[(hit.view(np.uint64)[:, 0] != 0) & eligible], minlength=frames)
    share = (seen / np.maximum(n_eligible, 1)).tolist()
    # the median of the lags that hit, per frame (`bursts.median`: the middle one, or the
    # mean of the middle two summed from 0.0)
    values, of = near[hit], np.broadcast_to(frame[:, None], hit.shape)[hit]
    values = values[np.lexsort((values, of))]
    count = np.bincount(of, minlength=frames)
    mid = np.cumsum(count) - count + count // 2
    refined = [float("nan")] * frames
    if values.size:
        upper = values.take(mid, mode="clip")
        lower = values.take(np.maximum(mid - 1, 0), mode="clip")
        refined = np.where(count % 2, 0.0 + upper, (0.0 + lower + upper) / 2).tolist()
    least = rules.periodicity_min_events // 2
    return [(given, 0.0) if m < least else (r if c else given, s)
            for given, m, c, r, s in zip(lags, n_eligible.tolist(), count.tolist(), refined,
                                         share, strict=True)]


def _next_lags(t: np.ndarray) -> np.ndarray:
    """The lags from each of the times `t` (sorted) to the next 8 [shape=(n, 8)], NaN where
    there are fewer."""
    n = t.size
    padded = np.empty(n + 8)
    padded[:n] = t
    padded[n:] = np.nan
    # row i: padded[i + 1:i + 9] (a strided view; `sliding_window_view` costs 3x the rest)
    return np.ndarray((n, 8), buffer=padded, offset=padded.itemsize,
                      strides=(padded.itemsize, padded.itemsize)) - t[:, None]


def _periodicity_bursts(times: np.ndarray, seeds: np.ndarray, weak: np.ndarray,
                        scores: np.ndarray, rules: PeriodRules,
                        covered: list[tuple[float, float]]) -> list[list[tuple[float, int]]]:
    """Bursts from frame-wise periodicity of the candidates scoring > ``periodicity_gate``
    (`seeds`), filled in with the gated ones (`weak`, score > gate).

    Frames of ``periodicity_window_s``, half overlapping; a frame with at least
    ``periodicity_min_events`` gated candidates of which ``periodicity_min_fraction`` have
    a successor one period later is periodic, with that period (its slip rate is 1 / P).
    Consecutive periodic frames of one period form a stretch; its slips are the gated
    candidates on the period's grid, the grid's empty slots inferred, so the count is the
    stretch's length over its period: the integral of the slip rate. Frames inside a
    threshold-seeded burst (`covered`) are skipped: that burst counts there.
    """
    wt = times[seeds]
    if rules.periodicity_min_events == 0 or wt.size < rules.periodicity_min_events:
        return []
    win = rules.periodicity_window_s
    hop = win / 2
    starts = np.arange(wt[0], wt[-1], hop)
    lo = np.searchsorted(wt, starts, side="left")
    hi = np.searchsorted(wt, starts + win, side="left")
    frames: list[tuple[float, float, float]] = []  # (start, end, period) of periodic frames
    span_lo = np.array([c[0] for c in covered])
    span_hi = np.array([c[1] for c in covered])
    inside = np.zeros(starts.size, dtype=bool)  # frames within a covered span
    for n in range(0, starts.size, 4096):  # bounded memory: 4096 frames x spans at a time
        a = starts[n:n + 4096, None]
        inside[n:n + 4096] = np.any((span_lo <= a) & (span_hi >= a + win), axis=1)
    busy = (hi - lo >= rules.periodicity_min_events) & ~inside
    measured = _frame_periods(wt, lo[busy], hi[busy], rules, gated=False)
    for a, (period, share) in zip(starts[busy].tolist(), measured, strict=True):
        if share >= rules.periodicity_min_fraction:
            frames.append((a, a + win, period))
    stretches = _stretches(frames, rules)
    out = _stretch_slips(stretches, times, seeds, weak, scores, rules)
    # a friction patch's slips (half as strong) score 4-5 sds: too few pass the periodicity
    # gate for a frame to be measured, but the gated peaks show the train where it goes on
    # from a burst (`_anchored_stretches`)
    anchors = [*covered, *((m[0][0], m[-1][0]) for m in out)]
    low = _anchored_stretches(times[weak], rules, anchors)
    out += _stretch_slips(low, times, weak, weak, scores, rules, gated=True)
    return out


def _stretches(frames: list[tuple[float, float, float]], rules: PeriodRules,
               ) -> list[list[tuple[float, float, float]]]:
    """Consecutive periodic frames (start, end, period) of one period (within twice
    ``period_tolerance``), in stretches."""
    stretches: list[list[tuple[float, float, float]]] = []
    for f in frames:
        if stretches and f[0] <= stretches[-1][-1][1] and abs(
                f[2] / stretches[-1][-1][2] - 1) <= 2 * rules.period_tolerance:
            stretches[-1].append(f)
        else:
            stretches.append([f])
    return stretches


def _stretch_slips(stretches: list[list[tuple[float, float, float]]], times: np.ndarray,
                   seeds: np.ndarray, weak: np.ndarray, scores: np.ndarray, rules: PeriodRules,
                   *, gated: bool = False) -> list[list[tuple[float, int]]]:
    """The slips of each stretch: its `seeds` on the period's grid, the empty slots filled
    from `weak` (`_fill`); a stretch whose grid is mostly empty (found slips, seeds
    included, less than ``min_found_fraction`` of its slips) is dropped.

    The share is taken over the whole grid, not over the filled slots alone: the stretch's
    frames already show the period in the seeds, and where a train's slips either pass
    the periodicity gate or leave no candidate at all (seed 4001 of the drift-patchy case
    at 75.56-76.06 s: 48 seeds on the 7.5 ms grid, 56 of its 63 slips found) its few
    filled slots are mostly empty and the train was dropped, while frames at a multiple
    of its period were kept. `gated`: the seeds are the gated peaks themselves, of which
    only those in phase and chained to the stretch's ends are kept."""
    wt = times[seeds]
    out = []
    for st in stretches:
        a, b = st[0][0], st[-1][1]
        i, j = np.searchsorted(wt, [a, b])
        idx = seeds[i:j]
        t = times[idx]
        # the local period: that of the frames around (it drifts with the speed)
        centres = np.array([0.5 * (f[0] + f[1]) for f in st])
        local = np.interp(t, centres, [f[2] for f in st])
        # the gated candidates on the grid: with a neighbour one period before or after
        tol = np.minimum(rules.slot_tolerance_s, rules.period_tolerance * local)
        on = _has_neighbour(t, local, tol)
        idx, t, local = idx[on], t[on], local[on]
        if gated:
            tol = tol[on]
            phase = _in_phase(t, local)
            idx, t, local, tol = idx[phase], t[phase], local[phase], tol[phase]
            keep = _chained_ends(t, local, tol)
            idx, t, local = idx[keep], t[keep], local[keep]
        if idx.size < rules.min_events:
            continue
        ratio = (t[1:] - t[:-1]) / (0.5 * (local[:-1] + local[1:]))
        k = np.rint(ratio)
        # only a gap of whole periods holds missed slips (others are left as they are)
        missed = np.flatnonzero((k >= 2) & (k <= rules.max_missed + 1)
                                & (np.abs(ratio - k) <= rules.period_tolerance))
        found = list(zip(t.tolist(), idx.tolist(), strict=True))
        members: list[tuple[float, int]] = []
        start = 0
        for n in missed.tolist():  # (the fills from numpy floats, as the slips were)
            members += found[start:n + 1]
            members += _fill(t[n], t[n + 1], int(k[n]), times, weak, scores, rules)
            start = n + 1
        members += found[start:]
        found = sum(1 for _, c in members if c >= 0)
        if found < rules.min_found_fraction * len(members):
            continue
        out.append(members)
    return out


def _has_neighbour(t: np.ndarray, lag: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """Which of the times `t` (sorted) have another within `tol` of `lag` before or after
    (|(|t_n - t_j|) - lag_n| <= tol_n, each), in linear time: the few candidates of each
    from `searchsorted` on slightly widened bounds, then that test itself (at 2 kHz the
    onsets, the periods and the tolerance share the 0.5 ms grid, so the bounds are often
    hit exactly and only the test's own rounding decides)."""
    out = np.zeros(t.size, dtype=bool)
    eps = 1e-9
    for sign in (1.0, -1.0):
        lo = np.searchsorted(t, t + sign * lag - tol - eps, side="left")
        hi = np.searchsorted(t, t + sign * lag + tol + eps, side="right")
        for k in range(int((hi - lo).max(initial=0))):
            j = np.minimum(lo + k, t.size - 1)
            out |= (lo + k < hi) & (np.abs(np.abs(t - t[j]) - lag) <= tol)
    return out


def _in_phase(t: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Which peaks (times `t`, sorted; `local` period each) share the phase of the
    `WINDOW_GAPS` peaks on either side: the median of their distances in periods, each
    less its whole number, within `OFF_GRID`. The gated peaks of a weak train hold, beside
    its slips, peaks 0.3 periods from them (echoes at 2-3 ms at 5 mm/s, 2 kHz), which
    chain into a period of their own at a stretch's ends."""
    if t.size < 2:
        return np.ones(t.size, dtype=bool)
    pad = np.full(WINDOW_GAPS, np.nan)
    padded = np.concatenate((pad, t, pad))
    around = np.lib.stride_tricks.sliding_window_view(padded, 2 * WINDOW_GAPS + 1)
    around = np.delete(around, WINDOW_GAPS, axis=1)  # not the peak itself
    d = (t[:, None] - around) / local[:, None]
    frac = d - np.rint(d)
    return np.abs(nanmedian_rows(frac)) <= OFF_GRID


def _chained_ends(t: np.ndarray, local: np.ndarray, tol: np.ndarray) -> slice:
    """The peaks (times `t`, sorted; `local` period and `tol` each) from the first that has
    peaks one and two periods after it to the last that has them one and two periods before
    it. A stretch measured on the gated peaks goes on as long as its frames are periodic,
    so its first and last frames reach beyond the train (the background before a knee
    starts, weak peaks between its first slips); the background has a peak one period on
    by chance (~15 % at 4 sds), two in a row rarely."""
    def has(at: np.ndarray) -> np.ndarray:
        return (np.searchsorted(t, at + tol, side="right")
                > np.searchsorted(t, at - tol, side="left"))

    head = np.flatnonzero(has(t + local) & has(t + 2 * local))
    tail = np.flatnonzero(has(t - local) & has(t - 2 * local))
    if head.size == 0 or tail.size == 0:
        return slice(0, 0)
    return slice(int(head[0]), int(tail[-1]) + 1)


def _anchored_stretches(gated_s: np.ndarray, rules: PeriodRules,
                        anchors: list[tuple[float, float]],
                        ) -> list[list[tuple[float, float, float]]]:
    """Stretches of periodic frames measured on the gated peaks (times `gated_s`, sorted)
    that go on from a burst (`anchors`: the spans of the bursts found so far): from each
    anchor's end forward and from its start backward, frame by frame (half overlapping),
    while a frame overlaps no anchor and no stretch taken before, and either is periodic at
    the period before it (`_gated_period`: at first the train's over the anchor's last or
    first frame, else the lag searched for), or together with the next frame but one is
    (`_two_frames`: a patch's weak slips, too few in one frame), or is the first of a gap
    of one frame that is not (a speed step, a few missed slips). A frame needs
    ``periodicity_min_events`` // 2 gated peaks; it may hold any number of seeds (those
    above the periodicity gate: a frame where they showed no period for `_frame_period`,
    a multiple of it, is measured again here). What every walk measures before it takes a
    frame (its edge's lag search, its first two frames' searches and shares of the edge's
    period) is measured for all walks at once first (`_walk_measures`): a frame's measure
    is a few dozen numpy calls on a few dozen peaks, and most walks take no frame.

    Only from a burst: the background's gated peaks (4 sds) share some lag by chance, and
    a stretch started anywhere makes false trains of them (branch issue-13q: a false
    crepitus in `eval_accuracy.py`, 0 dB false events 49 -> 57 on real backgrounds); a
    train that fades into a patch goes on with the period it had.
    """
    win = rules.periodicity_window_s
    hop = win / 2
    if gated_s.size < rules.periodicity_min_events or not anchors:
        return []
    starts = np.arange(gated_s[0], gated_s[-1], hop)
    f_lo, f_hi = np.searchsorted(gated_s, starts), np.searchsorted(gated_s, starts + win)
    lo_a = np.sort(np.array([a for a, _ in anchors]))
    hi_a = np.sort(np.array([b for _, b in anchors]))
    # a frame overlaps an anchor when some anchor starts before its end and ends after its
    # start (anchors may nest: counted with both sorted ends)
    overlap = (np.searchsorted(lo_a, starts + win, side="right")
               - np.searchsorted(hi_a, starts, side="left")) > 0
    enough = f_hi - f_lo >= rules.periodicity_min_events // 2
    walks = [(n0, step, edge) for a, b in sorted(anchors)
             for n0, step, edge in ((int(np.searchsorted(starts, b, side="right")), 1, b),
                                    (int(np.searchsorted(starts + win, a, side="left")) - 1,
                                     -1, a))]
    made = _walk_measures(gated_s, walks, f_lo, f_hi, enough & ~overlap, overlap, win, rules)

    def measure(i: int, j: int, prev: float = np.nan) -> tuple[float, float]:
        # the gated peaks i:j's lag search with no period before, else their share of it
        got = made.get((i, j) if not prev > 0 else (i, j, prev))
        if got is None:
            got = (_gated_frame_period(gated_s[i:j], rules) if not prev > 0
                   else _share_at(gated_s[i:j], prev, rules))
        return got

    taken: set[int] = set()
    # walks that found nothing, by (first frame, direction, edge): nested bursts share an
    # edge, and a walk that took no frame leaves `taken` as it was, so it would again
    failed: set[tuple[int, int, float]] = set()
    out: list[list[tuple[float, float, float]]] = []
    # (per anchor, the walk from its end forward, from the first frame after it, and from
    # its start backward, from the last frame before it)
    for n0, step, edge in walks:
        if (not (0 <= n0 < starts.size) or overlap[n0] or n0 in taken
                or (n0, step, edge) in failed):
            continue  # no frame to walk on (the cost: a lag search per anchor)
        frames: list[tuple[float, float, float]] = []
        # the period the train had at the anchor's edge, where it shows one
        p, share = measure(*_edge_frame(gated_s, edge, step, win))
        n, prev, misses = n0, p if share >= rules.periodicity_min_fraction else np.nan, 0
        while 0 <= n < starts.size and not overlap[n] and n not in taken:
            i, j = int(f_lo[n]), int(f_hi[n])
            p = (_gated_period(gated_s[i:j], prev, rules, measured=measure(i, j, prev))
                 if enough[n] else np.nan)
            if not frames and enough[n] and not p > 0 and prev > 0:  # the edge's period ends
                p = _gated_period(gated_s[i:j], np.nan, rules, measured=measure(i, j))
            two = None if p > 0 else _two_frame_bounds(gated_s, starts, n, step, overlap,
                                                        taken, win)
            if two is not None:  # few peaks in the frame: measured with the next one but one
                p = _two_frames(gated_s[two[0]:two[1]], prev if frames else np.nan, rules)
            if p > 0:
                frames.append((float(starts[n]), float(starts[n] + win), p))
                taken.add(n)
                prev, misses = p, 0
            elif not prev > 0 or misses:
                break
            else:
                misses += 1  # one frame of a gap (a speed step, a few missed slips)
            n += step
        if not frames:
            failed.add((n0, step, edge))
            continue
        out.append(frames[::step])
    return out


def _two_frame_bounds(gated_s: np.ndarray, starts: np.ndarray, n: int, step: int,
                      overlap: np.ndarray, taken: set[int], win: float,
                      ) -> tuple[int, int] | None:
    """The gated peaks (times `gated_s`, sorted) of a walk's frame `n` and the next frame
    but one (`step` on: twice a frame's span), as bounds into `gated_s`; None where that
    frame is beyond the stream or it or the one between is not free (overlaps an anchor,
    `overlap`, or was taken by a walk, `taken`)."""
    far = n + 2 * step
    if not 0 <= far < starts.size or any(overlap[m] or m in taken for m in (n + step, far)):
        return None
    a = float(min(starts[n], starts[far]))
    i, j = np.searchsorted(gated_s, [a, a + 2 * win])
    return int(i), int(j)


def _two_frames(t: np.ndarray, prev: float, rules: PeriodRules) -> float:
    """The period of two frames' gated peaks (times `t`, `_two_frame_bounds`) where one
    frame of a walk shows none, NaN where they are not periodic beyond chance.

    A friction patch's slips score 4-5.5 noise sds, and one frame of them holds 12-19
    gated peaks among the background's: too few for its share to be beyond chance. Where
    the period steps at a burst's edge (9002 of the drift-patchy case at 98.59 s: 31 ->
    16.5 ms) the first frame's lag search fails its corrected chance, and inside a patch a
    frame's share of the period falls below ``periodicity_min_fraction`` (0.42-0.64 in
    9002's at 103.2-103.8 s); two frames at once show the train.

    With no period before (`prev` NaN) the lag is searched as in one frame
    (`_gated_period`), in a dense train only: at least twice ``periodicity_min_events``
    peaks (the hum's candidates before a knee starts chain at 40 ms, 12 in two frames:
    eval_detect's 20 kHz, 20 dB session 6 at 36.84 s); a lag shared nearly as much at half
    of it is taken at half (`OCTAVE_SLACK`: a train with random misses shows the same share
    at 2 P as at P, and the shortest lag shared by ``periodicity_min_fraction`` may be 2 P:
    9005 at 78.2 s, 17.75 ms 0.62, 9.4 ms 0.59).

    With the walk's period (at least ``periodicity_min_events`` peaks) its share, or that
    of twice it, must be beyond chance (two lags tried) with no share asked for: where
    every other slip leaves no gated peak the share at P drops and the one at 2 P does
    not (9002 at 107.53 s: 0.44 and 0.67)."""
    span = 2 * rules.periodicity_window_s
    if t.size < (1 if prev > 0 else 2) * rules.periodicity_min_events:
        return float("nan")
    if prev > 0:
        for k in (1, 2):
            lag, share = _share_at(t, k * prev, rules)
            if _beyond_chance(t, lag, share, rules, n_lags=2.0, span_s=span):
                return lag / k
        return float("nan")
    period = _gated_period(t, prev, rules, span_s=span)
    if not period > 0:
        return period
    share = _share_at(t, period, rules)[1]
    half, at_half = _share_at(t, period / 2, rules)
    if (half >= rules.min_period_s and at_half >= share - OCTAVE_SLACK
            and _beyond_chance(t, half, at_half, rules, span_s=span)):
        return half
    return period


def _edge_frame(gated_s: np.ndarray, edge: float, step: int, win: float) -> tuple[int, int]:
    """The gated peaks (times `gated_s`, sorted) of the frame of length `win` inside an
    anchor from its `edge` (its end for a walk forward, `step` 1; its start backward), as
    bounds into `gated_s`."""
    i, j = np.searchsorted(gated_s, sorted((edge, edge - step * win)))
    return int(i), int(j)


def _walk_measures(gated_s: np.ndarray, walks: list[tuple[int, int, float]],
                   f_lo: np.ndarray, f_hi: np.ndarray, measured: np.ndarray,
                   overlap: np.ndarray, win: float, rules: PeriodRules) -> dict:
    """What `_anchored_stretches`' walks (first frame, step, edge) may measure before they
    take a frame, all at once, by the bounds ``(i, j)`` of the gated peaks (frames `f_lo`,
    `f_hi`; `measured`: those with enough peaks): the lag search (`_gated_frame_period`,
    `_frame_periods`) of a walk's edge and of its first two frames, and where the edge
    shows a period, those frames' share of it (`_share_at`, `_shares_at`) by ``(i, j,
    period)``. A walk that goes on from a frame it took carries that frame's period (not
    measured here); one that `_anchored_stretches` skips (its first frame taken by a walk
    before) leaves its measures unread. (`_two_frames`' searches are not: made for every
    walk here they cost 6 ms on bench_detect's 60 s matched signal, made where a walk
    reaches them 2.6 ms, 30 searches.)"""
    searches: dict[tuple[int, int], None] = {}
    firsts: list[tuple[tuple[int, int], list[tuple[int, int]]]] = []
    for n0, step, edge in walks:
        if not 0 <= n0 < f_lo.size or overlap[n0]:
            continue
        frames = [(int(f_lo[n]), int(f_hi[n])) for n in (n0, n0 + step)
                  if 0 <= n < f_lo.size and measured[n]]
        firsts.append((_edge_frame(gated_s, edge, step, win), frames))
        searches.update(dict.fromkeys([firsts[-1][0], *frames]))
    bounds = np.array(list(searches), dtype=np.int64).reshape(-1, 2)
    made: dict = dict(zip(searches, _frame_periods(gated_s, bounds[:, 0], bounds[:, 1], rules,
                                                   gated=True), strict=True))
    shares: dict[tuple[int, int, float], None] = {}
    for edge, frames in firsts:
        p, share = made[edge]
        if share >= rules.periodicity_min_fraction and p > 0:
            shares.update(dict.fromkeys((i, j, p) for i, j in frames))
    keys = list(shares)
    made.update(zip(keys, _shares_at(gated_s, [k[0] for k in keys], [k[1] for k in keys],
                                     [k[2] for k in keys], rules), strict=True))
    return made


def _gated_period(t: np.ndarray, prev: float, rules: PeriodRules, *,
                  measured: tuple[float, float] | None = None,
                  span_s: float | None = None) -> float:
    """The period of one frame of gated peaks (times `t`), NaN where it is not periodic
    beyond chance: with no period before (`prev` NaN), the shortest lag that
    ``periodicity_min_fraction`` of them share (`_gated_frame_period`), its chance
    corrected for the lags tried; else the share of the period before (refined to the
    median of the lags that hit it, `_share_at`), with no lag searched. `measured`: that
    (period, share) of the frame, where already made; `span_s`: the seconds its peaks were
    taken over (`_beyond_chance`; two frames' in `_two_frames`)."""
    if not prev > 0:
        period, share = _gated_frame_period(t, rules) if measured is None else measured
        n_lags = None
    else:
        period, share = _share_at(t, prev, rules) if measured is None else measured
        n_lags = 1.0
    if share < rules.periodicity_min_fraction or not _beyond_chance(t, period, share, rules,
                                                                    n_lags=n_lags,
                                                                    span_s=span_s):
        return float("nan")
    return period


def _share_at(t: np.ndarray, lag: float, rules: PeriodRules) -> tuple[float, float]:
    """(the median of the lags near `lag`, the share of the events of a frame, times `t`,
    that could show a successor that `lag` later and do, among their next 8): `_shares_at`
    of the one frame."""
    return _shares_at(t, np.array([0]), np.array([t.size]), [lag], rules)[0]


def _beyond_chance(t: np.ndarray, period: float, share: float, rules: PeriodRules, *,
                   n_lags: float | None = None, span_s: float | None = None) -> bool:
    """Whether a frame's share of peaks (times `t`) with a successor one `period` later (of
    those that could show one) is beyond what peaks at random give: a Poisson train at the
    frame's rate has a peak within the tolerance of a lag with p0 = 1 - exp(-2 tol rate);
    the share's binomial tail, times the number of lag windows `_frame_period` chose from,
    must be below `PERIODICITY_CHANCE` (dense gated peaks share some lag by chance);
    `n_lags` given: that many lags tried instead. The rate is that of the peaks over
    `span_s` (one frame, ``periodicity_window_s``, where not given)."""
    if not np.isfinite(period):
        return False
    win = rules.periodicity_window_s
    tol = min(rules.slot_tolerance_s, rules.period_tolerance * period)
    m = int(np.count_nonzero(t <= t[-1] - period + tol))
    span = win if span_s is None else span_s
    if m == 0:
        return False
    p0 = -np.expm1(-2 * tol * t.size / span)
    if n_lags is None:
        n_lags = max((win / 2 - rules.min_period_s) / (2 * tol), 1.0)
    return float(binom.sf(round(share * m) - 1, m, p0)) * n_lags <= PERIODICITY_CHANCE


def _sparse_pieces(pieces: list[list[tuple[float, int]]]) -> list[bool]:
    """Per piece of one run (as `_tidy` cuts it), whether it is sparse: its median gap more
    than `SPARSE_GAP` times that of the run's longest piece. Such a piece does not count
    the slips of its span (`_covered` leaves it to the periodicity).

    In a friction patch the period steps (13 -> 7.5 ms, seed 4001 at 75-77 s) and the slips
    score 5-7 noise sds: the run's events there are its patch's strongest slips only,
    47-98 ms apart, and the clean-up keeps them as pieces of 3-5; covered, they kept the
    gated peaks' periodicity (7.4-7.9 ms, shared by 0.6-0.97 of them) out of 0.4 s spans
    each, and those slips were counted by nothing.
    """
    gaps = [median(np.diff(slip_times(q))) if len(q) > 1 else np.nan for q in pieces]
    ref = gaps[int(np.argmax([len(q) for q in pieces]))]
    return [bool(g > SPARSE_GAP * ref) for g in gaps]


def _filled_holes(bursts: list[list[tuple[float, int]]], counted: list[str],
                  times: np.ndarray, weak: np.ndarray, scores: np.ndarray,
                  rules: PeriodRules, *, memo: dict | None = None,
                  ) -> tuple[list[list[tuple[float, int]]], list[str]]:
    """Each burst with its holes filled: a gap between two of its slips that is no whole
    number of the local period (`local_periods`) and at least `HOLE_SLOTS` shortest
    periods long, where the gated peaks inside sit on a grid of k slots between its ends
    (`_hole_slots`) beyond chance, gets that grid's slips (found or inferred, `_fill`).

    In a friction patch the period steps (13.9 -> 8.15 ms, seed 8001 of the drift-patchy
    case at 74.72 s) and the slips score 4-8 noise sds: a regular run of events goes on
    across it on the patch's few strong slips, with gaps of up to 212 ms, so the
    periodicity, which looks only where no threshold-seeded burst counts, never saw the
    gated peaks on the patch's grid, and 62 of its slips were counted by nothing. A hole
    needs ``min_burst_events`` found slips of the burst on either side: background events
    chained to a train's head are no side of one (at 0 dB the gated peaks, at least 4 ms
    apart, are denser and more regular than a Poisson train, a 5-6 ms lattice: novag39 at
    5 mm/s, ``--seed 0``, 4 -> 9 false events without it). `memo`: `_local_periods`'."""
    weak_s = times[weak]
    out_b: list[list[tuple[float, int]]] = []
    out_k: list[str] = []
    for members, kind in zip(bursts, counted, strict=True):
        ts = slip_times(members)
        if ts.size < 3:
            out_b.append(members)
            out_k.append(kind)
            continue
        gaps = np.diff(ts)
        _, fits = _gap_multiples(gaps, _local_periods(gaps, rules, memo), rules)
        # a hole has a train on both sides (background events chained to a train's end
        # are no side of one): min_burst_events found slips before it and after it
        found = np.cumsum(slip_candidates(members) >= 0)
        holes = np.flatnonzero(~fits & (gaps >= HOLE_SLOTS * rules.min_period_s)
                               & (found[:-1] >= rules.min_events)
                               & (found[-1] - found[:-1] >= rules.min_events))
        if not holes.size:
            out_b.append(members)
            out_k.append(kind)
            continue
        new: list[tuple[float, int]] = []
        start = 0
        filled = False
        for i in holes.tolist():
            n = _hole_slots(ts[i], ts[i + 1], weak_s, rules)
            if not n:
                continue
            new += members[start:i + 1]
            new += _fill(ts[i], ts[i + 1], n, times, weak, scores, rules)
            start = i + 1
            filled = True
        new += members[start:]
        out_b.append(new)
        out_k.append("period" if filled and kind == "events" else kind)
    return out_b, out_k


def _bridged(bursts: list[list[tuple[float, int]]], counted: list[str], times: np.ndarray,
             weak: np.ndarray, scores: np.ndarray, rules: PeriodRules,
             ) -> tuple[list[list[tuple[float, int]]], list[str]]:
    """Consecutive bursts (in time order) at most ``max_event_gap_ms`` apart joined where
    the gated peaks between the one's last slip and the other's first sit on a grid beyond
    chance, that grid's slips between: a gap of more slots than `_join` bridges
    (``max_missed_slips`` + 1), its slips weak but there (seed 8001 of the drift-patchy
    case at 61.46-61.60 s: 16 periods of 8.4 ms between two periodicity bursts, gated
    peaks near 12 of the 15 slots). In passes (at most three, until none joins): a bridge
    lengthens a burst, and its edge's period may show only then (`_bridge_once`)."""
    for _ in range(3):
        n = len(bursts)
        bursts, counted = _bridge_once(bursts, counted, times, weak, scores, rules)
        if len(bursts) == n:
            break
    return bursts, counted


def _bridge_once(bursts: list[list[tuple[float, int]]], counted: list[str],
                 times: np.ndarray, weak: np.ndarray, scores: np.ndarray, rules: PeriodRules,
                 ) -> tuple[list[list[tuple[float, int]]], list[str]]:
    """One pass of `_bridged`: each gap on the straight grid between its ends
    (`_hole_slots`, `_fill`), else on one burst's own grid (`_one_sided`)."""
    if len(bursts) < 2:
        return bursts, counted
    weak_s = times[weak]
    order = sorted(range(len(bursts)), key=lambda n: bursts[n][0][0])
    out_b: list[list[tuple[float, int]]] = []
    out_k: list[str] = []
    for n in order:
        members, kind = bursts[n], counted[n]
        if out_b:
            t0, t1 = out_b[-1][-1][0], members[0][0]
            if (HOLE_SLOTS * rules.min_period_s <= t1 - t0 <= rules.max_gap_s):
                k = _hole_slots(t0, t1, weak_s, rules)
                fill = _fill(t0, t1, k, times, weak, scores, rules) if k else None
                if fill is None:
                    fill = _one_sided(out_b[-1], members, times, weak, weak_s, scores, rules)
                if fill is not None:
                    out_b[-1] = out_b[-1] + fill + members
                    out_k[-1] = max(out_k[-1], kind, "period", key=_RANK.get)
                    continue
        out_b.append(list(members))
        out_k.append(kind)
    return out_b, out_k


def _hole_slots(t0: float, t1: float, weak_s: np.ndarray, rules: PeriodRules) -> int:
    """The number of periods k of the grid from `t0` to `t1` (two slips of a burst) that
    the gated peaks between (times `weak_s`, sorted) sit on beyond chance, else 0: of the
    k tried (2 to the hole over ``min_period_s``), the one whose slots hold a peak within
    their tolerance (``slot_tolerance_s``, at most ``period_tolerance`` of its period)
    least likely by chance, at the rate of the peaks off its slots (one added); it must
    hold ``min_found_fraction`` of its slots and its binomial tail, times the k tried, be
    below `PERIODICITY_CHANCE`."""
    g = t1 - t0
    top = int(g / rules.min_period_s)
    if top < 2:
        return 0
    inside = _peaks_between(weak_s, t0, t1)
    if inside.size < rules.min_events:
        return 0
    best, best_tail = 0, np.inf
    for n in range(2, top + 1):
        q = g / n
        tol = min(rules.slot_tolerance_s, rules.period_tolerance * q)
        slots = t0 + q * np.arange(1, n)
        lo = np.searchsorted(inside, slots - tol, side="left")
        hi = np.searchsorted(inside, slots + tol, side="right")
        hits = int(np.count_nonzero(hi > lo))
        if hits < rules.min_found_fraction * (n - 1) or hits < rules.min_events:
            continue
        tail = _slots_chance(hits, n - 1, inside.size - int(np.sum(hi - lo)), g, tol)
        if tail < best_tail:
            best, best_tail = n, tail
    return best if best_tail * (top - 1) <= PERIODICITY_CHANCE else 0


def _one_sided(before: list[tuple[float, int]], after: list[tuple[float, int]],
               times: np.ndarray, weak: np.ndarray, weak_s: np.ndarray, scores: np.ndarray,
               rules: PeriodRules) -> list[tuple[float, int]] | None:
    """The slips between two bursts on the grid of one of them, where the period steps at
    the other's edge (9004 of the drift-patchy case at 4.98-5.16 s: 14 ms before, 8.1 ms
    after, the straight grid between the two ends 1.7 ms off the first slips): from the
    first slip of `after` back by its period (the median of its first gaps), or from the
    last of `before` on by its own, slot by slot up to half a period short of the other
    burst, each slot's best gated peak within the slot tolerance taken (the grid re-phased
    on it) or the slot inferred. Of the two, the one whose found slots are least likely by
    chance (binomial tail at the rate of the peaks off them, plus one, times the two
    tried), where below `PERIODICITY_CHANCE` and holding ``min_found_fraction`` of its
    slots; None where neither."""
    t0, t1 = before[-1][0], after[0][0]
    inside = _peaks_between(weak_s, t0, t1)
    best, best_tail = None, np.inf
    for side, direction in ((after, -1), (before, +1)):
        ts = slip_times(side[:WINDOW_GAPS + 1] if direction < 0 else side[-WINDOW_GAPS - 1:])
        if ts.size < rules.min_events:
            continue
        period = median(np.diff(ts))
        if not period > 0:
            continue
        tol = min(rules.slot_tolerance_s, rules.period_tolerance * period)
        # half a period short of the other burst's edge
        start, limit = (t1, t0 + 0.5 * period) if direction < 0 else (t0, t1 - 0.5 * period)
        slots = _extend(start, period, direction, limit, times, weak, scores, rules,
                        to_limit=True)
        hits = sum(1 for _, c in slots if c >= 0)
        if hits < max(rules.min_events, rules.min_found_fraction * len(slots)):
            continue
        tail = _slots_chance(hits, len(slots), inside.size - hits, t1 - t0, tol) * 2
        if tail < best_tail:
            best, best_tail = (slots[::-1] if direction < 0 else slots), tail
    return best if best_tail <= PERIODICITY_CHANCE else None


def _peaks_between(weak_s: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """The gated peaks (times `weak_s`, sorted) strictly between `t0` and `t1`."""
    i, j = np.searchsorted(weak_s, [t0, t1], side="right")
    inside = weak_s[i:j]
    return inside[inside < t1]


def _slots_chance(hits: int, n_slots: int, n_off: int, span: float, tol: float) -> float:
    """The binomial tail of `hits` or more of `n_slots` slots (each ``2 tol`` wide) holding
    a peak, for peaks at random at the rate of the `n_off` peaks off them (one added) over
    the `span` outside the slots: how likely a grid's slots are hit by chance."""
    rate = (n_off + 1) / max(span - n_slots * 2 * tol, tol)
    return float(binom.sf(hits - 1, n_slots, -np.expm1(-2 * tol * rate)))
