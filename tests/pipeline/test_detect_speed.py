"""Routines made cheaper for speed (issue 16) give the numbers of what they replaced, bit
for bit: each against the plain form it replaced, written out here."""

from __future__ import annotations

import random

import numpy as np
import pytest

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
