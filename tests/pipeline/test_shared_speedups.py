"""The cheaper forms of the detector's shared part (issue 16) equal what they replace, bit
for bit: the small-array median and quantile, the (time, candidate) list conversions, the
covered-span test, the chirp seeds' enumeration, the busy frames, `_tidy`'s memo, the
running quantiles of several rows at once, the periodicity's lag kernels and the frame
statistics."""

from __future__ import annotations

import numpy as np
import pytest

from vag.pipeline.detect import _period_rules, _resolve
from vag.pipeline.detectors import _chirp, _engine, periodic
from vag.pipeline.detectors._running import running_median, running_quantile
from vag.pipeline.detectors.bursts import median, quantile, slip_candidates, slip_times

RULES = _period_rules(_resolve("envelope", {}))


def _values(rng: np.random.Generator, n: int, kind: str) -> np.ndarray:
    if kind == "normal":
        return rng.standard_normal(n)
    if kind == "ties":  # rounding gives ties and -0.0
        return np.round(rng.standard_normal(n), 1)
    if kind == "zeros":
        return np.where(rng.random(n) < 0.5, -0.0, 0.0)
    if kind == "extremes":
        return rng.choice([-0.0, 0.0, -np.inf, np.inf, 1e308, -1e308, 5e-324, 1.0], n)
    v = rng.standard_normal(n)  # "nan"
    v[rng.integers(0, n)] = np.nan
    return v


@pytest.mark.parametrize("kind", ["normal", "ties", "zeros", "extremes", "nan"])
@pytest.mark.parametrize("seed", range(4))
def test_median_and_quantile_equal_numpy_to_the_byte(kind, seed):
    rng = np.random.default_rng(seed)
    for n in [1, 2, 3, 4, 7, 8, 9, 16, 17, 100, 101, 400, 999]:
        v = _values(rng, n, kind)
        before = v.copy()
        qs = [0.0, 0.01, 0.1, 0.25, 0.5, 0.75, 0.99, 1.0, float(rng.random())]
        with np.errstate(over="ignore", invalid="ignore"):  # (numpy's mean, lerp warn of inf)
            got = [median(v), *(quantile(v, q) for q in qs)]
            want = [np.median(v), *(np.quantile(v, q) for q in qs)]
        assert all(isinstance(x, float) for x in got)
        assert [np.float64(x).tobytes() for x in got] == [np.float64(x).tobytes() for x in want]
        assert np.array_equal(v, before, equal_nan=True)  # the input is left as it was


def test_median_of_nothing_is_nan_as_numpy():
    with pytest.warns(RuntimeWarning):
        assert np.isnan(median(np.empty(0)))


@pytest.mark.parametrize("n", [0, 1, 5, 300])
def test_slip_times_and_candidates_equal_the_comprehensions(n):
    rng = np.random.default_rng(n)
    slips = [(float(t), int(c)) for t, c in zip(np.sort(rng.random(n)),
                                               rng.integers(-1, 50, n), strict=True)]
    slips += [(np.float64(0.5), np.int64(3))] if n else []  # numpy scalars too
    t = slip_times(slips)
    c = slip_candidates(slips)
    want_t = np.array([m[0] for m in slips], dtype=float)
    want_c = np.array([m[1] for m in slips], dtype=np.int64)
    assert t.dtype == np.float64 and c.dtype == np.int64
    assert np.array_equal(t, want_t) and np.array_equal(c, want_c)


@pytest.mark.parametrize("seed", range(6))
def test_within_equals_any_over_the_spans(seed):
    rng = np.random.default_rng(seed)
    spans = [tuple(sorted(rng.uniform(0, 10, 2).round(3).tolist()))
             for _ in range(int(rng.integers(0, 12)))]  # unsorted, overlapping
    t = np.concatenate((rng.uniform(-1, 11, 400).round(3),
                        [a for a, _ in spans], [b for _, b in spans]))  # at the edges too
    slack = RULES.slot_tolerance_s
    want = [any(a - slack <= x <= b + slack for a, b in spans) for x in t]
    assert periodic._within(t, spans, slack).tolist() == want


def _seed_starts_loop(pt, seeds, t0, min_period_s):
    """The per-seed loop `_chirp._seed_starts` replaced."""
    out = []
    for i in seeds.tolist():
        lo = max(pt[i] - _chirp.QUIET_WINDOW_S, t0)
        quiet_s = pt[i] - _chirp.QUIET_GUARD_S - lo
        if quiet_s < _chirp.MIN_QUIET_S:
            continue
        a, b = np.searchsorted(pt, [lo, pt[i] - _chirp.QUIET_GUARD_S])
        starts = []
        j_hi = np.searchsorted(pt, pt[i] + _chirp.MAX_FIRST_GAP_S, side="right")
        for j in range(i + 1, j_hi):
            g1 = pt[j] - pt[i]
            if g1 < min_period_s:
                continue
            k_lo, k_hi = np.searchsorted(pt, [pt[j] + _chirp.MIN_GAP_RATIO * g1,
                                              pt[j] + _chirp.MAX_GAP_RATIO * g1])
            if k_hi > k_lo:
                starts.append((j, int(k_lo), int(k_hi)))
        if starts:
            out.append((i, quiet_s, (int(a), int(b)), starts))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_seed_starts_equal_the_loop(seed):
    rng = np.random.default_rng(seed)
    # trains of shrinking gaps, their onsets on a 20 kHz grid (ties), and background
    pt = np.sort(np.concatenate([
        s + np.cumsum(np.geomspace(0.02, 0.005, 10)) for s in rng.uniform(0.3, 20, 6)]
        + [rng.uniform(0, 21, 300)]))
    pt = np.round(pt * 20_000) / 20_000
    seeds = np.sort(rng.choice(pt.size, pt.size // 2, replace=False))
    for t0 in (0.0, float(pt[0])):
        got = list(_chirp._seed_starts(pt, seeds, t0, RULES.min_period_s))
        want = _seed_starts_loop(pt, seeds, t0, RULES.min_period_s)
        assert [(i, (a, b), s) for i, _, (a, b), s in got] == \
            [(i, (a, b), s) for i, _, (a, b), s in want]
        assert [np.float64(q).tobytes() for _, q, _, _ in got] == \
            [np.float64(q).tobytes() for _, q, _, _ in want]


def test_chirp_trains_without_candidates():
    assert _chirp.chirp_trains(np.empty(0), np.empty(0), gate=4.0, min_period_s=0.004,
                               slot_s=0.0015, slot_fraction=0.2) == []


def _busy_frames_loop(c, base, sigma, plan):
    """`_engine._busy_frames` as it was (np.unique of the event frames, np.add.at)."""
    frame = c.peaks // plan.frame_len
    with np.errstate(invalid="ignore"):
        over = c.values > base[frame] + plan.threshold_sigma * np.maximum(
            sigma[frame], _engine.SILENCE_FRACTION * c.peak_abs)
    hit = np.unique(frame[over & ~c.frame_flat[frame]])
    reach = round(plan.max_event_gap_ms * 1e-3 * plan.sampling_rate / plan.frame_len)
    marks = np.zeros(c.frame_median.size + 1, dtype=np.int64)
    np.add.at(marks, np.clip(hit - reach, 0, None), 1)
    np.add.at(marks, np.minimum(hit + reach + 1, c.frame_median.size), -1)
    return np.cumsum(marks[:-1]) > 0


@pytest.mark.parametrize("seed", range(5))
def test_busy_frames_equal_the_loop(seed):
    rng = np.random.default_rng(seed)
    plan = _engine.make_plan(8000.0, _resolve("envelope", {}), template_s=0.0)
    n_frames = int(rng.integers(1, 300))
    n = int(rng.integers(0, 400))
    peaks = np.sort(rng.integers(0, n_frames * plan.frame_len, n))
    c = _engine.Candidates(
        frame_median=np.ones(n_frames), frame_mad=np.ones(n_frames),
        frame_flat=rng.random(n_frames) < 0.1, peak_abs=1.0, peaks=peaks, onsets=peaks,
        values=rng.exponential(3.0, n))
    base = rng.uniform(0, 1, n_frames)
    sigma = np.where(rng.random(n_frames) < 0.05, np.nan, rng.uniform(0.1, 1, n_frames))
    assert np.array_equal(_engine._busy_frames(c, base, sigma, plan),
                          _busy_frames_loop(c, base, sigma, plan))


@pytest.mark.parametrize("seed", range(4))
def test_tidy_with_a_memo_equals_without(seed):
    """The memo only skips repeated calls: the pieces are the same, and copies (changing
    one does not change what the memo gives next)."""
    rng = np.random.default_rng(seed)
    times = np.sort(np.concatenate([s + np.arange(40) * 0.009 * (1 + rng.normal(0, 0.02, 40))
                                    for s in (1.0, 2.0, 3.0)] + [rng.uniform(0, 4, 80)]))
    scores = rng.uniform(RULES.gate + 0.5, 12, times.size)
    weak = np.flatnonzero(scores > RULES.gate)
    cand = np.argsort(times)
    bursts = [[(float(times[i]), int(i)) for i in cand[(times >= s) & (times < s + 0.4)]]
              for s in (1.0, 2.0, 3.0)]
    bursts[1][5] = (bursts[1][5][0], -1)  # an inferred slip
    for kinds in (["events"] * 3, ["period", "events", "period"]):
        for split in (True, False):
            want = periodic._tidy(bursts, kinds, times, weak, scores, RULES, split=split)
            memo: dict = {}
            first = periodic._tidy(bursts, kinds, times, weak, scores, RULES, split=split,
                                   memo=memo)
            for piece in first[0]:
                piece.clear()
            again = periodic._tidy(bursts, kinds, times, weak, scores, RULES, split=split,
                                   memo=memo)
            assert again == want


@pytest.mark.parametrize("seed", range(6))
def test_running_rows_equal_each_row_alone(seed):
    """Rows at once (one selection structure over all of them) give each row's own
    running quantile and median: ties across rows, NaN, rows all missing."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    rows = np.round(rng.exponential(1.0, (3, n)), 1)  # ties within and across rows
    rows[rng.random((3, n)) < rng.uniform(0, 0.9)] = np.nan
    rows[2] = np.nan if seed == 0 else rows[2]
    window = int(rng.integers(1, 120))
    min_periods = int(rng.integers(1, max(2, window // 3)))
    got_q = running_quantile(rows, window, 0.1, min_periods=min_periods)
    got_m = running_median(rows, window, min_periods=min_periods)
    for r in range(3):
        assert np.array_equal(got_q[r], running_quantile(rows[r], window, 0.1,
                                                         min_periods=min_periods),
                              equal_nan=True)
        assert np.array_equal(got_m[r], running_median(rows[r], window,
                                                       min_periods=min_periods),
                              equal_nan=True)


def _next_lags_loop(t):
    """`periodic._next_lags` as it was (a slice assignment per lag)."""
    n = t.size
    lags = np.full((n, 8), np.nan)
    for j in range(1, min(9, n)):
        lags[:n - j, j - 1] = t[j:] - t[:-j]
    return lags


def _lag_shares_before(t, rules):
    """`periodic._lag_shares` as it was (np.unique, np.round, the methods' reductions)."""
    n = t.size
    lags = _next_lags_loop(t)
    limit = rules.periodicity_window_s / 2
    cand = lags[np.isfinite(lags) & (lags >= rules.min_period_s) & (lags <= limit)]
    step = 0.25 * rules.slot_tolerance_s
    cand = np.unique(np.round(cand / step)) * step
    if cand.size == 0:
        return cand, cand, lags, np.zeros((0, n, 8), dtype=bool)
    tol = np.minimum(rules.slot_tolerance_s, rules.period_tolerance * cand)
    hit = np.abs(lags[None, :, :] - cand[:, None, None]) <= tol[:, None, None]
    eligible = (t[None, :] <= t[-1] - cand[:, None] + tol[:, None])
    share = (hit.any(axis=2) & eligible).sum(axis=1) / np.maximum(eligible.sum(axis=1), 1)
    share = np.where(eligible.sum(axis=1) >= rules.periodicity_min_events // 2, share, 0.0)
    return cand, share, lags, hit


def _refined_lag_before(j, cand, share, lags, hit):
    sel = hit[j].any(axis=1)
    lag = lags[sel][hit[j][sel]]
    return float(np.median(lag)) if lag.size else float(cand[j]), float(share[j])


def _share_at_before(t, lag, rules):
    lags = _next_lags_loop(t)
    tol = min(rules.slot_tolerance_s, rules.period_tolerance * lag)
    hit = np.abs(lags - lag) <= tol
    eligible = t <= t[-1] - lag + tol
    m = int(np.count_nonzero(eligible))
    if m < rules.periodicity_min_events // 2:
        return lag, 0.0
    return (float(np.median(lags[hit])) if hit.any() else lag,
            float(np.count_nonzero(hit.any(axis=1) & eligible) / m))


def _frames_of_peaks(seed):
    """Frames of gated peak times as `_periodicity_bursts` measures: trains (jittered, on
    a 2 kHz or 20 kHz grid: ties) with missed slips, background, both, a few peaks."""
    rng = np.random.default_rng(seed)
    win = RULES.periodicity_window_s
    for n_train in (0, 1, 2, 5, 9, 12, 28, 60):
        for grid in (2000, 20_000):
            period = rng.uniform(0.004, 0.03)
            start = rng.uniform(0, 1)
            train = start + np.arange(n_train) * period
            train = train[rng.random(n_train) > rng.uniform(0, 0.4)]  # missed slips
            train += rng.normal(0, 0.0003, train.size)
            noise = start + rng.uniform(0, win, int(rng.integers(0, 30)))
            t = np.sort(np.concatenate((train, noise)))
            yield np.round(t * grid) / grid


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("method", ["envelope", "matched"])
def test_lag_kernels_equal_what_they_replace(seed, method):
    """`_next_lags`, `_frame_period` and `_gated_frame_period` (the lag search, now
    `_frame_periods` of one frame) and `_share_at`, bit for bit against the code they
    replace."""
    rules = _period_rules(_resolve(method, {}))
    for t in _frames_of_peaks(seed):
        assert np.array_equal(periodic._next_lags(t), _next_lags_loop(t), equal_nan=True)
        want = _lag_shares_before(t, rules)
        cand, share = want[:2]
        if not cand.size:  # no lag to search: no period
            for got in (periodic._frame_period(t, rules),
                        periodic._gated_frame_period(t, rules)):
                assert np.isnan(got[0]) and got[1] == 0.0
        else:
            near = np.flatnonzero(share >= share.max() - periodic.OCTAVE_SLACK)[0]
            assert periodic._frame_period(t, rules) == _refined_lag_before(near, *want)
            ok = np.flatnonzero(share >= rules.periodicity_min_fraction)
            j = int(ok[0]) if ok.size else int(np.argmax(share))
            assert periodic._gated_frame_period(t, rules) == _refined_lag_before(j, *want)
        for lag in [*cand[:5].tolist(), 0.009, 0.0123456]:
            if t.size:
                assert periodic._share_at(t, lag, rules) == _share_at_before(t, lag, rules)


def test_resolved_section_is_validated_once_and_as_before():
    """`detect._resolve` keeps the validated section per values: the same values give the
    same (frozen) section; 1, 1.0 and True stay apart (a boolean is refused as before)."""
    from vag import config as _config
    from vag.errors import ParameterError

    a = _resolve("envelope", {"threshold_sigma": 5, "min_burst_events": 4})
    b = _resolve("envelope", {"min_burst_events": 4, "threshold_sigma": 5})
    assert a is b
    assert a == _config.section("detect", method="envelope", threshold_sigma=5,
                                min_burst_events=4)
    assert _resolve("envelope", {"threshold_sigma": 5.0}).threshold_sigma == 5.0
    with pytest.raises(ParameterError):
        _resolve("envelope", {"min_burst_events": True})
    with pytest.raises(ParameterError, match="unknown detection parameter 'nope'"):
        _resolve("envelope", {"nope": 1})


@pytest.mark.parametrize("frame_len", [7, 513, 1000, 1600])
def test_frame_stats_with_a_step_equal_numpy(frame_len):
    """Medians and MADs of every k-th sample per frame (the deviations taken from the
    packed copy of the frames), blocks of several lengths through one workspace."""
    rng = np.random.default_rng(frame_len)
    work = _engine.Workspace()
    step = max(1, frame_len // _engine.STAT_SAMPLES)
    for n in (frame_len * 160, frame_len * 3 + 5, frame_len - 1, 1):
        d = np.round(np.abs(rng.standard_normal(n)), 2)  # ties
        median, mad = _engine._frame_stats(d, frame_len, work)
        frames = [d[i:i + frame_len][::step] for i in range(0, n, frame_len)]
        assert median.tobytes() == np.array([np.median(f) for f in frames]).tobytes()
        assert mad.tobytes() == np.array([np.median(np.abs(f - np.median(f)))
                                          for f in frames]).tobytes()


def _polyfit_predict(t: np.ndarray, n: np.ndarray) -> float:
    """The chirp tracker's prediction as it was, by numpy.polyfit (the oracle)."""
    t, n = t[-_chirp.FIT_SLIPS:], n[-_chirp.FIT_SLIPS:]
    t0 = t[-1]
    deg = 2 if t.size >= 3 else 1
    c = np.polyfit(t - t0, n - n[-1], deg)
    if deg == 1:
        return float(t0 + 1.0 / c[0]) if c[0] > 0 else np.nan
    a, b, c0 = c[0], c[1], c[2] - 1.0
    if b <= 0:
        return np.nan
    if abs(a) < 1e-12:
        return float(t0 - c0 / b)
    disc = b * b - 4 * a * c0
    if disc < 0:
        return np.nan
    root = (-b + np.sqrt(disc)) / (2 * a)
    return float(t0 + root) if root > 0 else np.nan


@pytest.mark.parametrize("seed", range(3))
def test_chirp_prediction_equals_polyfits(seed):
    """The closed-form phase fit predicts the next slip where numpy.polyfit does, to
    1e-12 s (measured: 2.5e-14 s over 3000 random chirps), NaN where it is NaN; slips
    4-50 ms apart, accelerating or slowing, 2-8 of them, anywhere in an hour."""
    rng = np.random.default_rng(seed)
    for _ in range(1000):
        k = int(rng.integers(2, 9))
        gaps = rng.uniform(0.004, 0.05) * (1 + rng.normal(0, 0.1, k)) * np.linspace(
            1, rng.uniform(0.6, 1.4), k)
        t = np.cumsum(np.abs(gaps)) + rng.uniform(0, 3600)
        n = np.cumsum(rng.integers(1, 3, k)).astype(float)
        want, got = _polyfit_predict(t, n), _chirp._predict(t, n)
        assert np.isnan(got) == np.isnan(want)
        if not np.isnan(want):
            assert abs(got - want) <= 1e-12


def test_chirp_fit_of_coincident_times_is_polyfits():
    """No unique quadratic (two of three times equal): numpy.polyfit's answer, as before."""
    x, y = [-0.01, -0.01, 0.0], [-2.0, -1.0, 0.0]
    with pytest.warns(np.exceptions.RankWarning):
        want = tuple(np.polyfit(x, y, 2))
    with pytest.warns(np.exceptions.RankWarning):
        assert _chirp._phase_fit(x, y) == pytest.approx(want)
