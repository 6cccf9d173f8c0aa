"""The chirp tracker's joint surprise (issue 13): a chirp of slips barely above the gate
where the background's candidates are that strong too is what random candidates make.

The candidates are those of ``eval_detect.py --case drift-patchy --first-seed 3000`` that
score above the chirp gate (5 noise sds), times relative to the chirp's first slip: the
second before it (the background) and the chirp's slips. Seed 3009 (a sliding motion,
no slip in the truth) made a false 4-slip chirp of 5.4-5.8 sds (gaps 16.0, 13.4, 12.5 ms;
Poisson surprise 4.7, the same as true 4-slip transients); seed 3004's true 4-slip start
transient (18.46 s) scores 5.8-7.1. Combining each slot's chance of a background
candidate as strong as its slip (Fisher's method) gives 3.4 and 5.1: the false one is
dropped, the true one kept (docs/detection.md, "Drift and patchy friction").
"""

from __future__ import annotations

import numpy as np

from vag.pipeline.detectors._chirp import chirp_trains


def _chirps(t_ms: list[float], scores: list[float]) -> list[list[tuple[float, int]]]:
    # a weak candidate 1.2 s before the chirp starts the stream: a whole second of background
    times = np.concatenate(([0.0], 1.2 + np.array(t_ms) * 1e-3))
    return chirp_trains(times, np.concatenate(([1.0], scores)), gate=4.0,
                        min_period_s=0.004, slot_s=0.0015, slot_fraction=0.1)


def test_a_chirp_of_background_strength_is_dropped():
    """Seed 3009, 13.015 s: kept before (counted 4 in a motion of 0 slips), none now."""
    chirps = _chirps(
        [-990.4, -830.2, -749.2, -676.9, -642.6, -603.4, -564.1, -403.5, -172.8,
         0.0, 16.0, 29.3, 41.9, 48.0],
        [7.06, 5.11, 7.33, 5.88, 5.03, 5.22, 7.26, 5.31, 7.23, 5.8, 5.67, 5.75, 5.38, 7.01])
    assert chirps == []


def test_a_true_start_transient_of_stronger_slips_is_kept():
    """Seed 3004, 18.463 s: its 4 slips (the truth's within 0.4 ms) are kept."""
    chirps = _chirps(
        [-822.8, -811.3, -788.3, -616.3, -604.9, -591.2, -560.7, -537.0, -418.2, -393.6,
         0.1, 12.0, 21.8, 30.2, 39.3, 45.0],
        [5.8, 6.09, 5.8, 5.69, 5.77, 5.6, 5.04, 5.0, 5.93, 6.0, 5.81, 7.1, 6.41, 5.78,
         6.59, 7.45])
    assert len(chirps) == 1
    np.testing.assert_allclose([m[0] for m in chirps[0]],
                               1.2 + np.array([0.1, 12.0, 21.8, 30.2]) * 1e-3, atol=1e-9)
