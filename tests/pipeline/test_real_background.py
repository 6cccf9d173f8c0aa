"""Period-aware bursts (issue 13): missed slips counted, and model slips on real knees.

The first tests use the exact solver's slips in white noise with some slips removed (a
burst 60-70 % detected); the last one is a small version of
``benchmarks/eval_real_background.py``: model bursts injected into openvag recordings
(skipped where the dataset, in shared/datasets beside the repository, is missing).
"""

from __future__ import annotations

import itertools
import zipfile
from pathlib import Path

import numpy as np
import pytest

from vag.config import load_config
from vag.model import ModelParams
from vag.pipeline.detect import detect_slips
from vag.pipeline.detectors.periodic import harmonic_period
from vag.simulate.inject import inject_burst, model_burst

PARAMS = ModelParams.from_config(load_config().model)
FS = 8000.0
OPENVAG_ZIP = Path("/work/shared/datasets/openvag/VAG_Signals89Share.zip")
if not OPENVAG_ZIP.exists():
    OPENVAG_ZIP = Path(__file__).resolve().parents[3] / "shared/datasets/openvag" / \
        "VAG_Signals89Share.zip"


def near(a: np.ndarray, b: np.ndarray, tol: float = 0.002) -> np.ndarray:
    if b.size == 0:
        return np.zeros(a.size, dtype=bool)
    return np.abs(a[:, None] - b[None, :]).min(axis=1) <= tol


def thinned_burst(rng, *, velocity_mm_s: float, keep: float, buried: float = 0.8):
    """Model slips (2 s) in weak white noise; a random (1 - keep) of them are missed:
    `buried` of those weakened to a quarter (below the event threshold, above the gate),
    the others removed."""
    burst = model_burst(PARAMS, velocity_mm_s=velocity_mm_s, duration_s=2.0,
                        sampling_rate=FS)
    x = np.zeros(round(3.0 * FS))
    i0 = round(0.5 * FS)
    acc = burst.acceleration.copy()
    slips = burst.breakaway_s
    # cut whole cycles out (from one break-away to the next) so that a removed slip leaves
    # no transient at all
    missed = rng.random(slips.size) > keep
    missed[:3] = missed[-3:] = False
    removed = missed & (rng.random(slips.size) > buried)
    for k in np.flatnonzero(missed):
        a = round(slips[k] * FS) - 2
        b = round(slips[k + 1] * FS) - 2 if k + 1 < slips.size else acc.size
        acc[a:b] *= 0.0 if removed[k] else 0.25
    x[i0:i0 + acc.size] += acc
    x += 0.08 * np.abs(burst.acceleration).max() * rng.standard_normal(x.size)
    return x, 0.5 + slips, missed, removed


# (At 5 mm/s, a 6.9 ms period, a weak slip 7 ms after a strong one is no candidate: the
# candidate is the largest peak within +- 4 ms, and the strong slip's decay is larger.)
@pytest.mark.parametrize("velocity_mm_s", [1.5, 2.5])
def test_a_70_percent_detected_burst_counts_right(velocity_mm_s):
    rng = np.random.default_rng(3)
    x, slips, missed, removed = thinned_burst(rng, velocity_mm_s=velocity_mm_s, keep=0.7)
    assert 0.2 < missed.mean() < 0.4 and removed.sum() >= 3
    ev = detect_slips(x, FS)
    strong = detect_slips(x, FS, gate_sigma=1e9)  # nothing gated: only the events
    assert near(slips[missed & ~removed], strong.times_s).mean() < 0.1
    assert ev.n_bursts == 1
    n = int(ev.bursts.n_events[0])
    assert abs(n - slips.size) <= max(3, 0.05 * slips.size), (n, slips.size)
    assert ev.bursts.counted_by == ("period",)
    inferred = ev.times_s[ev.inferred]
    # every missed slip is found below the threshold or inferred at its expected time
    assert int(ev.bursts.n_inferred[0]) == int(ev.inferred.sum()) > 0
    assert near(slips[missed], ev.times_s[ev.in_burst]).mean() >= 0.95
    assert near(slips[removed], inferred).mean() >= 0.9
    assert near(inferred, slips[missed]).mean() >= 0.9
    assert np.isnan(ev.amplitudes[ev.inferred]).all()
    assert not ev.inferred[~ev.in_burst].any()


def test_a_complete_burst_has_nothing_inferred():
    rng = np.random.default_rng(4)
    x, slips, _, _ = thinned_burst(rng, velocity_mm_s=2.5, keep=1.0)
    ev = detect_slips(x, FS)
    assert ev.n_bursts == 1 and not ev.inferred.any()
    assert ev.bursts.counted_by == ("events",)
    assert abs(int(ev.bursts.n_events[0]) - slips.size) <= 1


def test_random_events_form_no_periodic_burst():
    rng = np.random.default_rng(5)
    fs = 8000.0
    x = 0.01 * rng.standard_normal(round(20 * fs))
    times = np.sort(rng.uniform(0.5, 19.5, 300))  # ~15 clicks per s: gaps of all sizes
    ring = np.exp(-np.arange(48) / 12.0) * np.sin(2 * np.pi * 219 * np.arange(48) / fs)
    for t in times:
        i = round(t * fs)
        x[i:i + 48] += rng.uniform(0.5, 1.0) * ring
    ev = detect_slips(x, fs)
    assert ev.n_events >= 250
    # random clicks at this rate do chain within 250 ms; a few may look regular
    assert int(ev.in_burst.sum()) <= 0.1 * ev.n_events
    assert int(ev.inferred.sum()) <= 0.02 * ev.n_events


def _ring(x: np.ndarray, t_s: float, amplitude: float) -> None:
    """Add a click (a 219 Hz ring, 1.5 ms decay) at `t_s`."""
    n = np.arange(48)
    i = round(t_s * FS)
    x[i:i + 48] += amplitude * np.exp(-n / 12.0) * np.sin(2 * np.pi * 219 * n / FS)


def test_a_click_inside_a_train_is_no_slip_of_it():
    rng = np.random.default_rng(11)
    x, slips, _, _ = thinned_burst(rng, velocity_mm_s=2.5, keep=1.0)
    period = float(np.median(np.diff(slips)))
    t_click = slips[80] + 0.45 * period  # half-way between two slips, as strong as they are
    _ring(x, t_click, 3 * np.abs(x).max())
    ev = detect_slips(x, FS)
    assert ev.n_bursts == 1
    k = int(np.argmin(np.abs(ev.times_s - t_click)))
    assert abs(ev.times_s[k] - t_click) < 0.002 and ev.burst_ids[k] == -1
    assert abs(int(ev.bursts.n_events[0]) - slips.size) <= 1


def test_a_weak_peak_one_period_beyond_a_train_is_no_slip():
    rng = np.random.default_rng(12)
    x, slips, _, _ = thinned_burst(rng, velocity_mm_s=2.5, keep=1.0)
    period = float(np.median(np.diff(slips)))
    noise = detect_slips(x, FS).noise_levels
    after = slips[-1] + period
    # scoring ~6 noise sds: above the edge gate, far below the train's slips
    _ring(x, after, 6 * float(np.median(noise)))
    ev = detect_slips(x, FS)
    assert ev.n_bursts == 1
    assert not np.any(ev.in_burst & (np.abs(ev.times_s - after) < 0.002))
    assert abs(int(ev.bursts.n_events[0]) - slips.size) <= 1


@pytest.mark.parametrize("velocity_mm_s", [2.5, 5.0])
def test_periodicity_finds_a_burst_whose_slips_stay_below_the_threshold(velocity_mm_s):
    rng = np.random.default_rng(7)
    burst = model_burst(PARAMS, velocity_mm_s=velocity_mm_s, duration_s=2.0,
                        sampling_rate=FS)
    x = np.zeros(round(4 * FS))
    x[round(FS):round(FS) + burst.acceleration.size] += burst.acceleration
    x += 0.25 * np.abs(burst.acceleration).max() * rng.standard_normal(x.size)
    slips = 1.0 + burst.breakaway_s
    # the threshold alone: few events, no burst worth the name
    plain = detect_slips(x, FS, gate_sigma=1e9, periodicity_min_events=0)
    assert int(plain.in_burst.sum()) <= 0.05 * slips.size
    ev = detect_slips(x, FS)
    assert ev.n_bursts == 1 and ev.bursts.counted_by == ("periodicity",)
    n = int(ev.bursts.n_events[0])
    assert abs(n - slips.size) <= max(3, 0.05 * slips.size), (n, slips.size)
    assert near(ev.times_s[ev.in_burst & ~ev.inferred], slips).mean() >= 0.9
    assert not np.any(ev.in_burst & ((ev.times_s < 0.99) | (ev.times_s > 3.01)))


def test_harmonic_period_takes_the_period_not_its_half():
    gaps = 0.007 * np.array([1, 2, 1, 3, 1, 1, 2, 4, 1])
    p = harmonic_period(gaps, tolerance=0.1, max_multiple=8, min_fraction=0.5,
                        min_period_s=0.004)
    assert p == pytest.approx(0.007, rel=1e-9)
    assert np.isnan(harmonic_period(np.array([0.0051, 0.0173, 0.0411]), tolerance=0.05,
                                    max_multiple=2, min_fraction=1.0, min_period_s=0.004))


@pytest.mark.slow
def test_model_slips_on_real_knees_at_3_db():
    if not OPENVAG_ZIP.exists():
        pytest.skip("the openvag dataset is not available")
    with zipfile.ZipFile(OPENVAG_ZIP) as z:
        names = [f"VAG_Signals89/{n}" for n in ("novag1", "novag20", "novag40", "abvag1",
                                                "abvag15", "abvag30")]
        recordings = [np.loadtxt(z.open(n)) for n in names]
    rate = 2000.0
    recall, crepitus, count_ok, false = [], [], [], []
    for k, x in enumerate(recordings):
        base = detect_slips(x, rate)
        for v in (2.5, 5.0):
            burst = model_burst(PARAMS, velocity_mm_s=v, duration_s=2.0, sampling_rate=rate)
            inj = inject_burst(x, rate, burst, start_s=0.4 + 0.2 * k % 1.2, snr_db=3.0)
            ev = detect_slips(inj.mic, rate)
            found = ev.times_s[ev.in_burst & ~ev.inferred]
            recall.append(near(inj.breakaway_s, found).mean())
            span = ev.in_burst & (ev.times_s >= inj.start_s - 0.01) & (ev.times_s <= inj.end_s)
            sizes = np.bincount(ev.burst_ids[span]) if span.any() else np.zeros(1)
            crepitus.append(sizes.max() >= 5)
            err = int(span.sum()) - inj.breakaway_s.size
            count_ok.append(abs(err) <= max(3, 0.05 * inj.breakaway_s.size))
            false.append(int(np.sum(ev.in_burst & ~near(ev.times_s, inj.breakaway_s)
                                    & ~near(ev.times_s, base.times_s))))
    # measured (12 runs): median recall 0.89, crepitus 12/12, counts ok 6/12, no false
    # event in any run (17 in all before the off-grid, edge-level and phase rules); the
    # bounds leave a margin, the false events are the target (at most one per file)
    assert np.median(recall) >= 0.75, recall
    assert all(crepitus), crepitus
    assert np.mean(count_ok) >= 0.4, count_ok
    assert max(false) <= 1, false


def _injected_run(name: str, velocity_mm_s: float, start_s: float, snr_db: float):
    """One run of benchmarks/eval_real_background.py: (false burst events beyond the
    untouched recording, the run's events, the injection)."""
    if not OPENVAG_ZIP.exists():
        pytest.skip("the openvag dataset is not available")
    with zipfile.ZipFile(OPENVAG_ZIP) as z:
        x = np.loadtxt(z.open(f"VAG_Signals89/{name}"))
    rate = 2000.0
    burst = model_burst(PARAMS, velocity_mm_s=velocity_mm_s, duration_s=2.0,
                        sampling_rate=rate)
    inj = inject_burst(x, rate, burst, start_s=start_s, snr_db=snr_db, band_hz=(100.0, 900.0))
    base = detect_slips(x, rate)
    ev = detect_slips(inj.mic, rate)
    false = ev.in_burst & ~near(ev.times_s, inj.breakaway_s) & ~near(ev.times_s, base.times_s)
    return false, ev, inj


# Runs of benchmarks/eval_real_background.py that gained two false events at 12 dB before
# the weak ends of a burst were trimmed (`periodic._trim`): background events of the
# recording (8-16 noise sds) chained to a strong injected train (30-100 sds) by gaps of
# at most max_event_gap_ms, with gated peaks and inferred slips between them.
BACKGROUND_JOINS = [("abvag13", 2.5, 0.888026685736516),
                    ("abvag29", 1.5, 1.3935646243444595)]


@pytest.mark.parametrize(("name", "velocity_mm_s", "start_s"), BACKGROUND_JOINS)
def test_background_events_before_a_strong_train_do_not_join_it(name, velocity_mm_s,
                                                                  start_s):
    false, ev, inj = _injected_run(name, velocity_mm_s, start_s, 12.0)
    truth = inj.breakaway_s
    # 2 before (a gated background peak and an inferred slip, or two gated peaks)
    assert int(false.sum()) == 0, ev.times_s[false]
    # the recording's own events before the train are no cycles of it
    span = ev.in_burst & (ev.times_s < inj.start_s - 0.01)
    assert not span.any(), ev.times_s[span]
    found = ev.times_s[ev.in_burst & ~ev.inferred]
    assert near(truth, found).mean() >= 0.98


# Runs of benchmarks/eval_real_background.py whose trains were taken off their phase
# (issue 13; the false events before, in brackets):
# - joins on the median of an end's gaps, a multiple of the period where slips are missed
#   (`periodic._fitted_grid`): novag14 (3 inferred 2-3.3 ms off), abvag15 (2);
# - half the period, an inferred slip half-way in one-period gaps (`_refit_inferred`):
#   abvag4 (6);
# - a piece half a period off between two trains (`_off_phase`): abvag19 (2).
# The last number: the share of true slips with a counted event (found or inferred) within
# 2 ms before those rules (0.519, 0.185, 1.000 and 0.986 with them).
OFF_PHASE = [("novag14", 5.0, 1.2650944698876845, 0.0, 3, 0.488),
             ("abvag15", 5.0, 0.7306712804260647, 0.0, 2, 0.174),
             ("abvag4", 1.5, 0.4842792549309832, 0.0, 6, 1.000),
             ("abvag19", 5.0, 0.5089949723148284, 6.0, 2, 0.976)]


@pytest.mark.parametrize(("name", "velocity_mm_s", "start_s", "snr_db", "before", "recall"),
                         OFF_PHASE)
def test_slips_are_not_inferred_off_the_trains_phase(name, velocity_mm_s, start_s, snr_db,
                                                     before, recall):
    false, ev, inj = _injected_run(name, velocity_mm_s, start_s, snr_db)
    truth = inj.breakaway_s
    assert int(false.sum()) <= 1, (before, ev.times_s[false])
    assert int(np.sum(false & ev.inferred)) == 0, ev.times_s[false & ev.inferred]
    # and the train is counted no worse than before
    assert near(truth, np.sort(ev.times_s[ev.in_burst])).mean() >= recall - 0.001


def _rules():
    """The period rules of the shipped [detect] defaults, as detection builds them."""
    from vag.pipeline.detect import _period_rules, _resolve

    return _period_rules(_resolve("envelope", {}))


def test_fitted_grid_numbers_the_slips_and_checks_an_octave_below():
    from vag.pipeline.detectors.periodic import _fitted_grid

    rules = _rules()
    rng = np.random.default_rng(2)
    period = 0.00692
    n = np.array([0, 1, 4, 5, 7, 8, 13, 14, 15, 26])  # missed slips: gaps of 1-11 periods
    t = 1.0 + n * period + rng.uniform(-0.0008, 0.0008, n.size)  # 2 kHz onset jitter
    p, first, last, half = _fitted_grid(t, np.array([]), rules)
    # the median gap is 1.2 periods here; the fit is within 2 %
    assert p == pytest.approx(period, rel=0.02)
    assert last - first == pytest.approx(26 * p, rel=1e-9)
    assert half == 0.0
    # every other slip missed, the gaps even multiples: 2 P, unless the half-way slots hold
    # gated candidates, then P
    t2 = 1.0 + np.arange(0, 20, 2) * 0.009
    assert _fitted_grid(t2, np.array([]), rules)[0] == pytest.approx(0.018)
    odd = 1.0 + np.arange(1, 19, 2) * 0.009
    assert _fitted_grid(t2, odd, rules)[0] == pytest.approx(0.009)


def test_fitted_grid_keeps_no_phase_across_a_gap_of_no_whole_number_of_periods():
    from vag.pipeline.detectors.periodic import _fitted_grid

    rules = _rules()
    period = 0.02628  # a train seen at three times its 8.76 ms period (3.5 mm/s)
    # found slips three periods apart, then eleven (3.67 of the grid's periods), then three
    n = np.concatenate((np.arange(0, 12, 3), 11 + np.arange(9, 21, 3))) / 3
    t = 2.0 + n * period
    p, first, last, _ = _fitted_grid(t, np.array([]), rules)
    # numbered across that gap as four, the one line bent the period to 0.96 of it
    assert p == pytest.approx(period, rel=1e-6)
    assert first == pytest.approx(t[0]) and last == pytest.approx(t[-1])


# A run of benchmarks/eval_real_background.py (3.5 mm/s, 0 dB): two periodicity bursts of a
# train seen at three times its period, eleven true periods apart, joined on that bent
# period with three inferred slips, two of them 2.6-3.8 ms off (`periodic._fitted_grid`)
def test_no_slips_are_inferred_on_a_period_bent_by_a_gap():
    false, ev, _ = _injected_run("novag49", 3.5, 1.5768522468650323, 0.0)
    assert int(false.sum()) <= 1, ev.times_s[false]
    assert int(np.sum(false & ev.inferred)) == 0, ev.times_s[false & ev.inferred]


# Runs of benchmarks/eval_real_background.py (`--seed 1` and `--seed 2`) in which two
# background peaks of the recording (a transient and its echo, 11-14 noise sds) sat
# between two slips of a regular train, each no whole number of periods from them while the
# stretch across them is one period: 2 false events before, none with
# `periodic._off_grid_runs` (the one-slip rule, `_on_grid`, takes only one such peak).
OFF_GRID_PAIRS = [("novag44", 1.5, 0.8176293687564897, 12.0),
                  ("novag30", 2.5, 1.2845067178505096, 6.0)]


@pytest.mark.parametrize(("name", "velocity_mm_s", "start_s", "snr_db"), OFF_GRID_PAIRS)
def test_two_peaks_between_two_slips_are_no_slips_of_the_train(name, velocity_mm_s, start_s,
                                                               snr_db):
    _assert_no_false_event(*_injected_run(name, velocity_mm_s, start_s, snr_db), recall=0.98)


def _assert_no_false_event(false, ev, inj, *, recall: float) -> None:
    """No false event in an injected run, the train found (`recall`) and counted within
    max(3, 5 %)."""
    assert int(false.sum()) == 0, ev.times_s[false]
    found = ev.times_s[ev.in_burst & ~ev.inferred]
    assert near(inj.breakaway_s, found).mean() >= recall
    _assert_counted(ev, inj)


def _assert_counted(ev, inj) -> None:
    """The burst events over the injected train count it within max(3, 5 %)."""
    truth = inj.breakaway_s
    span = ev.in_burst & (ev.times_s >= inj.start_s - 0.01) & (ev.times_s <= inj.end_s + 0.01)
    assert abs(int(span.sum()) - truth.size) <= max(3, 0.05 * truth.size)


def test_off_grid_runs_puts_the_grid_back_across_missed_slips():
    from vag.pipeline.detectors.periodic import _off_grid_runs

    rules = _rules()
    period = 0.00876
    slips = 1.0 + period * np.arange(30)
    # slips 11-13 missed, a click and its echo at 1.4 and 2.6 periods after slip 10
    clicks = slips[10] + period * np.array([1.45, 2.55])
    times = np.sort(np.concatenate((np.delete(slips, [11, 12, 13]), clicks)))
    scores = np.full(times.size, 10.0)
    members = [(float(t), n) for n, t in enumerate(times)]
    # the slots within 4 ms of a click are masked (no weaker peak can show there); slip
    # 12's slot, 4.8 ms from both, is not: without a gated candidate there the stretch is
    # left as it is
    weak = np.flatnonzero(scores > rules.gate)
    assert _off_grid_runs(members, times, weak, scores, rules) == members
    # with a weaker peak in that slot, the clicks leave and the four periods hold 3 slips
    times2 = np.sort(np.append(times, slips[12] + 0.0002))
    scores2 = np.where(np.isin(times2, slips[12] + 0.0002), 5.0, 10.0)
    members2 = [(float(t), n) for n, t in enumerate(times2) if t != slips[12] + 0.0002]
    out = _off_grid_runs(members2, times2, np.flatnonzero(scores2 > rules.gate), scores2,
                         rules)
    t_out = np.array([m[0] for m in out])
    assert not np.any(np.isin(clicks, t_out))
    assert t_out.size == slips.size
    assert np.abs(t_out - slips).max() <= 0.0005
    assert sum(m[1] < 0 for m in out) == 2  # slips 11 and 13 inferred, 12 found


# A run of benchmarks/eval_real_background.py (`--seed 2`; 2 false events at every SNR
# before): the recording's own event (31 noise sds) 92 ms before a strong train (60 sds)
# joins its run of events; the slots of that 8-period gap held two gated background peaks
# (6.3 and 4.1 sds) but too few for a train (`min_found_fraction`), and the run, counted by
# its events, kept them. Now only gated peaks as strong as the train's slips can be
# (`periodic._edge_floor`) stay there.
@pytest.mark.parametrize("snr_db", [12.0, 3.0])
def test_weak_peaks_in_the_empty_slots_of_a_regular_run_are_no_slips(snr_db):
    _assert_no_false_event(*_injected_run("novag15", 2.5, 1.3087849717741527, snr_db),
                           recall=0.99)


def test_octave_above_doubles_a_period_whose_odd_slots_are_the_backgrounds():
    from vag.pipeline.detectors.periodic import _octave_above

    rules = _rules()
    rng = np.random.default_rng(5)
    period = 0.01744  # 1.5 mm/s
    slips = 1.0 + period * np.arange(40) + rng.uniform(-0.0003, 0.0003, 40)
    found = np.sort(np.delete(slips, [5, 6, 17, 30]))
    stray = slips[12] + 0.5 * period  # the recording's event half-way between two slips
    t = np.sort(np.append(found, stray))
    # numbered on P / 2 (the local period that the stray's two half gaps gave): the odd
    # slots hold only the stray, so the period is P
    assert _octave_above(t, t, rules, period=period / 2) == pytest.approx(period, rel=0.01)
    # a train of that half period whose missed slips do not depend on their parity stays
    half = 1.0 + 0.5 * period * np.arange(80)
    kept = np.sort(rng.choice(half, 50, replace=False))
    assert _octave_above(kept, kept, rules, period=period / 2) == pytest.approx(
        period / 2, rel=0.01)
    # and so does a train found in every slot
    assert _octave_above(slips, slips, rules, period=period) == pytest.approx(period, rel=0.01)


# A run of benchmarks/eval_real_background.py (`--seed 2`): the recording's own events
# half-way between two slips of a 1.5 mm/s train made its local period P / 2, and the fills
# put an inferred slip half-way in its one-period gaps (8 false events, all inferred, before
# `periodic._octave_above`).
def test_inferred_slips_are_not_put_half_way_between_the_slips():
    false, ev, inj = _injected_run("novag1", 1.5, 1.0575625848007857, 0.0)
    assert int(false.sum()) <= 1, ev.times_s[false]
    _assert_counted(ev, inj)


def test_a_join_measures_its_gap_in_the_more_certain_period():
    from vag.pipeline.detectors.periodic import _period_weight, _whole_periods

    rules = _rules()
    period = 0.01744
    train = 1.0 + period * np.arange(9)
    piece = np.array([0.80, 0.818, 0.8395])  # three events at 1.03 and 1.23 periods
    w_piece, w_train = _period_weight(piece, 0.01975), _period_weight(train, period)
    assert (w_piece, w_train) == (2.0, 60.0)
    # a gap of 6.4 train periods: whole in the plain mean of the two periods, not in the
    # train's (the piece's own from two gaps)
    assert _whole_periods(0.112, 0.01975, period, rules) == 6
    assert _whole_periods(0.112, 0.01975, period, rules, w0=w_piece, w1=w_train) == 0
    # two ends of equal weight: as before
    assert _whole_periods(6 * period, period, period, rules, w0=60.0, w1=60.0) == 6


# A run of benchmarks/eval_real_background.py (`--seed 1`): a head piece of the recording's
# events (24 and 10 noise sds, 18-21.5 ms apart) 6.4 periods before a 1.5 mm/s train was
# joined to it on the plain mean of the two ends' periods (6.0 of it) with five slips
# inferred between (7 false events before, 4 inferred; 2 now, none inferred).
def test_a_head_piece_of_background_events_is_not_joined_on_its_own_period():
    false, ev, inj = _injected_run("novag43", 1.5, 1.4022937470713461, 3.0)
    assert int(np.sum(false & ev.inferred)) == 0, ev.times_s[false & ev.inferred]
    assert int(false.sum()) <= 2, ev.times_s[false]
    before = ev.in_burst & (ev.times_s < inj.breakaway_s[0] - 0.004)
    first = ev.burst_ids[np.argmin(np.abs(ev.times_s - inj.breakaway_s[0]))]
    assert not np.any(ev.burst_ids[before] == first), ev.times_s[before]


def test_an_end_group_off_the_trains_grid_across_an_empty_gap_is_dropped():
    from vag.pipeline.detectors.periodic import _off_grid_ends

    rules = _rules()
    period = 0.01133
    train = [(1.0 + period * k, 10 + k) for k in range(30)]

    def head(gap_periods):
        t = 1.0 - gap_periods * period
        return [(t - 0.0125, 1), (t, 2)]

    # 4.55 periods before the first slip, nothing between: not the train's slips
    assert _off_grid_ends(head(4.55) + train, np.array([]), rules) == train
    # 5 periods (missed slips on the grid) or a speed ramp's 2.3: kept
    for gap in (5.0, 2.3):
        assert _off_grid_ends(head(gap) + train, np.array([]), rules) == head(gap) + train
    # the same after the last slip
    tail = [(train[-1][0] + 4.6 * period, 50), (train[-1][0] + 4.6 * period + 0.012, 51)]
    assert _off_grid_ends(train + tail, np.array([]), rules) == train
    # but a lone slip there may be a motion's last, the knee slowing down: kept
    assert _off_grid_ends(train + tail[:1], np.array([]), rules) == train + tail[:1]


# Runs of benchmarks/eval_real_background.py (`--seed 2`) with the recording's events at a
# train's end across an empty gap of no whole number of periods: novag11 (a piece of the
# periodicity, two peaks 4.6 periods before the first slip, merged with the train at its
# first slip; 2 false events before `periodic._off_grid_ends`).
OFF_GRID_ENDS = [("novag11", 2.5, 1.064360688726464)]


@pytest.mark.parametrize(("name", "velocity_mm_s", "start_s"), OFF_GRID_ENDS)
def test_background_off_the_grid_at_a_trains_end_is_no_slip_of_it(name, velocity_mm_s,
                                                                    start_s):
    false, ev, inj = _injected_run(name, velocity_mm_s, start_s, 3.0)
    assert int(false.sum()) == 0, ev.times_s[false]
    # nothing counted in the 0.2 s on either side of the train (the recording's own bursts
    # lie farther)
    t = ev.times_s
    outside = ev.in_burst & (((t < inj.start_s - 0.01) & (t > inj.start_s - 0.2))
                             | ((t > inj.end_s + 0.01) & (t < inj.end_s + 0.2)))
    assert not outside.any(), t[outside]


def test_a_sparse_piece_off_a_trains_grid_beside_it_is_no_burst():
    from vag.pipeline.detectors.periodic import _sparse_beside

    rules = _rules()
    period = 0.00692  # 5 mm/s
    train = [(1.0 + period * k, 100 + k) for k in range(30)]
    # the recording's peaks before the train, 1.8-2.6 periods apart, 11.6 periods before
    # its first slip, nothing gated in the slots between them
    head = [(1.0 - 0.0805 - d, n) for n, d in enumerate((0.0455, 0.033, 0.015, 0.0))]
    bursts, kinds = [head, train], ["periodicity", "periodicity"]
    assert _sparse_beside(bursts, kinds, np.array([]), rules) == [True, False]
    # on the train's grid (12 periods before it) it may be a faint stretch of the train
    on = [(t - 0.4 * period, c) for t, c in head]
    assert _sparse_beside([on, train], kinds, np.array([]), rules) == [False, False]
    # ... and so it is where its missed slots show weaker peaks
    t = np.array([m[0] for m in head])
    slots = np.sort(np.concatenate([a + (b - a) * np.arange(1, round((b - a) / period))
                                    / round((b - a) / period) for a, b in itertools.pairwise(t)]))
    assert _sparse_beside(bursts, kinds, slots, rules) == [False, False]
    # a regular run of events is judged by its own rules
    assert _sparse_beside(bursts, ["events", "period"], np.array([]), rules) == [False, False]


# Runs of benchmarks/eval_real_background.py (`--seed 2`, 5 mm/s, 3 dB) in which the
# periodicity took the recording's peaks before the train (gaps of 1.8-3 train periods,
# 80 and 129 ms before its first slip) from a frame the train's start reaches into, and
# the piece cut off at the empty gap stayed a burst (3 and 2 false events before
# `periodic._sparse_beside`, none now).
SPARSE_PIECES = [("novag17", 5.0, 1.3131756572635203), ("abvag17", 5.0, 0.316552796308887)]


@pytest.mark.parametrize(("name", "velocity_mm_s", "start_s"), SPARSE_PIECES)
def test_a_sparse_piece_of_background_before_a_train_is_no_burst(name, velocity_mm_s, start_s):
    _assert_no_false_event(*_injected_run(name, velocity_mm_s, start_s, 3.0), recall=0.94)


# A strong peak hides the weaker ones near it: a candidate is the largest peak within
# min_separation_ms, and no bump on a larger peak's flank beyond that (`_window_peaks`).
# The flank falls as exp(-|dt| / decay) of the template's decay, so a slip as strong as
# the train's does not show within `periodic._shadow` of a peak `ratio` times stronger.
# Measured (20 kHz, one-sample steps, ratios 1.5-30; the reach 5.09-13.14 ms): after the
# peak the slip shows from 4.10-12.25 ms (envelope) and 5.25-13.90 ms (matched), within
# 0.99 ms of the reach; before it from 4.25-7.00 ms and 5.60-11.80 ms.
@pytest.mark.parametrize("method", ["envelope", "matched"])
@pytest.mark.parametrize("ratio", [1.5, 3.0, 10.0, 30.0])
def test_a_slip_shows_beside_a_stronger_peak_from_the_edge_of_its_shadow(method, ratio):
    from vag.pipeline.detect import _period_rules, _resolve
    from vag.pipeline.detectors.periodic import _shadow

    rules = _period_rules(_resolve(method, {}))
    reach = float(_shadow(np.array([10.0 * ratio]), 10.0, rules)[0])
    rate = 20_000.0
    w, xi = PARAMS.natural_frequency_rad_s, PARAMS.damping_ratio  # the template's
    k = np.arange(round(0.04 * rate)) / rate
    shape = np.exp(-xi * w * k) * np.cos(w * np.sqrt(1 - xi**2) * k)

    def first_shown(before: bool) -> float:
        """The least distance (s, in 0.25 ms steps from 2 ms inside the reach) at which
        the slip is found."""
        for dt in reach + np.arange(-0.002, 0.0041, 0.00025):
            x = 1e-4 * np.random.default_rng(0).standard_normal(round(0.2 * rate))
            big = round(0.08 * rate)
            slip = big + round((-dt if before else dt) * rate)
            x[big:big + shape.size] += ratio * shape
            x[slip:slip + shape.size] += shape
            if np.any(np.abs(detect_slips(x, rate, method=method).times_s - slip / rate)
                      < 0.001):
                return float(dt)
        return np.inf

    # after the peak, for both detectors: from the reach, within 1 ms (measured: 0.99 ms at
    # most) and the scan's 0.25 ms step
    assert abs(first_shown(before=False) - reach) <= 0.00125
    # before it the matched filter's flank is much the same (the template's autocorrelation
    # is symmetric); the Hilbert envelope rises within the onset, so its shadow before a
    # peak is shorter: the reach is an upper bound there (a slot taken as masked that may
    # not be: no evidence asked where there could be some)
    shown = first_shown(before=True)
    assert shown <= reach + 0.00125
    if method == "matched":
        assert shown >= reach - 0.0015  # (measured: 1.34 ms inside it at most)


# Runs of benchmarks/eval_real_background.py (`--seed 0`, 3 dB) with false events inside
# a regular train. novag48 at 3.5 mm/s: a slip on a background transient of the recording
# (80 noise sds) gave one peak 2.1 ms off the grid, and the slot after it lay in that
# peak's shadow (no weaker peak can show there): 1.22 and 1.67 local periods in gaps of
# whole samples at 2 kHz, 1.27 and 1.73 of the stretch's own; 2 false events before
# (`periodic._off_grid_runs` with `_shadow`). abvag24 at 2.5 mm/s: three background events
# 2.0-2.7 ms late, one period apart, chained into the train while its own slip between
# them (20 sds, on the grid) was left out; 4 false events before (`_shifted_runs`).
def test_a_slip_on_a_strong_background_peak_is_put_back_on_the_grid():
    _assert_no_false_event(*_injected_run("novag48", 3.5, 0.3512871931271653, 3.0),
                           recall=0.95)


def test_background_events_shifted_off_the_grid_are_no_run_of_the_train():
    false, ev, inj = _injected_run("abvag24", 2.5, 0.9030418036862597, 3.0)
    assert int(false.sum()) == 0, ev.times_s[false]
    # the train's own slip between them, 20 noise sds on the grid, is one of its slips now
    truth = inj.breakaway_s
    own = truth[np.argmin(np.abs(truth - 1.7396))]
    assert np.any(ev.in_burst & (np.abs(ev.times_s - own) <= 0.0005) & ~ev.inferred)
    # (the train is counted 9 short, as before: its missed slips elsewhere)


def test_shifted_runs_put_a_run_of_background_events_back_on_the_grid():
    from vag.pipeline.detectors.periodic import _shifted_runs

    rules = _rules()
    period = 0.01133  # 2.5 mm/s
    slips = 1.0 + period * np.arange(30)
    # slips 11-15 missed; background events 2.3 ms late in slots 11, 12 and 15 (one period
    # apart), and slip 13 found but left out of the burst
    late = slips[[11, 12, 15]] + 0.0023
    times = np.sort(np.concatenate((np.delete(slips, [11, 12, 14, 15]), late)))
    scores = np.full(times.size, 12.0)
    scores[np.isin(times, slips[13])] = 20.0
    weak = np.flatnonzero(scores > rules.gate)
    members = [(float(t), n) for n, t in enumerate(times) if t != slips[13]]
    out = _shifted_runs(members, times, weak, scores, rules)
    t_out = np.array([m[0] for m in out])
    assert not np.any(np.isin(late, t_out))
    assert t_out.size == slips.size
    assert np.abs(t_out - slips).max() <= 0.0002
    assert [m[1] < 0 for m in out].count(True) == 4  # slips 11, 12, 14, 15; 13 found
    # a run that is the train's own phase moving (its period changing for good) stays
    drift = np.sort(np.concatenate((slips[:12], slips[12:] + 0.0023)))
    members = [(float(t), n) for n, t in enumerate(drift)]
    s2 = np.full(drift.size, 12.0)
    assert _shifted_runs(members, drift, np.arange(drift.size), s2, rules) == members
    # and without the grid's evidence (no peak in the slots the run does not mask) too
    times3 = np.sort(np.concatenate((np.delete(slips, [11, 12, 13, 14, 15]), late)))
    members = [(float(t), n) for n, t in enumerate(times3)]
    s3 = np.full(times3.size, 12.0)
    assert _shifted_runs(members, times3, np.arange(times3.size), s3, rules) == members


def test_octave_above_triples_a_period_whose_slots_off_every_third_are_the_backgrounds():
    from vag.pipeline.detectors.periodic import _octave_above

    rules = _rules()
    rng = np.random.default_rng(6)
    period = 0.01744  # 1.5 mm/s
    slips = 1.0 + period * np.arange(40) + rng.uniform(-0.0003, 0.0003, 40)
    found = np.sort(np.delete(slips, [5, 17, 30]))
    # the recording's events a third and two thirds of a period after a few slips
    stray = np.concatenate([slips[[8, 20]] + period / 3, slips[[12, 25]] + 2 * period / 3])
    t = np.sort(np.concatenate((found, stray)))
    # numbered on P / 3, the slots off every third hold only the strays: the period is P
    assert _octave_above(t, t, rules, period=period / 3) == pytest.approx(period, rel=0.01)
    # a train of that third of the period stays, found in any of its slots
    third = 1.0 + period / 3 * np.arange(120)
    kept = np.sort(rng.choice(third, 80, replace=False))
    assert _octave_above(kept, kept, rules, period=period / 3) == pytest.approx(
        period / 3, rel=0.01)


# A run of benchmarks/eval_real_background.py (`--seed 0`, 1.5 mm/s, 0 dB): the found
# gaps next to a run of inferred slips, with the recording's events among them, took a
# harmonic period of a third of the train's, and the run was re-filled with five slips in
# two periods (4 false events before; `periodic._octave_above`'s twelfth).
def test_no_slips_are_inferred_on_a_third_of_the_period():
    false, ev, _ = _injected_run("novag35", 1.5, 1.593227429110304, 0.0)
    assert int(false.sum()) == 0, ev.times_s[false]


# A run of benchmarks/eval_real_background.py (`--seed 2`, 3.5 mm/s, 3 dB): two of the
# recording's events (8.7 and 11.3 noise sds, 38 ms apart) after the train, reached across
# five slots inferred past its last slip; 5 false events before (`periodic._trim`'s groups).
def test_a_group_of_background_events_across_missed_slots_after_a_train_is_no_part_of_it():
    false, ev, inj = _injected_run("abvag11", 3.5, 1.0568295030768013, 3.0)
    assert int(false.sum()) == 0, ev.times_s[false]
    after = ev.times_s - inj.breakaway_s[-1]
    assert not np.any(ev.in_burst & (after > 0.005) & (after < 0.2))  # (the recording's own
    # burst at 3.52-3.60 s, in the untouched recording too, stays)


def test_trim_takes_off_a_small_group_across_missed_slots_a_train_seldom_leaves():
    from vag.pipeline.detectors.periodic import END_GROUP_CHANCE, _trim

    rules = _rules()
    t = 1.0 + 0.00876 * np.arange(40)
    scores = np.full(t.size, 10.0)

    def burst(inferred: list[int]) -> list[tuple[float, int]]:
        return [(float(x), -1 if n in inferred else n) for n, x in enumerate(t)]

    # a train found in 37 of 40 slots: two found slips after three inferred are no part of
    # it ((3/40)^3 is far under END_GROUP_CHANCE); where a burst is cut (the first pass),
    # groups are left to the last one
    assert END_GROUP_CHANCE > (3 / 40) ** 3
    assert _trim(burst([35, 36, 37]), scores, rules, groups=True)[-1][1] == 34
    assert _trim(burst([35, 36, 37]), scores, rules)[-1][1] == 39
    assert _trim(burst([2, 3, 4]), scores, rules, groups=True)[0][1] == 5
    # a lone slip after one inferred: taken off either way (max_edge_missed_slips = 0)
    assert _trim(burst([38]), scores, rules)[-1][1] == 37
    # three found slips are a train of their own (min_burst_events): kept
    assert _trim(burst([34, 35, 36]), scores, rules, groups=True)[-1][1] == 39
    # a sparse train (half its slots inferred, every other one) leaves such runs often:
    # a group of two across three inferred slips stays
    sparse = [n for n in range(0, 34) if n % 2] + [35, 36, 37]
    assert END_GROUP_CHANCE <= 0.5 ** 3
    assert _trim(burst(sparse), scores, rules, groups=True)[-1][1] == 39


# abvag3 at 2.5 mm/s, 3 dB (`--seed 1` of benchmarks/eval_real_background.py): a
# periodicity stretch over the train's start left, once the train's own burst took its
# span, three of the recording's events before it (1.348, 1.355, 1.382 s; gaps of 7 and
# 27 ms against the train's 11.3) as a burst of their own: 2 false events before. A
# periodicity burst of fewer than ``periodicity_min_events`` slips that the bridges and
# fills leave alone is a burst only where it is regular by itself (the rule of step 5).
def test_a_few_background_events_left_of_a_periodicity_stretch_are_no_burst():
    _assert_no_false_event(*_injected_run("abvag3", 2.5, 1.3561792694646848, 3.0),
                           recall=0.95)
