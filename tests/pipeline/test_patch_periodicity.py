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
