"""Routines made cheaper for speed (issue 16) give the numbers of what they replaced, bit
for bit: each against the plain form it replaced, written out here."""

from __future__ import annotations

import itertools
import random
import warnings

import numpy as np
import pytest

from vag.pipeline.detect import _period_rules, _resolve
from vag.pipeline.detectors import _chirp, _engine, _running, periodic
from vag.pipeline.detectors._engine import _peak_abs
from vag.pipeline.detectors.bursts import nanmedian_rows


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
    trimmed = (periodic._trim(piece, scores, rules, groups=not split) for piece in pieces)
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


def _lag_shares_plain(t, rules):
    """`periodic._lag_shares` as it was (one frame: every candidate against every lag)."""
    n = t.size
    lags = periodic._next_lags(t)
    limit = rules.periodicity_window_s / 2
    cand = lags[(lags >= rules.min_period_s) & (lags <= limit)]
    step = 0.25 * rules.slot_tolerance_s
    cand = np.sort(np.rint(cand / step))
    if cand.size == 0:
        return cand, cand, lags, np.zeros((0, n, 8), dtype=bool)
    cand = cand[np.concatenate(([True], cand[1:] != cand[:-1]))] * step
    tol = np.minimum(rules.slot_tolerance_s, rules.period_tolerance * cand)
    hit = lags - cand[:, None, None]
    hit = np.abs(hit, out=hit) <= tol[:, None, None]
    eligible = t <= (t[-1] - cand + tol)[:, None]
    n_eligible = np.add.reduce(eligible, axis=1)
    share = (np.add.reduce((hit.view(np.uint64)[:, :, 0] != 0) & eligible, axis=1)
             / np.maximum(n_eligible, 1))
    share[n_eligible < rules.periodicity_min_events // 2] = 0.0
    return cand, share, lags, hit


def _frame_period_plain(t, rules, *, gated):
    """`periodic._frame_period` (`gated`: `_gated_frame_period`) as it was, one frame."""
    cand, share, lags, hit = _lag_shares_plain(t, rules)
    if cand.size == 0:
        return float("nan"), 0.0
    if gated:
        ok = np.flatnonzero(share >= rules.periodicity_min_fraction)
        j = int(ok[0]) if ok.size else int(np.argmax(share))
    else:
        best = float(share[int(np.argmax(share))])
        j = int(np.flatnonzero(share >= best - periodic.OCTAVE_SLACK)[0])
    lag = lags[hit[j]]
    return periodic.median(lag) if lag.size else float(cand[j]), float(share[j])


def _peak_stream(rng):
    """Gated peak times of a stream: trains (jittered, drifting, slips missed, echoes 0.3
    periods on), background of any density, on a 2 kHz or 20 kHz grid (ties, lags on the
    tolerance's grid) or not, anywhere in an hour."""
    start = rng.uniform(0, 3600)
    parts = [start + rng.uniform(0, 3, int(rng.choice([0, 5, 40, 300])))]
    for _ in range(int(rng.integers(0, 4))):
        period = rng.uniform(0.003, 0.06)
        n = int(rng.integers(2, 120))
        train = start + rng.uniform(0, 2) + np.cumsum(
            period * np.exp(np.cumsum(rng.normal(0, 0.01, n))) * (1 + rng.normal(0, 0.02, n)))
        train = train[rng.random(n) > rng.uniform(0, 0.6)]
        echo = train[rng.random(train.size) < 0.2] + 0.3 * period
        parts += [train, echo]
    grid = rng.choice([0, 2000, 20_000])
    t = np.sort(np.concatenate(parts))
    return np.round(t * grid) / grid if grid else t


def _rules_variants(rules):
    return [rules, periodic.PeriodRules(**{**rules.__dict__, "min_period_s": 0.0,
                                           "periodicity_min_events": 0}),
            periodic.PeriodRules(**{**rules.__dict__, "slot_tolerance_s": 0.0005,
                                    "period_tolerance": 0.05, "periodicity_window_s": 0.1,
                                    "periodicity_min_fraction": 0.3})]


@pytest.mark.parametrize("seed", range(12))
def test_frame_periods_equal_one_frame_at_a_time(seed, monkeypatch):
    """`_frame_periods` of many frames at once (only the lags near each candidate
    compared) equals the old one-frame search of each, gated or not: frames of a stream as
    the periodicity and the walks take them (half overlapping, an anchor's edge), empty,
    of one peak, random bounds, a few frames at a time or one."""
    rng = np.random.default_rng(seed)
    base = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    as_bytes = lambda pairs: [np.float64(x).tobytes() for p in pairs for x in p]  # noqa: E731
    for _ in range(6):
        t = _peak_stream(rng)
        for rules in _rules_variants(base):
            win = rules.periodicity_window_s
            starts = np.arange(t[0], t[-1], win / 2) if t.size else np.empty(0)
            lo = np.searchsorted(t, starts)
            hi = np.searchsorted(t, starts + win)
            extra = rng.integers(0, t.size + 1, (2, 20))
            lo, hi = (np.concatenate((lo, extra.min(axis=0), [0, t.size, 0], lo[:3] + 1)),
                      np.concatenate((hi, extra.max(axis=0), [0, t.size, min(1, t.size)],
                                      lo[:3])))  # (the last: bounds reversed, empty)
            for gated in (True, False):
                want = [_frame_period_plain(t[a:b], rules, gated=gated)
                        for a, b in zip(lo.tolist(), hi.tolist(), strict=True)]
                got = periodic._frame_periods(t, lo, hi, rules, gated=gated)
                assert as_bytes(got) == as_bytes(want)
                assert all(type(x) is float for p in got for x in p)
                with monkeypatch.context() as m:
                    m.setattr(periodic, "LAGS_AT_ONCE", int(rng.choice([1, 500])))
                    assert as_bytes(periodic._frame_periods(t, lo, hi, rules,
                                                            gated=gated)) == as_bytes(want)


def _gated_period_plain(t, prev, rules):
    """`periodic._gated_period` as it was (the lag search made there)."""
    if not prev > 0:
        period, share = _frame_period_plain(t, rules, gated=True)
        n_lags = None
    else:
        period, share = periodic._share_at(t, prev, rules)
        n_lags = 1.0
    if share < rules.periodicity_min_fraction or not periodic._beyond_chance(
            t, period, share, rules, n_lags=n_lags):
        return float("nan")
    return period


def _anchored_stretches_plain(gated_s, rules, anchors):
    """`periodic._anchored_stretches` as it was (each lag search where the walk needs it),
    with the two frames' measure where one frame shows no period (`periodic._two_frames`
    itself: its searches are made where a walk reaches them, in both)."""
    win = rules.periodicity_window_s
    hop = win / 2
    if gated_s.size < rules.periodicity_min_events or not anchors:
        return []
    starts = np.arange(gated_s[0], gated_s[-1], hop)
    n_gated = (np.searchsorted(gated_s, starts + win) - np.searchsorted(gated_s, starts))
    lo_a = np.sort(np.array([a for a, _ in anchors]))
    hi_a = np.sort(np.array([b for _, b in anchors]))
    overlap = (np.searchsorted(lo_a, starts + win, side="right")
               - np.searchsorted(hi_a, starts, side="left")) > 0
    enough = n_gated >= rules.periodicity_min_events // 2
    taken, failed, out = set(), set(), []
    for a, b in sorted(anchors):
        first = int(np.searchsorted(starts, b, side="right"))
        last = int(np.searchsorted(starts + win, a, side="left")) - 1
        for n0, step, edge in ((first, 1, b), (last, -1, a)):
            if (not (0 <= n0 < starts.size) or overlap[n0] or n0 in taken
                    or (n0, step, edge) in failed):
                continue
            frames = []
            i, j = np.searchsorted(gated_s, sorted((edge, edge - step * win)))
            p, share = _frame_period_plain(gated_s[i:j], rules, gated=True)
            n, prev, misses = n0, p if share >= rules.periodicity_min_fraction else np.nan, 0
            while 0 <= n < starts.size and not overlap[n] and n not in taken:
                i, j = np.searchsorted(gated_s, [starts[n], starts[n] + win])
                p = _gated_period_plain(gated_s[i:j], prev, rules) if enough[n] else np.nan
                if not frames and enough[n] and not p > 0 and prev > 0:
                    p = _gated_period_plain(gated_s[i:j], np.nan, rules)
                far = n + 2 * step
                if (not p > 0 and 0 <= far < starts.size and not overlap[n + step]
                        and not overlap[far] and not {n + step, far} & taken):
                    a = min(starts[n], starts[far])
                    i, j = np.searchsorted(gated_s, [a, a + 2 * win])
                    p = periodic._two_frames(gated_s[i:j], prev if frames else np.nan, rules)
                if p > 0:
                    frames.append((float(starts[n]), float(starts[n] + win), p))
                    taken.add(n)
                    prev, misses = p, 0
                elif not prev > 0 or misses:
                    break
                else:
                    misses += 1
                n += step
            if not frames:
                failed.add((n0, step, edge))
                continue
            out.append(frames[::step])
    return out


@pytest.mark.parametrize("seed", range(16))
def test_anchored_stretches_with_the_searches_made_at_once_equal_what_they_replace(
        seed, monkeypatch):
    """`_anchored_stretches` (every lag search its walks may make made at once,
    and the first frames' shares of the edge's period, `_walk_measures`) equals its old
    form, which searched where the walk got to, and searches nothing more on the way but
    the two frames' (`_two_frames`, made where a walk reaches one: made in advance for
    every walk they cost more than they save): streams of gated peaks with trains, anchors
    on them ending inside a train or beyond it, nested, sharing an edge, at the stream's
    ends; the walks take frames in some."""
    inside = []
    search, two_frames = periodic._gated_frame_period, periodic._two_frames

    def not_made(*args, **kwargs):
        if not inside:
            raise AssertionError("a lag search not made in advance")
        return search(*args, **kwargs)

    def in_two_frames(*args, **kwargs):
        inside.append(True)
        try:
            return two_frames(*args, **kwargs)
        finally:
            inside.pop()

    monkeypatch.setattr(periodic, "_gated_frame_period", not_made)
    monkeypatch.setattr(periodic, "_two_frames", in_two_frames)
    rng = np.random.default_rng(seed)
    base = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    walked = 0
    for _ in range(8):
        t = _peak_stream(rng)
        # a long train the walks can follow beyond the anchors on it
        period = rng.uniform(0.005, 0.02)
        train = rng.uniform(0, 3600) + np.cumsum(np.full(int(rng.integers(100, 600)), period)
                                                  * (1 + rng.normal(0, 0.02)))
        train = train[rng.random(train.size) > rng.uniform(0, 0.3)]
        t = np.sort(np.concatenate((t, train, rng.uniform(train[0] - 1, train[-1] + 1,
                                                          int(rng.integers(0, 100))))))
        t = np.round(t * 2000) / 2000 if rng.random() < 0.5 else t
        anchors = []
        for _ in range(int(rng.integers(0, 6))):
            a = float(rng.uniform(train[0] - 0.3, train[-1]) if rng.random() < 0.7
                      else rng.uniform(t[0] - 0.3, t[-1]))
            anchors.append((a, a + float(rng.choice([0.0, rng.uniform(0, 1)]))))
        if anchors and rng.random() < 0.3:
            a, b = anchors[0]
            anchors += [(a, (a + b) / 2), ((a + b) / 2, b)]  # nested, an edge shared
        for rules in _rules_variants(base)[::2]:
            want = _anchored_stretches_plain(t, rules, anchors)
            assert periodic._anchored_stretches(t, rules, anchors) == want
            walked += sum(len(s) for s in want)
    assert walked > 0


def _windows_plain(values, window, min_periods):
    """`_running._windows` as it was (every window selected, runs of equal ones too)."""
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
    matrix = _running._WaveletMatrix(ranks) if count.size else None
    ordered = present[order]

    def select(k1: np.ndarray, k2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        assert matrix is not None
        # a k2 equal to its k1 (a median's odd count) is not selected again
        other = np.flatnonzero(k2 != k1)
        both = ordered[matrix.kth(np.concatenate((lo, lo[other])),
                                  np.concatenate((hi, hi[other])),
                                  np.concatenate((k1, k2[other])))]
        first = both[:lo.size]
        second = first.copy()
        second[other] = both[lo.size:]
        return first, second

    return used, count, select


@pytest.mark.parametrize("seed", range(10))
def test_running_selection_once_per_run_of_equal_windows(seed, monkeypatch):
    """`running_median` and `running_quantile`, whose selection takes each run of
    consecutive windows over the same values once, equal their old forms (every window
    selected): 1-3 rows, few to most values NaN (the busy frames of a noise level), ties,
    windows and least counts of any size; `select` of any ranks (different ranks within a
    run of windows over the same values too)."""
    rng = np.random.default_rng(seed)
    for _ in range(30):
        n = int(rng.choice([1, 2, 5, 40, 300, 1200]))
        rows = np.round(rng.standard_normal((int(rng.integers(1, 4)), n)),
                        int(rng.choice([1, 3, 8])))
        rows[:, rng.random(n) < rng.choice([0.0, 0.3, 0.7, 0.95])] = np.nan
        window = int(rng.integers(1, max(2, n)))
        min_periods = int(rng.integers(1, max(2, window // 2)))
        q = float(rng.choice([0.0, 0.1, 0.5, 1.0, rng.uniform()]))
        args = (rows if rng.random() < 0.7 else rows[0], window)
        new = (_running.running_median(*args, min_periods=min_periods),
               _running.running_quantile(*args, q, min_periods=min_periods))
        with monkeypatch.context() as m:
            m.setattr(_running, "_windows", _windows_plain)
            old = (_running.running_median(*args, min_periods=min_periods),
                   _running.running_quantile(*args, q, min_periods=min_periods))
        for a, b in zip(new, old, strict=True):
            assert a.tobytes() == b.tobytes()
        _, count, select = _running._windows(rows, window, min_periods)
        _, _, select_plain = _windows_plain(rows, window, min_periods)
        if count.size:
            k1 = (rng.random(count.size) * count).astype(np.int64)
            k2 = np.where(rng.random(count.size) < 0.5, k1, count - 1)
            for a, b in zip(select(k1, k2), select_plain(k1, k2), strict=True):
                assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("seed", range(6))
def test_nanmedian_rows_equals_numpys(seed):
    """`nanmedian_rows` is ``np.nanmedian(axis=1)`` to the bit (a zero's sign aside, which
    numpy's sort leaves to chance too): rows of 1-40 values, most or all NaN, ties, zeros
    of either sign, huge values (their sum overflows as numpy's does), infinite ones and
    wide rows (numpy's own)."""
    rng = np.random.default_rng(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # (numpy's all-NaN rows)
        for _ in range(300):
            shape = (int(rng.integers(0, 30)), int(rng.choice([1, 2, 16, 17, 40, 700])))
            a = np.round(rng.standard_normal(shape), int(rng.choice([0, 2, 9])))
            a *= rng.choice([1.0, 1e307])
            a[rng.random(shape) < rng.choice([0.0, 0.5, 0.9, 1.0])] = np.nan
            if rng.random() < 0.1:
                a[rng.random(shape) < 0.1] = rng.choice([np.inf, -np.inf, -0.0])
            got, want = nanmedian_rows(a), np.nanmedian(a, axis=1)
            assert np.array_equal(got, want, equal_nan=True)
            same = got != 0
            assert got[same].tobytes() == want[same].tobytes()


def _in_phase_plain(t, local):
    """`periodic._in_phase` as it was (`np.nanmedian`)."""
    if t.size < 2:
        return np.ones(t.size, dtype=bool)
    pad = np.full(periodic.WINDOW_GAPS, np.nan)
    around = np.lib.stride_tricks.sliding_window_view(np.concatenate((pad, t, pad)),
                                                      2 * periodic.WINDOW_GAPS + 1)
    around = np.delete(around, periodic.WINDOW_GAPS, axis=1)
    d = (t[:, None] - around) / local[:, None]
    return np.abs(np.nanmedian(d - np.rint(d), axis=1)) <= periodic.OFF_GRID


@pytest.mark.parametrize("seed", range(6))
def test_in_phase_equals_what_it_replaces(seed):
    """`_in_phase` (`nanmedian_rows`) as before: gated peaks of trains with echoes and
    background, their local periods drifting or not."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        t = _peak_stream(rng)
        local = rng.uniform(0.003, 0.05) * np.exp(np.cumsum(rng.normal(0, 0.01, t.size)))
        assert np.array_equal(periodic._in_phase(t, local), _in_phase_plain(t, local))


def _frame_stats_plain(d, frame_len, *, divisor=1.0):
    """`_engine._frame_stats` as it was (a copy, divided in place; the deviations from a
    second copy)."""
    step = max(1, frame_len // _engine.STAT_SAMPLES)
    n_full = d.size // frame_len
    frames = [d[:n_full * frame_len].reshape(n_full, frame_len)[:, ::step]]
    if d.size > n_full * frame_len:
        frames.append(d[n_full * frame_len:][None, ::step])
    meds, mads = [], []
    for f in frames:
        rows = np.empty(f.shape)
        np.copyto(rows, f)
        if divisor != 1.0:
            rows /= divisor
        dev = rows.copy()
        m = _engine._row_medians(rows, in_place=True)
        np.subtract(dev, m[:, None], out=dev)
        meds.append(m)
        mads.append(_engine._row_medians(np.abs(dev, out=dev), in_place=True))
    return np.concatenate(meds), np.concatenate(mads)


@pytest.mark.parametrize("seed", range(8))
def test_frame_stats_divided_in_the_copy_equal_what_they_replace(seed):
    """`_frame_stats` (the copy divided as made, the deviations in the partitioned rows)
    as before: float32 magnitudes with a divisor (`matched`) or float64, ties, frames of
    odd and even widths, a short last frame, a workspace reused or none."""
    rng = np.random.default_rng(seed)
    work = _engine.Workspace()
    for _ in range(40):
        frame_len = int(rng.choice([1, 7, 256, 1000, 1003]))
        d = np.abs(rng.standard_normal(int(rng.integers(1, 5)) * frame_len
                                       + int(rng.integers(0, frame_len))))
        d = np.round(d, int(rng.choice([1, 8]))).astype(rng.choice([np.float32, np.float64]))
        divisor = float(rng.choice([1.0, 26.889789641545534, 2.0 ** -20, 3.0]))
        want = _frame_stats_plain(d, frame_len, divisor=divisor)
        for w in (None, work):
            got = _engine._frame_stats(d, frame_len, w, divisor=divisor)
            assert all(a.tobytes() == b.tobytes() for a, b in zip(got, want, strict=True))


def _busy_frames_plain(c, base, sigma, plan):
    """`_engine._busy_frames` as it was (the threshold per candidate)."""
    frame = c.peaks // plan.frame_len
    with np.errstate(invalid="ignore"):
        over = c.values > base[frame] + plan.threshold_sigma * np.maximum(
            sigma[frame], _engine.SILENCE_FRACTION * c.peak_abs)
    n = c.frame_median.size
    hit = np.zeros(n, dtype=bool)
    hit[frame[over & ~c.frame_flat[frame]]] = True
    hit = np.flatnonzero(hit)
    reach = round(plan.max_event_gap_ms * 1e-3 * plan.sampling_rate / plan.frame_len)
    marks = (np.bincount(np.clip(hit - reach, 0, None), minlength=n + 1)
             - np.bincount(np.minimum(hit + reach + 1, n), minlength=n + 1))
    return np.cumsum(marks[:-1]) > 0


@pytest.mark.parametrize("seed", range(8))
def test_busy_frames_with_the_threshold_per_frame_equal_what_they_replace(seed):
    """`_busy_frames` (the event threshold made per frame, +inf in digital silence) as
    before: levels NaN or infinite in some frames, a silent stream, candidates NaN or
    infinite, flat frames."""
    rng = np.random.default_rng(seed)
    plan = _engine.make_plan(20_000.0, _resolve(["envelope", "matched"][seed % 2], {}),
                             template_s=0.0)
    for _ in range(30):
        n_frames = int(rng.integers(1, 400))
        n = int(rng.integers(0, 2000))
        peaks = np.sort(rng.integers(0, n_frames * plan.frame_len, n))
        values = rng.exponential(3.0, n)
        values[rng.random(n) < 0.01] = rng.choice([np.nan, np.inf])
        c = _engine.Candidates(
            frame_median=np.ones(n_frames), frame_mad=np.ones(n_frames),
            frame_flat=rng.random(n_frames) < rng.choice([0.0, 0.1, 1.0]),
            peak_abs=float(rng.choice([0.0, 1.0, 1e12])), peaks=peaks, onsets=peaks,
            values=values)
        base = rng.uniform(0, 1, n_frames)
        sigma = rng.uniform(0.0, 1, n_frames)
        for levels in (base, sigma):
            levels[rng.random(n_frames) < 0.05] = rng.choice([np.nan, np.inf, -np.inf])
        assert np.array_equal(_engine._busy_frames(c, base, sigma, plan),
                              _busy_frames_plain(c, base, sigma, plan))


def _window_peaks_plain(d, lo, hi, sep):
    """`_engine._window_peaks` as it was (the window test on every maximum)."""
    a, b = max(lo - sep, 0), min(hi + sep, d.size)
    seg = d[a:b]
    if seg.size == 0:
        return np.empty(0, dtype=np.int64)
    if seg.size == 1:
        idx = np.flatnonzero(seg > 0)
    else:  # beyond both ends of the window counts as -inf
        # rising into a sample and not rising out of it (d is finite: not below the next)
        rise = seg[1:] > seg[:-1]
        idx = np.flatnonzero(rise[:-1] > rise[1:]) + 1
        idx = idx[seg[idx] > 0]
        head = [0] if seg[0] >= seg[1] and seg[0] > 0 else []
        tail = [seg.size - 1] if seg[-1] > seg[-2] and seg[-1] > 0 else []
        if head or tail:
            idx = np.concatenate((head, idx, tail)).astype(np.int64)
    val = seg[idx]
    keep = np.ones(idx.size, dtype=bool)
    for j in range(1, idx.size):  # pairs of maxima j apart in rank, while any is within sep
        near = (idx[j:] - idx[:-j]) <= sep
        if not near.any():
            break
        # the earlier goes where it is below the later, the later where it is not above
        # (val > 0: no NaN, so "not below" is "not above"); for booleans a & ~b is a > b
        below = val[:-j] < val[j:]
        np.greater(keep[:-j], near & below, out=keep[:-j])
        np.greater(keep[j:], np.greater(near, below, out=below), out=keep[j:])
    # The window's maximum is a local maximum inside it or one of its two ends: a bump on
    # the decaying tail of a larger peak just beyond `sep` is not a slip of its own.
    keep &= ((val >= seg[np.maximum(idx - sep, 0)])
             & (val >= seg[np.minimum(idx + sep, seg.size - 1)]))
    peaks = idx[keep] + a
    return peaks[(peaks >= lo) & (peaks < hi)]


@pytest.mark.parametrize("seed", range(8))
def test_window_peaks_tested_on_the_kept_maxima_equal_what_they_replace(seed):
    """`_window_peaks` (the window's ends compared with the maxima kept) as before: smooth
    magnitudes (float32 or float64) with plateaus, zeros, peaks at the window's ends."""
    rng = np.random.default_rng(seed)
    for _ in range(40):
        n = int(rng.choice([1, 2, 3, 50, 3000]))
        kernel = np.hanning(int(rng.integers(1, 40)))
        d = np.abs(np.convolve(rng.standard_normal(n), kernel, mode="same"))[:n]
        d = np.round(d, int(rng.choice([1, 3, 12]))).astype(rng.choice([np.float32, np.float64]))
        d[rng.random(n) < 0.05] = 0.0
        lo, hi = sorted(int(v) for v in rng.integers(0, n + 1, 2))
        for sep in (1, 5, 80):
            assert np.array_equal(_engine._window_peaks(d, lo, hi, sep),
                                  _window_peaks_plain(d, lo, hi, sep))


@pytest.mark.parametrize("seed", range(8))
def test_shares_at_equal_one_frame_at_a_time(seed):
    """`_shares_at` of many frames at once equals `_share_at` of each, the types of what
    it returns too (the lag given back where no lag hits it or too few peaks could): frames
    of a stream at their own period, a multiple, a lag no peaks share, one of a single
    peak; lags as floats or numpy floats."""
    rng = np.random.default_rng(seed)
    base = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    for _ in range(10):
        t = _peak_stream(rng)
        if t.size == 0:
            continue
        for rules in _rules_variants(base):
            win = rules.periodicity_window_s
            lo = np.searchsorted(t, np.arange(t[0], t[-1], win / 2))
            hi = np.searchsorted(t, t[lo] + win)
            lo, hi = np.append(lo, t.size - 1), np.append(hi, t.size)  # (one peak)
            lags = [p for p, _ in periodic._frame_periods(t, lo, hi, rules, gated=True)]
            lags = [rng.choice([x if x > 0 else 0.009, 2 * x if x > 0 else 0.01,
                                rng.uniform(0.004, 0.1)]) for x in lags]
            lags = [float(x) if rng.random() < 0.5 else np.float64(x) for x in lags]
            want = [periodic._share_at(t[a:b], x, rules)
                    for a, b, x in zip(lo.tolist(), hi.tolist(), lags, strict=True)]
            got = periodic._shares_at(t, lo, hi, lags, rules)
            assert got == want
            assert [tuple(map(type, g)) for g in got] == [tuple(map(type, w)) for w in want]


@pytest.mark.parametrize("seed", range(6))
def test_span_extremes_from_the_block_and_its_context_change_nothing(seed):
    """The engine's extremes of a span joined from its block's and its context's
    (`_joined`) are ``np.max`` and ``np.min`` of the span (a zero's sign aside), and
    `matched_magnitude` scaled by them gives what it gives finding them itself: spans of
    noise, a DC offset, zeros of either sign (all, or the block's), NaN and infinities,
    float32 reads; the block's `_peak_abs` from its own extremes as before."""
    from vag.pipeline.detect import _plan
    from vag.pipeline.detectors.matched import matched_magnitude

    rng = np.random.default_rng(seed)
    plan = _plan(20_000.0, _resolve("matched", {}))
    for _ in range(12):
        n = int(rng.choice([1, 2, 3000, 40_000]))
        x = rng.standard_normal(n) * rng.choice([1e-6, 1.0, 1e6]) + rng.choice([0.0, 5.0])
        kind = rng.choice(["plain", "zeros", "signed zeros", "nan", "inf"])
        if kind == "zeros":
            x[:] = 0.0
        elif kind == "signed zeros":
            x[:] = np.where(rng.random(n) < 0.5, -0.0, 0.0)
        elif kind in ("nan", "inf"):
            x[int(rng.integers(0, n))] = np.nan if kind == "nan" else -np.inf
        x = x.astype(rng.choice([np.float64, np.float32]))
        lo, hi = sorted(int(v) for v in rng.integers(0, n + 1, 2))
        hi = max(hi, lo + 1) if lo < n else n
        lo = min(lo, hi - 1)
        parts = [_engine._extremes(x[:lo]), _engine._extremes(x[lo:hi]),
                 _engine._extremes(x[hi:])]
        joined = _engine._joined(*parts)
        with np.errstate(invalid="ignore"):
            assert np.array_equal(joined, (float(x.max()), float(x.min())), equal_nan=True)
        assert np.array_equal(_engine._peak_abs(x[lo:hi], parts[1]),
                              float(np.max(np.abs(x[lo:hi]))), equal_nan=True)
        for at_start, at_end in ((True, True), (False, False)):
            kw = {"plan": plan, "at_start": at_start, "at_end": at_end}
            with np.errstate(invalid="ignore"):
                got = matched_magnitude(x, 20_000.0, extremes=joined, **kw)
                want = matched_magnitude(x, 20_000.0, **kw)
            assert got[0].tobytes() == want[0].tobytes()
            assert np.float64(got[1]).tobytes() == np.float64(want[1]).tobytes()


def _predict_plain(t, n):
    """`_chirp._predict` as it was (from arrays)."""
    t, n = t[-_chirp.FIT_SLIPS:], n[-_chirp.FIT_SLIPS:]
    t0 = t[-1]
    a, b, c = _chirp._phase_fit((t - t0).tolist(), (n - n[-1]).tolist())
    if t.size < 3:
        return float(t0 + 1.0 / b) if b > 0 else np.nan
    c0 = c - 1.0
    if b <= 0:
        return np.nan
    if abs(a) < 1e-12:
        return float(t0 - c0 / b)
    disc = b * b - 4 * a * c0
    if disc < 0:
        return np.nan
    root = (-b + np.sqrt(disc)) / (2 * a)
    return float(t0 + root) if root > 0 else np.nan


@pytest.mark.parametrize("seed", range(4))
def test_chirp_prediction_from_lists_equals_what_it_replaces(seed):
    """`_predict` on the tracker's lists (numpy floats and floats, slot numbers as ints)
    gives the bits it gave on arrays of them: chirps of 2-8 slips, accelerating, slowing or
    not, anywhere in an hour, times on a sample grid (coincident ones too)."""
    rng = np.random.default_rng(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (polyfit's rank warning for coincident times)
        for _ in range(2000):
            k = int(rng.integers(2, 9))
            gaps = rng.uniform(0.004, 0.05) * (1 + rng.normal(0, 0.1, k)) * np.linspace(
                1, rng.uniform(0.6, 1.4), k)
            t = np.cumsum(np.abs(gaps)) + rng.uniform(0, 3600)
            if rng.random() < 0.3:
                t = np.round(t * 2000) / 2000
            n = np.cumsum(rng.integers(1, 3, k))
            listed = [x if rng.random() < 0.5 else float(x) for x in t]
            want = _predict_plain(t, n.astype(float))
            got = _chirp._predict(listed, n.tolist())
            assert type(got) is type(want) or (np.isnan(got) and np.isnan(want))
            assert np.float64(got).tobytes() == np.float64(want).tobytes()


def _sparse_beside_plain(bursts, counted, weak_s, rules):
    """`periodic._sparse_beside` as it was (every burst's slips read first)."""
    out = [False] * len(bursts)
    big = [len(b) > 2 * periodic.WINDOW_GAPS + 1 for b in bursts]
    for n, (members, kind) in enumerate(zip(bursts, counted, strict=True)):
        c = periodic.slip_candidates(members)
        if (kind == "events" or len(members) > periodic.WINDOW_GAPS or len(members) < 2
                or np.any(c < 0)):
            continue
        t = periodic.slip_times(members)
        for m, after in ((n - 1, True), (n + 1, False)):
            if not (0 <= m < len(bursts) and big[m]):
                continue
            train = periodic.slip_times(bursts[m])[periodic.slip_candidates(bursts[m]) >= 0]
            train = train[-periodic.WINDOW_GAPS - 1:] if after else train[:periodic.WINDOW_GAPS + 1]
            if (t[0] - train[-1] if after else train[0] - t[-1]) > rules.max_gap_s:
                continue
            p, first, last, _ = periodic._fitted_grid(train, weak_s, rules)
            if not np.isfinite(p):
                continue
            # the piece's phase on the train's grid (circular mean over its slips)
            phase = np.angle(np.mean(np.exp(2j * np.pi * (t - (last if after else first)) / p)))
            if abs(phase) / (2 * np.pi) <= periodic.OFF_GRID:
                continue
            gaps = np.diff(t)
            k = np.maximum(np.rint(gaps / p), 1).astype(int)
            if np.mean(k) < periodic.SPARSE_GAP:
                continue
            slots = np.concatenate([t[i] + gaps[i] * np.arange(1, k[i]) / k[i]
                                    for i in range(gaps.size)])
            w = min(rules.slot_tolerance_s, rules.period_tolerance * p)
            held = periodic._held(weak_s, slots, w)
            seen = held | ~periodic._held(weak_s, slots, rules.min_period_s)
            if np.sum(held) < rules.min_found_fraction * np.sum(seen):
                out[n] = True
                break
    return out


@pytest.mark.parametrize("seed", range(8))
def test_sparse_beside_equals_what_it_replaces(seed):
    """`_sparse_beside` (a burst's slips read only where it is short) as before: trains
    with short pieces of 2-8 slips next to them, on the train's grid or off it, sparse or
    not, counted by events or by period, some with inferred slips."""
    rng = np.random.default_rng(seed)
    rules = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    for _ in range(30):
        t, weak_s = _train_ends(rng)
        period = float(np.median(np.diff(t))) if t.size > 1 else 0.01
        bursts, at = [], float(rng.uniform(0, 100))
        for _ in range(int(rng.integers(1, 6))):
            n = int(rng.choice([2, 3, 5, 8, 9, 20, 40]))
            gaps = period * rng.choice([1, 1, 2, 3], n) * (1 + rng.normal(0, 0.02, n))
            times = at + np.cumsum(gaps)
            cands = rng.integers(0, 10_000, n)
            cands[rng.random(n) < 0.05] = -1
            bursts.append(list(zip(times.tolist(), cands.tolist(), strict=True)))
            at = float(times[-1]) + period * float(rng.choice([1.0, 2.5, 4.3, 30.0]))
        counted = [str(rng.choice(["events", "period", "periodicity"])) for _ in bursts]
        weak = np.sort(np.concatenate((weak_s, rng.uniform(0, at + 1, 50))))
        assert (periodic._sparse_beside(bursts, counted, weak, rules)
                == _sparse_beside_plain(bursts, counted, weak, rules))


def _best_in_slot_plain(expected, window_s, times, weak, scores, floor=-np.inf):
    """`periodic._best_in_slot` as it was (the gated times gathered twice)."""
    lo = np.searchsorted(times[weak], expected - window_s, side="left")
    hi = np.searchsorted(times[weak], expected + window_s, side="right")
    if hi <= lo:
        return -1
    idx = weak[lo:hi]
    best = int(idx[np.argmax(scores[idx])])
    return best if scores[best] > floor else -1


@pytest.mark.parametrize("seed", range(4))
def test_best_in_slot_equals_what_it_replaces(seed):
    """`_best_in_slot` as before: slots on the candidates' grid (bounds hit exactly), empty,
    ties of scores, a floor above some."""
    rng = np.random.default_rng(seed)
    for _ in range(300):
        times = np.sort(np.round(rng.uniform(0, 2, int(rng.integers(0, 200))), 4))
        scores = np.round(rng.uniform(0, 10, times.size), 1)
        weak = np.flatnonzero(scores > rng.uniform(0, 5))
        expected = float(rng.choice(times)) if times.size and rng.random() < 0.5 else float(
            rng.uniform(0, 2))
        window = float(rng.choice([0.0, 0.0005, 0.0015, 0.01]))
        floor = float(rng.choice([-np.inf, 5.0]))
        assert (periodic._best_in_slot(expected, window, times, weak, scores, floor)
                == _best_in_slot_plain(expected, window, times, weak, scores, floor))


@pytest.mark.parametrize("seed", range(6))
def test_tidy_with_the_slips_given_equals_it_reading_them(seed):
    """`_tidy` given some bursts' slip arrays (those `track_bursts` has from the edges)
    returns what it returns reading every burst's list, with a memo or none, cut or not."""
    rng = np.random.default_rng(seed)
    rules = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    for _ in range(10):
        bursts, counted, pool = [], [], []
        for _ in range(int(rng.integers(1, 4))):
            members, times, scores = _untidy_burst(rng)
            bursts.append(sorted(members))
            counted.append(str(rng.choice(["events", "period", "periodicity"])))
            pool.append((times, scores))
        times, scores = pool[0]  # (the candidates of the first; the others' ids index them)
        bursts = [[(t, c if c < times.size else -1) for t, c in b] for b in bursts]
        weak = np.flatnonzero(scores > rules.gate)
        given = [(periodic.slip_times(b), periodic.slip_candidates(b)) if rng.random() < 0.6
                 else None for b in bursts]
        for split in (True, False):
            want = periodic._tidy(bursts, counted, times, weak, scores, rules, split=split,
                                  memo={})
            for memo in ({}, None):
                assert periodic._tidy(bursts, counted, times, weak, scores, rules,
                                      split=split, memo=memo, slips=given) == want


def _join_plain(bursts, counted, times, weak, scores, rules):
    """`periodic._join` as it was (a grid fitted at every pair of trains)."""
    if not bursts:
        return bursts, counted
    weak_s = times[weak]
    sparse = periodic._sparse_beside(bursts, counted, weak_s, rules)
    bursts = [b for b, x in zip(bursts, sparse, strict=True) if not x]
    counted = [k for k, x in zip(counted, sparse, strict=True) if not x]
    if not bursts:
        return bursts, counted
    out, kinds = [sorted(bursts[0])], [counted[0]]
    for members, kind in zip(bursts[1:], counted[1:], strict=True):
        members = sorted(members)
        prev = out[-1]
        t0 = [m[0] for m in prev[-periodic.WINDOW_GAPS - 1:] if m[1] >= 0]
        t1 = [m[0] for m in members[:periodic.WINDOW_GAPS + 1] if m[1] >= 0]
        p0, _, end0, half0 = periodic._fitted_grid(t0, weak_s, rules)
        p1, start1, _, half1 = periodic._fitted_grid(t1, weak_s, rules)
        k = periodic._whole_periods(members[0][0] - prev[-1][0], p0, p1, rules,
                           w0=periodic._period_weight(t0, p0), w1=periodic._period_weight(t1, p1))
        if k:
            bridge = periodic._fill(prev[-1][0], members[0][0], k, times, weak, scores, rules)
            out[-1] = prev + bridge + members
            kinds[-1] = max(kinds[-1], kind, key=periodic._RANK.get)
        elif len(prev) > 2 * periodic.WINDOW_GAPS + 1 and periodic._off_phase(
                members, end0, p0, half0, rules):
            continue  # a fragment off the phase of the train before it
        elif len(members) > 2 * periodic.WINDOW_GAPS + 1 and periodic._off_phase(
                prev, start1, p1, half1, rules, after=False):
            out[-1], kinds[-1] = members, kind  # ... of the train after it
        else:
            out.append(members)
            kinds.append(kind)
    return out, kinds


@pytest.mark.parametrize("seed", range(10))
def test_join_without_grids_for_trains_far_apart_equals_what_it_replaces(seed):
    """`_join` (no grid fitted between two long trains farther apart than any period of
    theirs could bridge, `_beyond_join`) as before: trains of 2-60 slips (slots missed,
    jitter, a period step), apart by 0.5-30 of their periods or seconds, short pieces
    among them, some inferred slips; the bound is never below a gap that joins."""
    rng = np.random.default_rng(seed)
    rules = _period_rules(_resolve(["envelope", "matched"][seed % 2], {}))
    for _ in range(20):
        period = rng.uniform(0.004, 0.03)
        bursts, at = [], float(rng.uniform(0, 100))
        for _ in range(int(rng.integers(1, 6))):
            n = int(rng.choice([2, 5, 8, 9, 12, 30, 60]))
            gaps = (period * rng.choice([1, 1, 1, 2, 3], n) * (1 + rng.normal(0, 0.02, n))
                    * rng.choice([1.0, 1.0, 0.7]))
            t = at + np.cumsum(gaps)
            cands = np.arange(n) + 1000 * len(bursts)
            cands[rng.random(n) < 0.05] = -1
            bursts.append(list(zip(t.tolist(), cands.tolist(), strict=True)))
            at = float(t[-1]) + period * float(rng.choice([0.5, 1.0, 2.0, 4.0, 7.5, 9.0, 30.0,
                                                           300.0]))
        counted = [str(rng.choice(["events", "period", "periodicity"])) for _ in bursts]
        times = np.sort(np.concatenate([[m[0] for m in b] for b in bursts]
                                       + [rng.uniform(0, at + 1, 200)]))
        scores = rng.uniform(3, 12, times.size)
        weak = np.flatnonzero(scores > rules.gate)
        assert (periodic._join(bursts, counted, times, weak, scores, rules)
                == _join_plain(bursts, counted, times, weak, scores, rules))
        for b0, b1 in itertools.pairwise(bursts):  # (the bound's own claim)
            t0 = [m[0] for m in b0[-periodic.WINDOW_GAPS - 1:] if m[1] >= 0]
            t1 = [m[0] for m in b1[:periodic.WINDOW_GAPS + 1] if m[1] >= 0]
            p0 = periodic._fitted_grid(t0, times[weak], rules)[0]
            p1 = periodic._fitted_grid(t1, times[weak], rules)[0]
            longest = periodic._beyond_join(t0, t1, rules) / (
                (rules.max_missed + 1.5) * 1.01)
            for p in (p0, p1):
                assert not p > longest
