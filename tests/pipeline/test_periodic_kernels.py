"""Vectorised parts of period-aware grouping equal the loops they replace, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from vag.pipeline.detect import _period_rules, _resolve
from vag.pipeline.detectors import periodic
from vag.pipeline.detectors.periodic import WINDOW_GAPS, harmonic_period, local_periods

RULES = _period_rules(_resolve("envelope", {}))


def _local_periods_loop(gaps: np.ndarray, rules) -> np.ndarray:
    """The original formulation: every window on its own."""
    out = np.full(gaps.size, np.nan)
    for i in range(gaps.size):
        window = gaps[max(0, i - WINDOW_GAPS):i + WINDOW_GAPS + 1]
        med = float(np.median(window))
        if np.mean(np.abs(window / med - 1.0) <= rules.period_tolerance) >= \
                rules.min_periodic_fraction:
            out[i] = med
            continue
        out[i] = harmonic_period(window, tolerance=rules.period_tolerance,
                                 max_multiple=rules.max_missed + 1,
                                 min_fraction=rules.min_periodic_fraction,
                                 min_period_s=rules.min_period_s)
    return out


def _train_gaps(rng: np.random.Generator, n: int) -> np.ndarray:
    """Gaps of a drifting train with missed slips (2 and 3 periods), jitter, and stretches
    of random gaps (no period)."""
    period = 0.009 * np.exp(np.cumsum(rng.normal(0, 0.02, n)))
    k = rng.choice([1, 1, 1, 1, 2, 3], n)
    gaps = k * period * (1 + rng.normal(0, 0.03, n))
    noisy = rng.random(n) < 0.2
    gaps[noisy] = rng.uniform(0.002, 0.05, noisy.sum())
    return np.round(gaps, 5)  # ties between gaps, as onsets on the sample grid give


@pytest.mark.parametrize("n", [0, 1, 2, 3, 8, 16, 17, 18, 34, 35, 200, 1000])
@pytest.mark.parametrize("seed", range(3))
def test_local_periods_equal_the_loop(n, seed):
    gaps = _train_gaps(np.random.default_rng(seed * 1000 + n), n)
    assert np.array_equal(local_periods(gaps, RULES), _local_periods_loop(gaps, RULES),
                          equal_nan=True)


@pytest.mark.parametrize("gaps", [np.full(40, 0.01), np.full(5, 0.01), np.full(20, 1e-3),
                                  np.array([0.01, 0.02, 0.03, 0.05, 0.08, 0.13, 0.21])])
def test_local_periods_constant_and_edge_cases(gaps):
    got = local_periods(gaps, RULES)
    assert np.array_equal(got, _local_periods_loop(gaps, RULES), equal_nan=True)
    if np.ptp(gaps) == 0:
        assert np.all(got == gaps[0])


def test_local_periods_rules_matter():
    """Other tolerances and fractions go through the same vectorised path."""
    gaps = _train_gaps(np.random.default_rng(5), 300)
    for tol, frac in [(0.05, 0.5), (0.2, 0.8), (0.12, 0.6)]:
        rules = periodic.PeriodRules(**{**RULES.__dict__, "period_tolerance": tol,
                                        "min_periodic_fraction": frac})
        assert np.array_equal(local_periods(gaps, rules), _local_periods_loop(gaps, rules),
                              equal_nan=True)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("params", [(0.1, 3, 0.6, 0.002), (0.05, 8, 0.5, 0.001),
                                    (0.2, 1, 0.3, 0.004), (0.12, 4, 0.05, 0.0)])
def test_harmonic_periods_equal_harmonic_period(seed, params):
    """The batched search equals `harmonic_period` row by row: windows of 1-17 gaps,
    NaN-padded on either side, some with no period, some whose gaps all fall below the
    shortest period; rows handled a few at a time and all at once."""
    tol, multiple, fraction, shortest = params
    rng = np.random.default_rng(seed)
    rows, sizes = [], []
    for _ in range(60):
        size = int(rng.integers(1, 2 * WINDOW_GAPS + 2))
        gaps = _train_gaps(rng, size) if rng.random() < 0.7 else rng.uniform(1e-4, 0.05, size)
        if rng.random() < 0.1:
            gaps = np.full(size, 0.0005)  # all below the shortest period
        pad = np.full(2 * WINDOW_GAPS + 1 - size, np.nan)
        rows.append(np.concatenate((pad, gaps) if rng.random() < 0.5 else (gaps, pad)))
        sizes.append(size)
    windows, sizes = np.array(rows), np.array(sizes)
    kwargs = {"tolerance": tol, "max_multiple": multiple, "min_fraction": fraction,
              "min_period_s": shortest}
    ref = [harmonic_period(w[~np.isnan(w)], **kwargs) for w in windows]
    for at_once in (1, 7, 256):
        got = periodic._harmonic_periods(windows, sizes, rows_at_once=at_once, **kwargs)
        assert np.array_equal(got, ref, equal_nan=True)
    assert np.isfinite(ref).sum() > 10
    assert fraction < 0.3 or np.isnan(ref).sum() > 3  # windows without a period too


def _burst_loop(rt, idx, k, fits, times, weak, scores, rules, *, regular):
    """The original `_burst`: one tuple per gap."""
    gaps = np.diff(rt)
    members, slots = [], []
    for i in range(gaps.size):
        members.append((float(rt[i]), int(idx[i])))
        if fits[i] and k[i] >= 2:
            fill = periodic._fill(rt[i], rt[i + 1], int(k[i]), times, weak, scores, rules)
            members += fill
            slots += fill
    members.append((float(rt[-1]), int(idx[-1])))
    found = sum(1 for _, c in slots if c >= 0)
    if found < rules.min_found_fraction * len(slots):
        if not regular:
            return [], False
        members = [m for m in members if m[1] >= 0]
        slots = []
    return members, (not regular) or bool(slots)


def _candidates(rng: np.random.Generator, n: int, weak_boost: float = RULES.gate + 1):
    """Candidate times (a train every ~9 ms, some slips weak, background peaks), scores,
    and the events (score above 5) among them; the weak slips score `weak_boost` + noise
    (above the gate by default: a burst's empty slots are found)."""
    train = np.round(np.cumsum(0.009 * (1 + rng.normal(0, 0.03, n))), 5)
    noise = np.round(rng.uniform(0, train[-1], n // 2), 5)
    times = np.sort(np.concatenate((train, noise)))
    boost = np.isin(times, train) * rng.choice([weak_boost, 8], times.size)
    scores = rng.normal(0, 1, times.size) + boost
    strong = np.flatnonzero(scores > 5)
    assert strong.size > 20
    return times, scores, strong


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("regular", [True, False])
def test_burst_equals_the_loop(seed, regular):
    rng = np.random.default_rng(seed)
    times, scores, strong = _candidates(rng, 300, RULES.gate + 1 if seed % 2 else 1.0)
    weak = np.flatnonzero(scores > RULES.gate)
    for size in (2, 3, 20, strong.size):
        idx = strong[:size]
        rt = times[idx]
        gaps = np.diff(rt)
        k = np.rint(gaps / 0.009).astype(int)
        fits = (k >= 1) & (k <= RULES.max_missed + 1) & (rng.random(gaps.size) < 0.9)
        got = periodic._burst(rt, idx, k, fits, times, weak, scores, RULES, regular=regular)
        ref = _burst_loop(rt, idx, k, fits, times, weak, scores, RULES, regular=regular)
        assert got == ref
        assert [type(t) for t, _ in got[0]] == [type(t) for t, _ in ref[0]]


def _assemble_loop(times, strong, bursts, counted):
    """The original `_assemble`: rows of Python tuples, sorted."""
    bursts, counted = periodic._merge(bursts, counted)
    rows, in_burst = [], set()
    for b, members in enumerate(bursts):
        for t, c in members:
            rows.append((t, c, b))
            if c >= 0:
                in_burst.add(c)
    rows += [(float(times[c]), int(c), -1) for c in strong if int(c) not in in_burst]
    rows.sort(key=lambda r: (r[0], r[1]))
    if not rows:
        empty = np.empty(0, dtype=np.int64)
        return periodic.TrackedEvents(np.empty(0), empty, empty.copy(), ())
    return periodic.TrackedEvents(np.array([r[0] for r in rows]),
                                  np.array([r[1] for r in rows], dtype=np.int64),
                                  np.array([r[2] for r in rows], dtype=np.int64),
                                  tuple(counted))


@pytest.mark.parametrize("seed", range(6))
def test_assemble_equals_the_loop(seed):
    rng = np.random.default_rng(seed)
    times, _, strong = _candidates(rng, 200)
    cases = [([], []), ([[(float(times[strong[0]]), int(strong[0]))]], ["events"])]
    bursts, counted = [], []
    for _ in range(rng.integers(1, 6)):  # overlapping bursts, inferred slips, equal times
        pick = np.sort(rng.choice(times.size, rng.integers(3, 40), replace=False))
        members = [(float(times[c]), int(c)) for c in pick]
        members += [(float(t), -1) for t in np.round(rng.uniform(0, times[-1], 5), 4)]
        members += [(members[0][0], -1)]
        bursts.append(members)
        counted.append(str(rng.choice(["events", "period", "periodicity"])))
    cases.append((bursts, counted))
    for bursts, counted in cases:
        for s in (strong, strong[:0]):
            got = periodic._assemble(times, s, [list(m) for m in bursts], list(counted))
            ref = _assemble_loop(times, s, [list(m) for m in bursts], list(counted))
            for name in ("times_s", "candidate", "burst_ids"):
                a, b = getattr(got, name), getattr(ref, name)
                assert a.dtype == b.dtype and np.array_equal(a, b), name
            assert got.counted_by == ref.counted_by


def _periodicity_bursts_loop(times, seeds, weak, scores, rules, covered):
    """The original `_periodicity_bursts`: the frames tested one by one."""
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
    for a, i, j in zip(starts, lo, hi, strict=True):
        if j - i < rules.periodicity_min_events or np.any((span_lo <= a)
                                                          & (span_hi >= a + win)):
            continue
        period, share = periodic._frame_period(wt[i:j], rules)
        if share >= rules.periodicity_min_fraction:
            frames.append((float(a), float(a + win), period))
    stretches: list[list[tuple[float, float, float]]] = []
    for f in frames:
        if stretches and f[0] <= stretches[-1][-1][1] and abs(
                f[2] / stretches[-1][-1][2] - 1) <= 2 * rules.period_tolerance:
            stretches[-1].append(f)
        else:
            stretches.append([f])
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
        d = np.abs(t[:, None] - t[None, :])
        tol = np.minimum(rules.slot_tolerance_s, rules.period_tolerance * local)
        on = (np.abs(d - local[:, None]) <= tol[:, None]).any(axis=1)
        idx, t, local = idx[on], t[on], local[on]
        if idx.size < rules.min_events:
            continue
        members: list[tuple[float, int]] = []
        for n in range(idx.size - 1):
            members.append((float(t[n]), int(idx[n])))
            ratio = (t[n + 1] - t[n]) / (0.5 * (local[n] + local[n + 1]))
            k = round(ratio)
            # only a gap of whole periods holds missed slips (others are left as they are)
            if 2 <= k <= rules.max_missed + 1 and abs(ratio - k) <= rules.period_tolerance:
                members += periodic._fill(t[n], t[n + 1], k, times, weak, scores, rules)
        members.append((float(t[-1]), int(idx[-1])))
        # the share of found slips over the whole grid (issue 13: `_stretch_slips`)
        found = sum(1 for _, c in members if c >= 0)
        if found < rules.min_found_fraction * len(members):
            continue
        out.append(members)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_periodicity_bursts_equal_the_loop(seed):
    rng = np.random.default_rng(seed)
    times, scores, _ = _candidates(rng, 600, RULES.gate + 1 if seed % 2 else 1.0)
    seeds = np.flatnonzero(scores > RULES.periodicity_gate)
    weak = np.flatnonzero(scores > RULES.gate)
    spans = np.sort(rng.uniform(times[0], times[-1], (3, 2)), axis=1)
    for covered in ([], [tuple(s) for s in spans], [(times[0], times[-1])]):
        got = periodic._periodicity_bursts(times, seeds, weak, scores, RULES, covered)
        ref = _periodicity_bursts_loop(times, seeds, weak, scores, RULES, covered)
        # the seeds' stretches first; those going on from them and from `covered` on the
        # gated peaks (`_anchored_stretches`) only add to them
        assert got[:len(ref)] == ref
        if seed == 0 and not covered:
            assert got  # the train is found
