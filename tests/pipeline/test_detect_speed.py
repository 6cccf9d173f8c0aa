"""Routines made cheaper for speed (issue 16) give the numbers of what they replaced, bit
for bit: each against the plain form it replaced, written out here."""

from __future__ import annotations

import itertools
import random
import warnings

import numpy as np
import pytest

from vag.pipeline.detect import _period_rules, _resolve
from vag.pipeline.detectors import periodic
from vag.pipeline.detectors._engine import _peak_abs


@pytest.mark.parametrize("x", [np.zeros(0), np.zeros(5), -np.zeros(5), np.array([-0.0, 0.0]),
                               np.array([0.0, -0.0]), np.array([np.nan, 1.0]),
                               np.array([1.0, np.nan]), np.array([-3.0, -1.0]),
                               np.array([np.inf, -np.inf]), np.array([-np.inf])])
def test_peak_abs_special_values(x):
    want = float(np.max(np.abs(x))) if x.size else 0.0
    got = _peak_abs(x)
    assert np.array_equal(want, got, equal_nan=True)
    assert np.signbit(want) == np.signbit(got)  # not -0.0 for a silent block


def test_peak_abs_random():
    rng = np.random.default_rng(0)
    for _ in range(300):
        x = rng.standard_normal(int(rng.integers(1, 400))) * np.exp(rng.normal(0, 5))
        assert _peak_abs(x) == float(np.max(np.abs(x)))


def _merge_plain(bursts, counted):
    """`periodic._merge` as it was (its reference)."""
    merged = []
    order = sorted(range(len(bursts)), key=lambda n: min(t for t, _ in bursts[n]))
    for n in order:
        members, flag = bursts[n], counted[n]
        keyed = {(c if c >= 0 else ("inf", round(t, 6))): (t, c) for t, c in members}
        t_lo = min(t for t, _ in members)
        if merged and t_lo <= max(t for t, _ in merged[-1][0].values()):
            prev, prev_flag = merged[-1]
            prev.update(keyed)
            merged[-1] = (prev, max(prev_flag, flag, key=periodic._RANK.get))
        else:
            merged.append((keyed, flag))
    return [sorted(k.values()) for k, _ in merged], [f for _, f in merged]


@pytest.mark.parametrize("seed", range(300))
def test_merge_equals_the_plain_form(seed):
    """Overlapping bursts, found slips shared, inferred ones within 1e-6 s of each other
    (one key), equal start times; bursts whose candidates increase with time as a train's
    do (`periodic._distinct`: kept as they are), a slip twice in some."""
    r = random.Random(seed)
    bursts = []
    for _ in range(r.randint(1, 7)):
        t0 = r.choice([0.0, 1.0, r.uniform(0, 3)])
        rising = r.random() < 0.5  # (candidate 100 t0 + i, or any)
        bursts.append([(round(t0 + 0.01 * i, 6) + r.choice([0.0, 1e-7, 3e-7])
                        if r.random() < 0.3 else t0 + 0.01 * i,
                        r.choice([-1, int(100 * t0) + i if rising else r.randint(0, 60)]))
                       for i in range(r.randint(1, 40))])
        if r.random() < 0.2:
            bursts[-1].append(bursts[-1][0])
    counted = [r.choice(["events", "period", "periodicity"]) for _ in bursts]
    assert periodic._merge(bursts, counted) == _merge_plain(bursts, counted)


def _harmonic_period_before(gaps, *, tolerance, max_multiple, min_fraction, min_period_s):
    """`periodic.harmonic_period` as it was (np.unique, the mean and np.median)."""
    gaps = np.asarray(gaps, dtype=float)
    if gaps.size == 0:
        return float("nan")
    cand = (gaps[:, None] / np.arange(1, max_multiple + 1)[None, :]).ravel()
    cand = np.unique(cand[cand >= min_period_s])
    if cand.size == 0:
        return float("nan")
    ratio = gaps[None, :] / cand[:, None]
    k = np.rint(ratio)
    ok = (k >= 1) & (k <= max_multiple) & (np.abs(ratio - k) <= tolerance)
    frac = ok.mean(axis=1)
    best = float(frac.max())
    if best < min_fraction:
        return float("nan")
    good = np.flatnonzero(frac >= best - periodic.OCTAVE_SLACK)
    j = good[-1]
    return float(np.median(gaps[ok[j]] / k[j, ok[j]]))


def _fitted_grid_before(t, weak_s, rules, *, period=None):
    """`periodic._fitted_grid` as it was (every numbering in numpy arrays)."""
    ts = np.asarray(t, dtype=float)
    gaps = np.diff(ts)
    p = period if period is not None else _harmonic_period_before(
        gaps, tolerance=rules.period_tolerance, max_multiple=rules.max_missed + 1,
        min_fraction=rules.min_periodic_fraction, min_period_s=rules.min_period_s)
    fit = (p, ts[0], ts[-1], np.nan) if ts.size else (p, np.nan, np.nan, np.nan)
    for _ in range(2):
        if not np.isfinite(p):
            return np.nan, np.nan, np.nan, np.nan
        q = p
        for _ in range(2):
            r = gaps / q
            n = periodic._slot_numbers(r)
            seg = np.concatenate(([0], np.cumsum((np.rint(r) < 1)
                                                 | (np.abs(r - np.rint(r)) > periodic.OFF_GRID))))
            if seg[-1] == 0 or n[-1] < 2:
                break
            phase, end, q, half = periodic._piecewise_grid(ts, n, seg)
            if not np.isfinite(q):
                return fit
        if n[-1] < 2:
            return fit
        if seg[-1] == 0:
            dn = n - n.mean()
            slope = float(dn @ (ts - ts.mean()) / (dn @ dn))
            phase = float(ts.mean() - slope * n.mean())
            end = phase + slope * n[-1]
            half = phase + (np.arange(n[-1]) + 0.5) * slope
        else:
            slope = q
        w = min(rules.slot_tolerance_s, rules.period_tolerance * slope / 2)
        share = (float(np.mean(periodic._held(weak_s, half, w)))
                 if weak_s.size and half.size else 0.0)
        fit = (float(slope), float(phase), float(end), share)
        if share < rules.min_found_fraction or slope / 2 < rules.min_period_s:
            return fit
        p = slope / 2
    return float(p), fit[1], fit[2], np.nan


def _train_ends(rng):
    """Found slips of a train's end as `_join` and `_off_grid_ends` fit them: 0-20 slips,
    jittered, slots missed (gaps of 1-8 periods), a gap off the grid (two stretches), a
    twin slip, times on a 2 kHz or 20 kHz grid (ties) or not, anywhere in an hour; and the
    gated candidates around them (a train's other slips half-way or not: the octave)."""
    n = int(rng.choice([0, 1, 2, 3, 4, 5, 9, 9, 9, 12, 20]))
    period = rng.uniform(0.003, 0.05)
    slots = np.cumsum(rng.choice([1, 1, 1, 2, 3, 8], n, p=[.5, .1, .1, .1, .1, .1]))
    t = rng.uniform(0, 3600) + slots * period + rng.normal(0, rng.choice([0, 0.02, 0.1]) * period,
                                                           n)
    if n > 3 and rng.random() < 0.3:
        t[n // 2:] += rng.uniform(0.2, 0.8) * period  # a gap off the grid
    if n > 3 and rng.random() < 0.1:
        t[2] = t[1]  # a twin
    grid = rng.choice([0, 2000, 20_000])
    t = np.sort(np.round(t * grid) / grid if grid else t)
    half = t[:-1] + np.diff(t) / 2 if rng.random() < 0.5 else np.empty(0)
    weak = np.sort(np.concatenate((t, half, rng.uniform(t.min(initial=0) - 1,
                                                        t.max(initial=0) + 1, 30))))
    return t, weak[rng.random(weak.size) < rng.choice([0.3, 1.0])]


@pytest.mark.parametrize("seed", range(16))
def test_harmonic_period_and_fitted_grid_equal_what_they_replace(seed):
    """`harmonic_period` (repeated candidates kept, the median of floats) and
    `_fitted_grid` (a train's gaps numbered in Python where every one is whole), bit for
    bit against the code they replace, on train ends, plain gaps with NaN and zeros, and
    periods given (NaN, zero, the train's, its half)."""
    rng = np.random.default_rng(seed)
    rules = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    kw = {"tolerance": rules.period_tolerance, "max_multiple": rules.max_missed + 1,
          "min_fraction": rules.min_periodic_fraction, "min_period_s": rules.min_period_s}
    as_bytes = lambda v: np.float64(v).tobytes()  # noqa: E731
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (NaN gaps, a zero period: as before)
        for _ in range(150):
            t, weak_s = _train_ends(rng)
            gaps = np.diff(t)
            for g in (gaps, np.where(rng.random(gaps.size) < 0.1, np.nan, gaps),
                      np.round(rng.uniform(0, 0.03, int(rng.integers(1, 18))), 4)):
                for params in (kw, {**kw, "tolerance": 0.05, "max_multiple": 3},
                               {**kw, "min_fraction": 0.0}):
                    assert (as_bytes(periodic.harmonic_period(g, **params))
                            == as_bytes(_harmonic_period_before(g, **params)))
            p = _harmonic_period_before(gaps, **kw)
            for period in (None, None, np.nan, 0.0, p, p / 2, np.float64(p)):
                for times in (t, t.tolist()):
                    try:
                        want = _fitted_grid_before(times, weak_s, rules, period=period)
                    except ValueError:  # (a zero period: slots without end, as before)
                        with pytest.raises(ValueError):
                            periodic._fitted_grid(times, weak_s, rules, period=period)
                        continue
                    got = periodic._fitted_grid(times, weak_s, rules, period=period)
                    assert [type(x) for x in got] == [type(x) for x in want]
                    assert [as_bytes(x) for x in got] == [as_bytes(x) for x in want]


def _on_grid_before(members, rules):
    """`periodic._on_grid` as it was (list comprehensions, no memo)."""
    members = sorted(members)
    for _ in range(3):
        if len(members) < 3:
            return members, None
        t = np.array([m[0] for m in members])
        gaps = np.diff(t)
        period = periodic.local_periods(gaps, rules)
        p = np.sqrt(period[:-1] * period[1:])
        with np.errstate(invalid="ignore"):
            a, b = gaps[:-1] / p, gaps[1:] / p
        off = lambda r: np.abs(r - np.rint(r)) > periodic.OFF_GRID  # noqa: E731
        whole = np.abs(a + b - 1) <= rules.period_tolerance
        found = np.array([m[1] >= 0 for m in members[1:-1]])
        drop = np.flatnonzero(found & off(a) & off(b) & whole & np.isfinite(p)) + 1
        if drop.size == 0:
            return members, period
        drop = drop[np.concatenate(([True], np.diff(drop) > 1))]
        gone = set(drop.tolist())
        members = [m for n, m in enumerate(members) if n not in gone]
    return members, None


def _clicked_train(rng):
    """A train's slips (found, some inferred) with clicks inside (one or two between two
    slips: `_on_grid` drops them, a neighbour back on the grid after), jitter, slips
    missed, a step of period, unsorted; 0-300 slips at distinct times."""
    n = int(rng.choice([0, 1, 2, 3, 5, 20, 60, 300]))
    period = rng.uniform(0.004, 0.03)
    t = np.cumsum(period * np.where(rng.random(n) < 0.1, 2, 1)
                  * (1 + rng.normal(0, 0.03, n)) * np.where(np.arange(n) > n // 2,
                                                             rng.choice([1, 0.6]), 1))
    clicks = t[rng.integers(0, max(n, 1), int(rng.integers(0, 6)))] + rng.uniform(
        0.3, 0.7) * period if n else np.empty(0)
    times = np.unique(np.round(np.concatenate((t, clicks, clicks[:1] + 0.1 * period)), 5))
    cands = rng.permutation(times.size)
    cands[rng.random(times.size) < 0.1] = -1
    members = list(zip(times.tolist(), cands.tolist(), strict=True))
    rng.shuffle(members)
    return members


def _bursts_of_run_before(idx, times, weak, scores, rules):
    """`periodic._bursts_of_run` as it was (no memo, `np.nan_to_num` of the ratios twice)."""
    rt = times[idx]
    gaps = np.diff(rt)
    period = periodic.local_periods(gaps, rules)
    with np.errstate(invalid="ignore"):
        ratio = gaps / period
    k = np.rint(np.nan_to_num(ratio, nan=0.0)).astype(int)
    fits = (k >= 1) & (k <= rules.max_missed + 1) & (np.abs(np.nan_to_num(ratio) - k)
                                                    <= rules.period_tolerance)
    if periodic.irregularity(rt) <= rules.max_irregularity:
        members = periodic._burst(rt, idx, k, fits, times, weak, scores, rules, regular=True)
        return [members] if members[0] else []
    if np.mean(fits) < rules.min_periodic_fraction:
        return []
    out = []
    last_b, last_p = -1, np.nan
    cut = np.concatenate(([0], np.flatnonzero(~fits) + 1, [idx.size]))
    for a, b in itertools.pairwise(cut):
        if b - a < rules.min_events:
            continue
        members, flag = periodic._burst(rt[a:b], idx[a:b], k[a:b - 1], fits[a:b - 1], times,
                                        weak, scores, rules, regular=False)
        if not members:
            continue
        p = periodic.median(gaps[a:b - 1] / k[a:b - 1])
        n = (periodic._whole_periods(rt[a] - rt[last_b - 1], last_p, p, rules)
             if last_b > 0 else 0)
        if n:
            bridge = periodic._fill(rt[last_b - 1], rt[a], n, times, weak, scores, rules)
            out[-1] = (out[-1][0] + bridge + members, True)
        else:
            out.append((members, flag))
        last_b, last_p = b, p
    return out


@pytest.mark.parametrize("seed", range(30))
def test_on_grid_and_bursts_of_run_with_the_periods_memo_equal_what_they_replace(seed):
    """`_on_grid` (slip arrays, local periods through `_local_periods`) equals its old form
    with and without a memo, also when the memo holds the periods of `_bursts_of_run`'s
    gaps; `_bursts_of_run` equals its old form, with a memo as without; a memo's periods
    are read-only."""
    rng = np.random.default_rng(seed)
    rules = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    memo: dict = {}
    for _ in range(20):
        members = _clicked_train(rng)
        want = _on_grid_before(members, rules)
        for m in (None, memo, memo):  # (the second time from the memo)
            got = periodic._on_grid(members, rules, memo=m)
            assert got[0] == want[0]
            assert (got[1] is None) == (want[1] is None)
            if want[1] is not None:
                assert got[1].tobytes() == want[1].tobytes()
                if m is not None:
                    assert not got[1].flags.writeable
        times = np.sort(np.array([t for t, _ in members]))
        if times.size < 2:
            continue
        scores = rng.uniform(rules.gate, 12, times.size)
        weak = np.flatnonzero(scores > rules.gate)
        idx = np.arange(times.size)
        plain = periodic._bursts_of_run(idx, times, weak, scores, rules)
        assert plain == _bursts_of_run_before(idx, times, weak, scores, rules)
        assert periodic._bursts_of_run(idx, times, weak, scores, rules, memo=memo) == plain
        assert periodic._bursts_of_run(idx, times, weak, scores, rules, memo=memo) == plain


def _stretch_slips_before(stretches, times, seeds, weak, scores, rules, *, gated=False):
    """`periodic._stretch_slips` as it was (a loop over the slips in numpy scalars)."""
    wt = times[seeds]
    out = []
    for st in stretches:
        a, b = st[0][0], st[-1][1]
        i, j = np.searchsorted(wt, [a, b])
        idx = seeds[i:j]
        t = times[idx]
        centres = np.array([0.5 * (f[0] + f[1]) for f in st])
        local = np.interp(t, centres, [f[2] for f in st])
        tol = np.minimum(rules.slot_tolerance_s, rules.period_tolerance * local)
        on = periodic._has_neighbour(t, local, tol)
        idx, t, local = idx[on], t[on], local[on]
        if gated:
            tol = tol[on]
            phase = periodic._in_phase(t, local)
            idx, t, local, tol = idx[phase], t[phase], local[phase], tol[phase]
            keep = periodic._chained_ends(t, local, tol)
            idx, t, local = idx[keep], t[keep], local[keep]
        if idx.size < rules.min_events:
            continue
        members = []
        for n in range(idx.size - 1):
            members.append((float(t[n]), int(idx[n])))
            ratio = (t[n + 1] - t[n]) / (0.5 * (local[n] + local[n + 1]))
            k = round(ratio)
            if 2 <= k <= rules.max_missed + 1 and abs(ratio - k) <= rules.period_tolerance:
                members += periodic._fill(t[n], t[n + 1], k, times, weak, scores, rules)
        members.append((float(t[-1]), int(idx[-1])))
        found = sum(1 for _, c in members if c >= 0)
        if found < rules.min_found_fraction * len(members):
            continue
        out.append(members)
    return out


@pytest.mark.parametrize("seed", range(12))
def test_stretch_slips_equal_what_they_replace(seed):
    """`_stretch_slips` (the gaps with missed slips found in numpy, the fills as before)
    equals its old form, the types of every slip's time and candidate too: trains with
    missed slips (some slots holding weaker peaks), background, frames of one period or a
    drifting one, seeds and gated peaks."""
    rng = np.random.default_rng(seed)
    rules = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    win = rules.periodicity_window_s
    for _ in range(10):
        period = rng.uniform(0.005, 0.03)
        start = rng.uniform(0, 5)
        n = int(rng.integers(5, 80))
        train = start + np.cumsum(period * (1 + rng.normal(0, 0.02, n)))
        times = np.unique(np.round(np.concatenate(
            (train, rng.uniform(start - 0.5, train[-1] + 0.5, int(rng.integers(0, 200))))),
            rng.choice([4, 5, 6])))
        scores = rng.uniform(0, 10, times.size)
        scores[np.isin(times, np.round(train, 6))] += rng.uniform(0, 5)
        weak = np.flatnonzero(scores > rules.gate)
        seeds = np.flatnonzero(scores > rules.periodicity_gate)
        frames, a = [], start
        while a < train[-1]:
            frames.append((a, a + win, period * rng.choice([1.0, 1.0, 1.02, 0.98, 2.0])))
            a += win / 2
        stretches = [frames[i:i + int(rng.integers(1, 4))]
                     for i in range(0, len(frames), 3)]
        for gated, pool in ((False, seeds), (True, weak)):
            got = periodic._stretch_slips(stretches, times, pool, weak, scores, rules,
                                          gated=gated)
            want = _stretch_slips_before(stretches, times, pool, weak, scores, rules,
                                         gated=gated)
            assert got == want
            assert ([[(type(x), type(c)) for x, c in m] for m in got]
                    == [[(type(x), type(c)) for x, c in m] for m in want])


def _split_off_period_before(members, rules):
    """`periodic._split_off_period` as it was (the times by a list comprehension)."""
    if len(members) < 4:
        return [members]
    t = np.array([m[0] for m in members])
    gaps = np.diff(t)
    pad = np.full(periodic.WINDOW_GAPS, np.nan)
    windows = np.lib.stride_tricks.sliding_window_view(np.concatenate((pad, gaps, pad)),
                                                       2 * periodic.WINDOW_GAPS + 1)
    ratio = gaps / np.nanmedian(windows, axis=1)
    k = np.rint(ratio)
    ok = (k >= 1) & (k <= rules.max_missed + 1) & (np.abs(ratio - k) <= periodic.OFF_GRID)
    cut = np.concatenate(([0], np.flatnonzero(~ok) + 1, [len(members)]))
    return [members[a:b] for a, b in itertools.pairwise(cut) if b > a]


def _tidy_one_before(members, times, weak, weak_s, scores, rules, *, split):
    """`periodic._tidy_one` as it was: each step reads the slips from its list."""
    members, period = periodic._on_grid(members, rules)
    members = periodic._off_grid_runs(members, times, weak, scores, rules, period=period)
    members = periodic._shifted_runs(members, times, weak, scores, rules)
    pieces = _split_off_period_before(members, rules) if split else [members]
    pieces = [periodic._off_grid_ends(q, weak_s, rules) for piece in pieces
              for q in periodic._refit_inferred(piece, times, weak, weak_s, scores, rules)]
    trimmed = (periodic._trim(piece, scores, rules) for piece in pieces)
    return [piece for piece in trimmed if len(piece) >= rules.min_events]


def _untidy_burst(rng):
    """A burst as the clean-up gets it, with what each step takes out or cuts: a train
    (period stepping halfway or not) with slots missed, some inferred (on its grid or on
    half of it), clicks (one to three between two slips), a group off the grid before or
    after it, weak slips at its ends, ties on a 20 kHz grid; in order or not. Returns the
    members, the candidates' times and scores."""
    n = int(rng.choice([2, 4, 6, 12, 20, 40, 120]))
    period = rng.uniform(0.005, 0.03)
    steps = np.where(np.arange(n) > n // 2, rng.choice([1.0, 1.0, 0.55, 2.0]), 1.0)
    gaps = period * steps * rng.choice([1, 1, 1, 1, 2, 3], n) * (1 + rng.normal(0, 0.02, n))
    t = rng.uniform(0, 100) + np.cumsum(gaps)
    clicks = ([0.4], [0.3, 0.6], [0.25, 0.5, 0.7])
    extra = [t[i] + f * period for i in rng.integers(0, n, int(rng.integers(0, 4)))
             for f in clicks[int(rng.integers(0, 3))]]
    ends = [t[0] - (rng.uniform(3, 5) + np.arange(int(rng.integers(2, 5)))) * period,
            t[-1] + (rng.uniform(3, 5) + np.arange(int(rng.integers(2, 5)))) * period]
    found = np.round(np.concatenate((t, *ends[:int(rng.integers(0, 3))], extra)), 5)
    background = np.round(rng.uniform(found.min() - 1, found.max() + 1, 300), 5)
    times = np.unique(np.concatenate((found, background)))
    scores = rng.uniform(0, 9, times.size)
    scores[np.isin(times, found)] = rng.uniform(5, 14, np.isin(times, found).sum())
    cand = np.searchsorted(times, found)
    members = [(float(times[c]), int(c)) for c in cand]
    for i in rng.integers(0, len(members), int(rng.integers(0, max(2, n // 4)))):
        if rng.random() < 0.5:  # an inferred slip instead of a found one
            members[i] = (members[i][0] + float(rng.choice([0.0, 1e-4])), -1)
        else:  # an inferred one half-way to the next slip
            members.append((members[i][0] + 0.5 * period, -1))
    if rng.random() < 0.5:
        rng.shuffle(members)
    else:
        members.sort()
    return members, times, scores


@pytest.mark.parametrize("seed", range(20))
def test_tidy_one_with_slip_arrays_equals_the_steps_alone(seed):
    """`_tidy_one` handing the slips' arrays from step to step (`_on_grid_slips`,
    `_off_grid_runs`, `_split_off_period`, `_refit_inferred`, `_off_grid_ends`, `_trim`
    with `slips`) equals the steps each reading its own list, with and without a memo;
    `_split_off_period` equals its old form; `_in_order` is ``sorted(m) == m``."""
    rng = np.random.default_rng(seed)
    rules = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    for _ in range(25):
        members, times, scores = _untidy_burst(rng)
        weak = np.flatnonzero(scores > rules.gate)
        weak_s = times[weak]
        arrays = (periodic.slip_times(members), periodic.slip_candidates(members))
        assert periodic._in_order(*arrays) == (sorted(members) == members)
        for split in (True, False):
            want = _tidy_one_before(members, times, weak, weak_s, scores, rules, split=split)
            for memo in (None, {}):
                got = periodic._tidy_one(members, times, weak, weak_s, scores, rules,
                                         split=split, memo=memo, slips=arrays)
                assert got == want
                assert ([[(type(x), type(c)) for x, c in q] for q in got]
                        == [[(type(x), type(c)) for x, c in q] for q in want])
        ordered = sorted(members)
        both = (periodic.slip_times(ordered), periodic.slip_candidates(ordered))
        for given in (None, both):
            assert (periodic._split_off_period(ordered, rules, slips=given)
                    == _split_off_period_before(ordered, rules))
    ties = [(1.0, 3), (1.0, 2), (-0.0, 1), (0.0, 0), (0.0, 0), (2.0, -1)]
    for _ in range(200):
        m = [ties[i] for i in rng.integers(0, len(ties), int(rng.integers(0, 6)))]
        assert periodic._in_order(periodic.slip_times(m), periodic.slip_candidates(m)) == (
            sorted(m) == m)


def _period_weight_before(t, period):
    """`periodic._period_weight` as it was (the slot numbers in numpy)."""
    ts = np.asarray(t, dtype=float)
    if ts.size < 2 or not np.isfinite(period) or period <= 0:
        return 0.0
    n = periodic._slot_numbers(np.diff(ts) / period)
    return float(np.sum((n - n.mean()) ** 2))


@pytest.mark.parametrize("seed", range(6))
def test_period_weight_equals_what_it_replaces(seed):
    """`_period_weight` (the slot numbers as Python ints) bit for bit as before: train ends
    of 0-20 slips, lists and arrays, a NaN or infinite time, periods NaN, zero, the
    train's and far off it."""
    rng = np.random.default_rng(seed)
    for _ in range(300):
        t, _ = _train_ends(rng)
        if t.size > 2 and rng.random() < 0.1:
            t[int(rng.integers(0, t.size))] = rng.choice([np.nan, np.inf])
        with np.errstate(all="ignore"):
            p = float(np.median(np.diff(t))) if t.size > 1 else 0.01
        for period in (np.nan, 0.0, p, p * rng.uniform(0.3, 3), 1e-9):
            for times in (t, t.tolist()):
                with np.errstate(all="ignore"):
                    got = periodic._period_weight(times, period)
                    want = _period_weight_before(times, period)
                assert np.float64(got).tobytes() == np.float64(want).tobytes()
