"""`vag.simulate.truth.train_slips`: the slips of stick-slip trains (issue 13's count truth)."""

from __future__ import annotations

import numpy as np
import pytest

from vag.simulate.truth import train_slips


@pytest.mark.parametrize(("times", "expected"), [
    ([], []),
    ([1.0], [False]),
    ([1.0, 1.1], [False, False]),  # two slips are no train (min 3)
    ([1.0, 1.1, 1.2], [True, True, True]),
    ([1.0, 1.25, 1.5], [True, True, True]),  # gaps of exactly 250 ms still join
    ([1.0, 1.26, 1.52], [False, False, False]),
    # a train, a lone slip at a patch exit, a pair, another train (unsorted input)
    ([9.6, 0.0, 0.1, 0.2, 1.0, 5.0, 5.1, 9.0, 9.2, 9.4],
     [True, True, True, True, False, False, False, True, True, True]),
])
def test_train_slips(times, expected):
    got = train_slips(np.array(times, dtype=float), max_gap_s=0.25, min_slips=3)
    np.testing.assert_array_equal(got, np.array(expected, dtype=bool))


def test_a_simulated_start_transient_is_a_train_and_patch_exits_are_not():
    # a start transient (gaps shrinking 19 -> 5 ms) and lone slips seconds apart
    transient = np.cumsum([0.01, 0.019, 0.013, 0.0105, 0.009, 0.008, 0.0074, 0.007])
    lone = np.array([1.056, 3.745, 7.159])
    mask = train_slips(np.concatenate((transient, lone)), max_gap_s=0.25, min_slips=3)
    assert mask[:transient.size].all() and not mask[transient.size:].any()
