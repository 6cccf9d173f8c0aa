"""Start transients (issue 13): the slips of a motion's speed ramp, the period shrinking.

The exact solver's stick-slip while the belt speeds up from rest (piecewise-constant
velocity, 1 ms steps, the state carried over): 16 slips in 0.15 s, the period shrinking
from 11.6 to 6.4 ms, then steady sliding. In white noise at which the slips score 5.8-9.2
noise sds (10th-90th percentile; 13 of the 48 pass the event threshold, 8), no regular
run forms; the chirp tracker
(`vag.pipeline.detectors._chirp`) follows the shrinking period on the gated candidates.
Without it these transients counted 8, 7 and 11 of 16 (docs/detection.md, "Drift and
patchy friction").
"""

from __future__ import annotations

import numpy as np
import pytest

from vag.config import load_config
from vag.model import ModelParams, simulate_exact
from vag.pipeline.detect import detect_slips, detection_params

FS = 20_000.0
PARAMS = ModelParams.from_config(load_config().model)
STARTS_S = (0.8, 2.3, 3.8)


def ramp_stick_slip(fs: float, duration_s: float, starts_s: tuple[float, ...], *,
                    ramp_s: float = 0.3, velocity_mm_s: float = 9.0, hold_s: float = 0.2,
                    step_s: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration (m/s^2) and break-away times (s) of the exact solver with the belt
    ramping linearly from rest to `velocity_mm_s` over `ramp_s` from each start."""
    t = np.arange(round(duration_s * fs)) / fs
    x = np.zeros(t.size)
    slips = []
    for t0 in starts_s:
        state, a = None, t0
        while a < t0 + ramp_s + hold_s:
            v = velocity_mm_s * min(1.0, (a - t0 + step_s) / ramp_s)
            sol = simulate_exact(PARAMS, velocity_m_s=v * 1e-3, duration_s=step_s,
                                 state=state, t0_s=a)
            inside = (t >= a) & (t < a + step_s)
            x[inside] += sol.sample(t[inside])[2]
            slips += list(sol.breakaway_times_s)
            state, a = sol.final_state, a + step_s
    return x, np.asarray(slips)


@pytest.fixture(scope="module")
def transients():
    x, slips = ramp_stick_slip(FS, 5.0, STARTS_S)
    noise = np.random.default_rng(13).normal(0.0, 1.0, x.size)
    return x, slips, noise


def _detect(signal: np.ndarray):
    return detect_slips(signal, FS, **detection_params(load_config().detect))


def test_the_transients_chirp(transients):
    _, slips, _ = transients
    for t0 in STARTS_S:
        s = slips[(slips > t0) & (slips < t0 + 0.6)]
        g = np.diff(s)
        assert s.size == 16, s.size
        assert g[0] > 0.011 and g[-1] < 0.0066 and (np.diff(g) < 0).all(), g


def test_weak_start_transients_are_counted(transients):
    x, slips, noise = transients
    ev = _detect(x + NOISE_SCALE * noise)
    found = ev.times_s[ev.in_burst]
    for t0 in STARTS_S:
        true = slips[(slips > t0) & (slips < t0 + 0.6)]
        n = np.count_nonzero((found > t0) & (found < t0 + 0.6))
        assert abs(n - true.size) <= 3, (t0, n, true.size)  # max(3, 5 %)
    # what is counted is a slip (inferred ones at their expected time)
    d = np.min(np.abs(found[:, None] - slips[None, :]), axis=1)
    assert np.mean(d <= 0.002) >= 0.95, d


def test_no_chirps_in_the_noise_alone(transients):
    _, _, noise = transients
    ev = _detect(NOISE_SCALE * noise)
    assert ev.in_burst.sum() == 0, ev.times_s[ev.in_burst]


#: White noise sd, m/s^2, at which the slips score 5-10 noise sds.
NOISE_SCALE = 13.0


@pytest.mark.parametrize("gain", [1.0, 4.0])
def test_seeds_skipped_by_the_quiet_rule_change_nothing(transients, monkeypatch, gain):
    """`chirp_trains(busy_s=)` tracks no chirp from a seed that `chirp_slips_outside`
    would drop (a speed-up only): the same events with and without it, on the weak
    transients and on strong ones (bursts and events everywhere before the seeds)."""
    from vag.pipeline.detectors import _chirp, periodic

    x, _, noise = transients
    signal = gain * x + NOISE_SCALE * noise
    fast = _detect(signal)
    original = _chirp.chirp_trains
    monkeypatch.setattr(periodic, "chirp_trains",
                        lambda *a, busy_s=None, **k: original(*a, **k))
    slow = _detect(signal)
    assert fast.times_s.size > 0
    for name in ("times_s", "burst_ids", "inferred", "sample_indices"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)


def test_a_chirp_with_a_missed_slip_before_its_last_one():
    """A weak transient as in ``eval_detect.py --case drift-patchy --first-seed 3000``
    (seed 3004, third motion: 7 slips scoring 4.6-7.5, gaps 17.3 ... 7.1 ms, the sixth slip
    below the gate): tracked from its second slip, the sixth inferred, the seventh found.
    Before, the end rule (last gap at most 0.8 of the first) took the gap between the last
    two *found* slips, 14.9 ms across the inferred one, and dropped the chirp (counted 0 of
    7); now a chirp ends at its last found slip that follows a found one (the candidate
    beyond a missed slot is as likely background) and the rule sees 8.4 of 11.9 ms."""
    from vag.pipeline.detectors._chirp import chirp_trains

    rng = np.random.default_rng(5)
    background = np.sort(rng.uniform(0.0, 1.4, 140))  # 100 / s, below the chirp gate
    slips = 1.2 + np.cumsum([0.0, 0.0119, 0.0098, 0.0084, 0.0077, 0.0072])
    slip_scores = np.array([5.8, 7.1, 6.4, 5.8, 3.0, 7.5])  # the fifth one missed
    times = np.concatenate((background, slips))
    scores = np.concatenate((rng.uniform(1.0, 4.5, background.size), slip_scores))
    order = np.argsort(times)
    chirps = chirp_trains(times[order], scores[order], gate=4.0, min_period_s=0.004,
                          slot_s=0.0015, slot_fraction=0.1)
    assert chirps, "no chirp"
    t = np.array([m[0] for m in chirps[0]])
    np.testing.assert_allclose(t, slips[:4], atol=1e-9)  # ends at its fourth slip


def _chirps_of(times, scores):
    from vag.pipeline.detectors._chirp import chirp_trains

    order = np.argsort(times)
    return chirp_trains(times[order], scores[order], gate=4.0, min_period_s=0.004,
                        slot_s=0.0015, slot_fraction=0.1)


def _quiet_background(rng, n=140, duration_s=1.4):
    """Candidates at 100 / s, all below the chirp gate (the knee at rest)."""
    return np.sort(rng.uniform(0.0, duration_s, n)), rng.uniform(1.0, 4.5, n)


def test_the_slot_after_a_missed_slip_is_wider():
    """Seed 4004's weak 6-slip transient (``eval_detect.py --case drift-patchy --first-seed
    4000``, the motion from 26.85 s; candidates as found there, relative to the first):
    its fourth slip scores 3.8 (missed, inferred) and the fifth lies 1.0 ms from where the
    phase fitted to the first three puts it, beyond the one-step slot (0.93 ms) but within
    the slot predicted two steps ahead (sqrt(2) wider). Counted 0 of 6 before; now all 6,
    the missed one inferred 0.4 ms from its break-away."""
    bg_t, bg_s = _quiet_background(np.random.default_rng(5))
    slips = 1.2 + np.array([0.0, 15.9, 28.3, 38.4, 47.1, 55.7]) * 1e-3
    slip_scores = np.array([5.3, 5.3, 6.8, 3.8, 5.2, 7.5])
    chirps = _chirps_of(np.concatenate((bg_t, slips)), np.concatenate((bg_s, slip_scores)))
    assert len(chirps) == 1, chirps
    t = np.array([m[0] for m in chirps[0]])
    inferred = np.array([m[1] < 0 for m in chirps[0]])
    assert t.size == 6 and inferred.tolist() == [False, False, False, True, False, False]
    np.testing.assert_allclose(t[~inferred], slips[[0, 1, 2, 4, 5]], atol=1e-9)
    assert abs(t[3] - slips[3]) < 1e-3


@pytest.mark.parametrize("extra_ms", [[4.6, 16.5], [6.0, 16.8, 25.9]])
def test_no_chirp_with_strong_peaks_between_its_slips(extra_ms):
    """The chirp of `test_a_chirp_with_a_missed_slip_before_its_last_one` with two or three
    candidates as strong as its slips between them: the knee sticks silently between two
    slips, so those are another train's, and the shrinking sequence is every few slips of
    it (on ``eval_real_background.py``'s constant-speed trains at 5 mm/s, gaps of 3, 3, 2.5
    and 2 periods made such chirps: abvag33 at 0 dB one false event). Kept before, none
    now; without the extra peaks it is kept (the test above)."""
    rng = np.random.default_rng(5)
    bg_t, bg_s = _quiet_background(rng)
    slips = 1.2 + np.cumsum([0.0, 0.0119, 0.0098, 0.0084, 0.0077, 0.0072])
    extra = 1.2 + np.array(extra_ms) * 1e-3
    times = np.concatenate((bg_t, slips, extra))
    scores = np.concatenate((bg_s, [5.8, 7.1, 6.4, 5.8, 3.0, 7.5], np.full(extra.size, 6.0)))
    assert _chirps_of(times, scores) == []
    clean = _chirps_of(np.concatenate((bg_t, slips)),
                       np.concatenate((bg_s, [5.8, 7.1, 6.4, 5.8, 3.0, 7.5])))
    assert len(clean) == 1


def test_a_lone_click_before_a_weak_transient_does_not_hide_it(transients):
    """A lone strong transient (a copy of the first slip's waveform at twice its size: an
    event, no burst) 0.15 s before each weak transient. A start transient starts from
    rest, but a lone event is no stick-slip, so the quiet rule asks for no burst there
    (`_chirp.busy_times`): each transient is counted within max(3, 5 %) as without it.
    With events in the quiet rule, 0, 3 and 11 of 16 (main of 34534a9; drift-patchy 5000
    at 34.65 s, a 12-slip transient behind two lone events, counted 4)."""
    x, slips, noise = transients
    signal = x.copy()
    first = slips[slips > STARTS_S[0]][0]
    i0 = round((first - 0.0005) * FS)
    slip = signal[i0:i0 + round(0.006 * FS)].copy()
    for t0 in STARTS_S:
        j = round((slips[slips > t0][0] - 0.15 - 0.0005) * FS)
        signal[j:j + slip.size] += 2 * slip
    ev = _detect(signal + NOISE_SCALE * noise)
    lone = ev.times_s[~ev.in_burst]
    found = ev.times_s[ev.in_burst]
    for t0 in STARTS_S:
        true = slips[(slips > t0) & (slips < t0 + 0.6)]
        click = true[0] - 0.15
        assert np.any(np.abs(lone - click) < 0.002), (t0, "the click is no event")
        n = np.count_nonzero((found > t0) & (found < t0 + 0.6))
        assert abs(n - true.size) <= 3, (t0, n, true.size)
