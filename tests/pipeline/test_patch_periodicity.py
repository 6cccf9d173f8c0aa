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
