"""The periodicity on the gated peaks goes on only from a burst (issue 13).

Where a train fades into a friction patch its slips score 4-5.5 noise sds: above
``gate_sigma`` but too few per frame above ``periodicity_gate_sigma`` to be measured, so the
periodicity now goes on from the bursts on the gated peaks (`periodic._anchored_stretches`;
`tests/pipeline/test_drift_patchy.py` has the long patchy motion it is for). The
background's gated peaks share some lag by chance: they must start nothing, and a stretch
must not go on past a train's end into them.
"""

from __future__ import annotations

import numpy as np
import pytest

from vag.pipeline.detect import _period_rules, _resolve
from vag.pipeline.detectors import periodic

RULES = _period_rules(_resolve("envelope", {}))
PERIOD_S = 0.012


def _background(rng: np.random.Generator, rate_hz: float, a: float, b: float):
    """Poisson peaks between `a` and `b` s scoring 4-6 noise sds (all above the gate, a
    quarter above the periodicity gate), onsets on a 0.05 ms grid."""
    t = np.round(np.sort(rng.uniform(a, b, rng.poisson(rate_hz * (b - a)))), 5)
    return t, rng.uniform(RULES.gate, 6.0, t.size)


@pytest.mark.parametrize("seed", range(4))
def test_dense_gated_background_alone_is_no_burst(seed):
    times, scores = _background(np.random.default_rng(seed), 40.0, 0.0, 20.0)
    tracked = periodic.track_bursts(times, scores, np.zeros(0, dtype=np.int64), RULES,
                                    span_s=(0.0, 20.0))
    # (the start-transient tracker, `_chirp`, finds 4-slip chirps in one of these four
    # 20 s stretches, on main of 42a1fd6 too; not the periodicity's)
    assert "periodicity" not in tracked.counted_by, tracked.counted_by


@pytest.mark.parametrize("seed", range(4))
def test_no_stretch_past_a_trains_end_into_the_background(seed):
    """1 s of events at 12 ms (scores 10-14), then 5 s of dense gated background: nothing
    counted past the train's last slip but at most one peak a period or two on."""
    rng = np.random.default_rng(100 + seed)
    train = np.arange(0.5, 1.5, PERIOD_S)
    noise, noise_scores = _background(rng, 40.0, 0.0, 6.5)
    times = np.concatenate((np.round(train, 5), noise))
    scores = np.concatenate((rng.uniform(10.0, 14.0, train.size), noise_scores))
    order = np.argsort(times, kind="stable")
    times, scores = times[order], scores[order]
    tracked = periodic.track_bursts(times, scores, np.flatnonzero(scores > 8.0), RULES,
                                    span_s=(0.0, 6.5))
    t = tracked.times_s[tracked.burst_ids >= 0]
    assert np.count_nonzero(t > train[-1] + 2.5 * PERIOD_S) <= 1, t[t > train[-1]]
    assert np.count_nonzero((t >= train[0] - 1e-3) & (t <= train[-1] + 1e-3)) >= train.size


@pytest.mark.parametrize("seed", range(4))
def test_train_whose_missed_slips_leave_no_peak_is_counted(seed):
    """A 1 s train at 7.5 ms of which 7 slips in 10 score 6-7.5 noise sds (above the
    periodicity gate, below the threshold) and the others leave no candidate at all (seed
    4001 of ``eval_detect.py --case drift-patchy --first-seed 4000`` at 75.6-76.1 s). Its
    frames are periodic, but the share of found slips was taken over the filled slots
    only, all empty here, and the stretch was dropped (main of f8ea462: 51, 0, 124, 59 of
    134 counted); over the whole grid it is 0.7 (`periodic._stretch_slips`)."""
    rng = np.random.default_rng(200 + seed)
    train = np.arange(1.0, 2.0, 0.0075)
    seen = rng.uniform(size=train.size) < 0.7
    t = np.round(train[seen] + rng.normal(0.0, 1e-4, seen.sum()), 5)
    noise = np.round(np.sort(rng.uniform(0.0, 3.0, 30)), 5)  # below the gate
    times = np.concatenate((t, noise))
    scores = np.concatenate((rng.uniform(6.0, 7.5, t.size), rng.uniform(1.0, 3.5, noise.size)))
    order = np.argsort(times, kind="stable")
    tracked = periodic.track_bursts(times[order], scores[order], np.zeros(0, dtype=np.int64),
                                    RULES, span_s=(0.0, 3.0))
    got = tracked.times_s[tracked.burst_ids >= 0]
    inside = (got >= train[0] - 1e-3) & (got <= train[-1] + 1e-3)
    assert 0.55 * train.size <= np.count_nonzero(inside) <= train.size, np.count_nonzero(inside)
    assert np.all(inside), got[~inside]


def _patch_in_a_run(rng: np.random.Generator, seen: float = 0.7):
    """A 2 s regular run of events at 13.9 ms (scores 10-14) whose period steps to 8.15 ms
    for 0.2 s after its 0.8 s point (seed 8001 of the drift-patchy case at 74.72 s): there
    `seen` of the patch's slips score 4-7.5 noise sds (above the gate, below the
    threshold), its first, eleventh and last 9-11 (strong, as the patch's strongest are:
    the run goes on across it on them, gaps of 81.5 and 114 ms, 5.86 and 8.2 of the run's
    period), the rest leave no candidate; below-gate background peaks throughout."""
    head = 1.0 + 0.0139 * np.arange(58)
    patch = head[-1] + 0.00815 * np.arange(1, 26)
    tail = patch[-1] + 0.0139 * np.arange(1, 58)
    strong = np.zeros(patch.size, dtype=bool)
    strong[[0, 10, -1]] = True
    keep = (rng.uniform(size=patch.size) < seen) | strong
    noise = np.sort(rng.uniform(0.5, 3.5, 300))
    times = np.concatenate((head, patch[keep], tail, noise))
    scores = np.concatenate((rng.uniform(10.0, 14.0, head.size),
                             np.where(strong[keep], rng.uniform(9.0, 11.0, keep.sum()),
                                      rng.uniform(4.0, 7.5, keep.sum())),
                             rng.uniform(10.0, 14.0, tail.size),
                             rng.uniform(0.5, 3.5, noise.size)))
    times = np.round(times + rng.normal(0.0, 5e-5, times.size), 5)
    order = np.argsort(times, kind="stable")
    return times[order], scores[order], patch


def test_a_patch_inside_a_regular_run_is_counted():
    """The run goes on across the patch on its three strong slips (gaps of no whole number
    of 13.9 ms); the patch's gated peaks sit on its 8.15 ms grid, and the holes between the
    run's slips are filled on it (`periodic._filled_holes`). Over six seeds the median of
    the patch's 23 inner slips counted (found or inferred) is at least 18, none off its
    grid (main of 0381f27: the one strong slip inside, 1 of 23, in every seed). Not every
    seed gets them all (2, 21, 13, 20, 22, 21): in seed 302 the first hole's slots hold a
    gated peak in 3 of 9, fewer than ``min_found_fraction``; in seed 300 a run of inferred
    slips follows the patch's first slips, the found slips around it hold both periods,
    `_refit_inferred` cuts the burst there and `_trim` takes the weak patch slips off the
    pieces' ends."""
    counted = []
    for seed in range(6):
        times, scores, patch = _patch_in_a_run(np.random.default_rng(300 + seed))
        tracked = periodic.track_bursts(times, scores, np.flatnonzero(scores > 8.0), RULES,
                                        span_s=(0.5, 3.5))
        got = tracked.times_s[tracked.burst_ids >= 0]
        inside = got[(got > patch[0] + 1e-3) & (got < patch[-1] - 1e-3)]
        off = np.min(np.abs(inside[:, None] - patch[None, :]), axis=1) >= 1.5e-3
        assert not off.any(), (seed, inside[off])
        assert inside.size <= patch.size - 2, (seed, inside.size)
        counted.append(inside.size)
    assert np.median(counted) >= 18, counted


@pytest.mark.parametrize("seed", range(8))
def test_background_in_a_hole_is_no_grid(seed):
    """Gated background peaks (Poisson, 40-120 per s) in a 115-300 ms hole between two
    slips: no grid beyond chance (`periodic._hole_slots` 0)."""
    rng = np.random.default_rng(400 + seed)
    for rate in (40.0, 80.0, 120.0):
        for gap in (0.115, 0.2, 0.3):
            t = np.sort(rng.uniform(0.0, gap, rng.poisson(rate * gap)))
            assert periodic._hole_slots(0.0, gap, t, RULES) == 0, (rate, gap)


def test_a_grid_in_a_hole_is_found_at_its_period():
    """The patch's 8.15 ms grid in a 115 ms hole, 10 of its 13 slots holding a gated peak,
    among 40 background peaks per s: 14 periods (`periodic._hole_slots`)."""
    rng = np.random.default_rng(7)
    slots = 0.00815 * np.arange(1, 14) * (0.1141 / (14 * 0.00815))
    hit = np.sort(rng.choice(slots, 10, replace=False) + rng.normal(0.0, 2e-4, 10))
    noise = rng.uniform(0.0, 0.1141, 5)
    assert periodic._hole_slots(0.0, 0.1141, np.sort(np.concatenate((hit, noise))),
                                RULES) == 14


def _two_bursts_and_between(rng: np.random.Generator, between: np.ndarray):
    """Two bursts of 40 slips at 8.4 ms, 16 periods apart (8001 of the drift-patchy case at
    61.46-61.60 s), and gated peaks `between` them: `_bursts_with`'s."""
    first = 1.0 + 0.0084 * np.arange(40)
    return _bursts_with(rng, first, first[-1] + 0.0084 * np.arange(16, 56), between)


def _bursts_with(rng: np.random.Generator, first: np.ndarray, second: np.ndarray,
                 between: np.ndarray):
    """Two bursts of 40 slips each (`first`, `second`; scores 6-9) and gated peaks
    `between` them (scores 4-7.5): the bursts as lists of (time, candidate), all
    candidates' times and scores."""
    times = np.concatenate((first, second, between))
    scores = np.concatenate((rng.uniform(6.0, 9.0, first.size + second.size),
                             rng.uniform(RULES.gate + 0.1, 7.5, between.size)))
    order = np.argsort(times, kind="stable")
    times, scores = times[order], scores[order]
    rank = np.empty(order.size, dtype=np.int64)
    rank[order] = np.arange(order.size)
    bursts = [[(float(times[rank[n]]), int(rank[n])) for n in range(a, a + 40)]
              for a in (0, 40)]
    return bursts, times, scores


def test_two_bursts_with_the_slips_between_on_their_grid_are_one():
    """15 slots between two bursts of one period, 12 of them holding a gated peak: more
    slots than a join bridges (``max_missed_slips`` + 1 = 9), but on the bursts' grid
    beyond chance (`periodic._bridged`): one burst, the 15 slips between found or
    inferred, each within 1.5 ms of its slot."""
    rng = np.random.default_rng(11)
    slots = 1.0 + 0.0084 * np.arange(40, 55)
    seen = np.sort(rng.choice(slots.size, 12, replace=False))
    between = np.round(slots[seen] + rng.normal(0.0, 2e-4, seen.size), 5)
    bursts, times, scores = _two_bursts_and_between(rng, between)
    weak = np.flatnonzero(scores > RULES.gate)
    out, kinds = periodic._bridged(bursts, ["periodicity"] * 2, times, weak, scores, RULES)
    assert kinds == ["periodicity"] and len(out[0]) == 80 + slots.size
    inner = np.array([t for t, _ in out[0][40:40 + slots.size]])
    assert np.max(np.abs(inner - slots)) < 1.5e-3


@pytest.mark.parametrize("seed", range(6))
def test_two_bursts_with_background_between_stay_two(seed):
    """The same two bursts with Poisson gated peaks between (60 per s): no grid beyond
    chance, so two bursts as they were."""
    rng = np.random.default_rng(500 + seed)
    a, b = 1.0 + 0.0084 * 39, 1.0 + 0.0084 * 55
    between = np.round(np.sort(rng.uniform(a + 0.002, b - 0.002, rng.poisson(60 * (b - a)))), 5)
    bursts, times, scores = _two_bursts_and_between(rng, between)
    weak = np.flatnonzero(scores > RULES.gate)
    out, kinds = periodic._bridged(bursts, ["periodicity"] * 2, times, weak, scores, RULES)
    assert out == bursts and kinds == ["periodicity"] * 2


def test_two_bursts_where_the_period_steps_are_bridged_on_the_later_ones_grid():
    """A burst at 13.9 ms, then 180 ms of a patch's weak slips at 8.14 ms (the first 9.9 ms
    after the burst's last slip), then a burst at 8.14 ms (9004 of the drift-patchy case
    at 4.98-5.16 s). No straight grid between the two ends fits (its first slots 1.7 ms
    off the slips), but the later burst's grid, followed back slot by slot, holds the
    patch's gated peaks (`periodic._one_sided`): one burst, the 21 slips between found or
    inferred, each within 1.5 ms of a patch slip."""
    rng = np.random.default_rng(21)
    first = 1.0 + 0.0139 * np.arange(40)
    patch = first[-1] + 0.0099 + 0.00814 * np.arange(21)
    second = patch[-1] + 0.00814 * np.arange(1, 41)
    seen = rng.uniform(size=patch.size) < 0.85
    between = np.round(patch[seen] + rng.normal(0.0, 1e-4, seen.sum()), 5)
    bursts, times, scores = _bursts_with(rng, first, second, between)
    weak = np.flatnonzero(scores > RULES.gate)
    assert periodic._hole_slots(first[-1], second[0], times[weak], RULES) == 0
    out, kinds = periodic._bridged(bursts, ["period", "periodicity"], times, weak, scores,
                                   RULES)
    assert kinds == ["periodicity"] and len(out[0]) == 80 + patch.size
    inner = np.array([t for t, _ in out[0][40:40 + patch.size]])
    assert np.max(np.abs(inner - patch)) < 1.5e-3


def _step_at_a_bursts_end(rng: np.random.Generator):
    """A 2 s run of events at 31 ms (scores 10-14) whose period steps to 16.5 ms for 3 s
    of a patch's weak slips (seed 9002 of the drift-patchy case at 98.59 s): 3 in 4 score
    4-5.5 noise sds (above the gate, below the periodicity gate), the rest leave no
    candidate; gated background peaks at 8 per s throughout (scores 4-6)."""
    run = np.arange(0.5, 2.5, 0.031)
    patch = run[-1] + 0.0235 + np.arange(0.0, 3.0, 0.0165)
    seen = rng.uniform(size=patch.size) < 0.75
    weak = np.round(patch[seen] + rng.normal(0.0, 2e-4, seen.sum()), 5)
    noise = np.round(np.sort(rng.uniform(0.0, 7.0, rng.poisson(8.0 * 7.0))), 5)
    times = np.concatenate((np.round(run, 5), weak, noise))
    scores = np.concatenate((rng.uniform(10.0, 14.0, run.size),
                             rng.uniform(RULES.gate, 5.5, weak.size),
                             rng.uniform(RULES.gate, 6.0, noise.size)))
    order = np.argsort(times, kind="stable")
    return times[order], scores[order], run, patch


def test_a_patch_where_the_period_steps_at_a_bursts_end_is_counted():
    """The walk from the run's end finds no period in one frame of the patch (12-15 gated
    peaks, its lag search's share not beyond the corrected chance), nor later where the
    share of one frame falls below ``periodicity_min_fraction``; two frames at once show it
    (`periodic._two_frames`). Over eight seeds the median of the patch's 182 slips counted
    (found or inferred) is at least 150, at most 2 per seed off the patch's slips (1.5 ms),
    none past its end (main of d6592e6: 0, 0, 51, 30, 26, 49, 20, 23; here 0, 132, 162,
    181, 167, 169, 88, 180: in seed 600 the first two frames hold fewer gated peaks than
    the lag search over two frames needs, twice ``periodicity_min_events``, and no walk
    starts; without that rule 116)."""
    counted = []
    for seed in range(8):
        times, scores, run, patch = _step_at_a_bursts_end(np.random.default_rng(600 + seed))
        tracked = periodic.track_bursts(times, scores, np.flatnonzero(scores > 8.0), RULES,
                                        span_s=(0.0, 7.0))
        got = tracked.times_s[tracked.burst_ids >= 0]
        inside = got[(got > run[-1] + 0.01) & (got <= patch[-1] + 1e-3)]
        off = np.min(np.abs(inside[:, None] - patch[None, :]), axis=1) >= 1.5e-3
        assert np.count_nonzero(off) <= 2, (seed, inside[off])
        assert not np.any(got > patch[-1] + 2.5 * 0.0165), (seed, got[got > patch[-1]])
        counted.append(inside.size)
    assert np.median(counted) >= 150, counted


@pytest.mark.parametrize("seed", range(4))
def test_a_chain_of_hum_peaks_before_a_burst_starts_no_stretch(seed):
    """Gated peaks every 40 ms (two periods of 50 Hz hum: eval_detect's 20 kHz, 20 dB
    session 6 before its knee starts at 37.27 s) for 1 s before a train at 10 ms: 12 in
    two frames, too sparse for the two frames' lag search (it needs twice
    ``periodicity_min_events``), so the train's backward walk takes none of them (with
    ``periodicity_min_events`` there: all 25, in every seed)."""
    rng = np.random.default_rng(700 + seed)
    hum = np.round(np.arange(0.02, 1.0, 0.040) + rng.normal(0.0, 1e-4, 25), 5)
    train = np.round(np.arange(1.0, 2.0, 0.010), 5)
    noise = np.round(np.sort(rng.uniform(0.0, 3.0, 60)), 5)  # below the gate
    times = np.concatenate((hum, train, noise))
    scores = np.concatenate((rng.uniform(RULES.gate, 5.5, hum.size),
                             rng.uniform(10.0, 14.0, train.size),
                             rng.uniform(1.0, 3.5, noise.size)))
    order = np.argsort(times, kind="stable")
    tracked = periodic.track_bursts(times[order], scores[order],
                                    np.flatnonzero(scores[order] > 8.0), RULES,
                                    span_s=(0.0, 3.0))
    got = tracked.times_s[tracked.burst_ids >= 0]
    assert not np.any(got < train[0] - 0.015), got[got < train[0]]
