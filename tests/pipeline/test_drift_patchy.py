"""Simulated sessions at 6 dB with the gain drifting by +-60 % and patchy friction (issue 13).

A small version of ``python benchmarks/eval_detect.py --case drift-patchy``: one session at
8 kHz, a 30-year-old knee at 3 deg/s (stick-slip everywhere, its critical velocity 9 deg/s,
the patches' 4.5 deg/s), about 30 % of the track in patches. In a patch Δμ is halved, so
its slips are 6 dB weaker (0 dB here) and twice as frequent: vag misses many of them, and
the issue's target (counts within max(3, 5 %)) is **not met** on such motions; the bounds
below are what it does today, with a margin (docs/detection.md, "Drift and patchy friction").
"""

from __future__ import annotations

import numpy as np
import pytest

from vag.config import load_config
from vag.io import read_session
from vag.pipeline.count import count_cycles
from vag.pipeline.detect import detect_stream, detection_params
from vag.simulate import default_subject, read_truth, simulate_session
from vag.simulate.friction import FrictionPatches
from vag.simulate.truth import train_slips


@pytest.fixture(scope="module")
def drift_patchy(tmp_path_factory):
    config = load_config().replace(
        "simulate", gain_drift_fraction=0.6, n_clicks=1, lead_s=0.5, pause_min_s=0.5,
        pause_max_s=0.5, angle_extended_deg=30.0)
    path = simulate_session(
        tmp_path_factory.mktemp("drift") / "s.h5", config=config, seed=21,
        subject=default_subject(config=config, seed=21, age_years=30.0), n_motion_pairs=1,
        mic_rate_hz=8000.0, snr_db=6.0, velocities_deg_s=[3.0],
        friction_patches=FrictionPatches())
    with read_session(path) as s:
        truth = read_truth(s)
        events = detect_stream(s.mic, chunk_s=30.0, overlap_s=1.0,
                               **detection_params(config.detect))
    return config, truth, events


def test_patches_are_in_the_truth(drift_patchy):
    _, truth, _ = drift_patchy
    share = np.asarray(truth["motion_friction_patch_share"])
    assert ((share > 0.15) & (share < 0.45)).all(), share


def test_counts_short_by_the_missed_patch_slips_but_no_false_ones(drift_patchy):
    config, truth, events = drift_patchy
    counts = count_cycles(events, truth["motion_start_s"], truth["motion_end_s"],
                          min_cycles=config.count.crepitus_min_cycles,
                          start_skip_s=config.count.crepitus_skip_s)
    n_true = np.asarray(truth["motion_n_cycles"])
    ratio = counts.n_cycles / n_true
    # measured 0.71 and 0.73 (1100 of 1552, 1199 of 1638; 0.65 and 0.66, 1006 and 1082,
    # before the periodicity went on from the bursts on the gated peaks): the weak slips in
    # the patches
    assert ((ratio > 0.66) & (ratio < 0.78)).all(), (counts.n_cycles, n_true)
    assert counts.crepitus.all()
    slips = np.sort(np.asarray(truth["slip_times_s"]))
    found = np.sort(events.times_s[events.in_burst])
    j = np.clip(np.searchsorted(slips, found), 1, slips.size - 1)
    near = np.minimum(np.abs(found - slips[j - 1]), np.abs(found - slips[j])) <= 0.002
    assert near.mean() >= 0.98, near.mean()  # precision: what is counted is a slip


@pytest.fixture(scope="module")
def old_knee_sliding(tmp_path_factory):
    """The 80-year-old of ``eval_detect.py --case drift-patchy`` (seed 2009): 20 kHz,
    6 dB, gain drift +-60 %, patches; its four motions slide (1-6 true slips each, lone
    ones at patch exits)."""
    config = load_config().replace("simulate", gain_drift_fraction=0.6)
    path = simulate_session(
        tmp_path_factory.mktemp("old") / "s.h5", config=config, seed=2009,
        subject=default_subject(config=config, seed=2009, age_years=80.0), n_motion_pairs=2,
        mic_rate_hz=20e3, snr_db=6.0, friction_patches=FrictionPatches())
    with read_session(path) as s:
        truth = read_truth(s)
        events = detect_stream(s.mic, chunk_s=30.0, overlap_s=1.0,
                               **detection_params(config.detect))
    return config, truth, events


def _counts_and_trains(config, truth, events):
    """Cycles counted per motion and the true slips of trains in each (`train_slips`)."""
    counts = count_cycles(events, truth["motion_start_s"], truth["motion_end_s"],
                          min_cycles=config.count.crepitus_min_cycles,
                          start_skip_s=config.count.crepitus_skip_s)
    slips = np.asarray(truth["slip_times_s"])
    trains = slips[train_slips(slips, max_gap_s=config.detect.max_event_gap_ms * 1e-3,
                               min_slips=config.detect.min_burst_events)]
    n_trains = np.array([np.count_nonzero((trains >= a) & (trains <= b)) for a, b in
                         zip(truth["motion_start_s"], truth["motion_end_s"], strict=True)])
    return counts, n_trains


def test_no_false_trains_where_the_gain_drifts_up(old_knee_sliding):
    """The noise level follows the drift (`_engine.noise_levels`): before, capped by the
    recording's lowest-gain stretch, noise peaks made trains of 24-43 "slips" in three of
    these four motions, with crepitus."""
    config, truth, events = old_knee_sliding
    counts, n_trains = _counts_and_trains(config, truth, events)
    assert (np.abs(counts.n_cycles - n_trains) <= 3).all(), (counts.n_cycles, n_trains)
    assert not counts.crepitus.any()
    assert events.in_burst.sum() <= 3, events.times_s[events.in_burst]  # measured 0


def _held_out_session(tmp_path, seed: int, first_seed: int = 3000):
    """Session `seed` of ``eval_detect.py --case drift-patchy --first-seed 3000`` (sessions
    the chirp rules were not tuned on; or of `first_seed`): its counts per motion and the
    slips of its trains."""
    config = load_config().replace("simulate", gain_drift_fraction=0.6)
    age = float(np.linspace(22.0, 80.0, 10)[seed - first_seed])
    path = simulate_session(
        tmp_path / "s.h5", config=config, seed=seed,
        subject=default_subject(config=config, seed=seed, age_years=age), n_motion_pairs=2,
        mic_rate_hz=20e3, snr_db=6.0, friction_patches=FrictionPatches())
    with read_session(path) as s:
        truth = read_truth(s)
        events = detect_stream(s.mic, chunk_s=30.0, overlap_s=1.0,
                               **detection_params(config.detect))
    counts, n_trains = _counts_and_trains(config, truth, events)
    return counts, n_trains, np.asarray(truth["motion_crepitus"], dtype=bool)


@pytest.mark.parametrize("seed", [3002, 3005])
def test_noise_level_where_few_frames_are_quiet(tmp_path, seed):
    """Two sessions whose first or third motion stick-slips for 30-36 s, much of it in
    friction patches whose slips score below the event threshold. Before, those stretches
    counted as quiet and lifted the noise level (3002: a 2334-slip motion counted 1757),
    or, with fewer quiet frames left than one noise window, the level fell back to the
    recording's quietest 1 % of frames, its lowest-gain stretch, 2x too low where the gain
    was up (3005: two sliding motions with 7 slips of trains counted 83 and 359, with
    crepitus). Now the trains' frames are busy and the quiet frames give the level wherever
    some window holds 1 / 10 of its frames quiet (`_engine.noise_levels`)."""
    counts, n_trains, crepitus = _held_out_session(tmp_path, seed)
    ok = np.abs(counts.n_cycles - n_trains) <= np.maximum(3, 0.05 * n_trains)
    assert ok.all(), (counts.n_cycles, n_trains)
    assert not (counts.crepitus & ~crepitus).any(), (counts.crepitus, crepitus)


def test_patch_stretch_cut_out_of_a_run_is_counted_by_periodicity(tmp_path):
    """Session 5000 of ``--first-seed 5000``: a 42 s motion of a 22-year-old with 2550 slips
    of trains, its patch slips scoring 5-8 noise sds (gated, above the periodicity gate).
    Its events form one run over the whole motion; the clean-up cuts the run where the
    period steps in a patch, but the periodicity was looked for only outside the run's
    whole span, so the 0.85 s stretch cut out (79.9-80.7 s, 67 slips) and others counted
    nothing: 2413 before (5.4 % short), within max(3, 5 %) now (`periodic._covered`)."""
    counts, n_trains, _ = _held_out_session(tmp_path, 5000, first_seed=5000)
    long = n_trains > 2000
    assert long.sum() == 1, n_trains
    ok = np.abs(counts.n_cycles - n_trains) <= np.maximum(3, 0.05 * n_trains)
    assert ok[long].all(), (counts.n_cycles, n_trains)
    assert counts.crepitus[long].all()


def test_long_patchy_motion_counted_on_from_its_bursts(tmp_path):
    """Session 2003 of ``--first-seed 2000``: a 48 s motion at 1.6 deg/s with 3017 slips of
    trains, runs of 80-670 patch slips at 12 ms scoring 4-5.5 noise sds between its
    threshold bursts: above ``gate_sigma`` but only 4-10 per 0.25 s frame above the
    periodicity gate, fewer than ``periodicity_min_events``, so no frame there was measured
    (1345 counted on main of 42a1fd6). The periodicity now goes on from each burst on the
    gated peaks (`periodic._anchored_stretches`): within max(3, 5 %), no false crepitus."""
    counts, n_trains, crepitus = _held_out_session(tmp_path, 2003, first_seed=2000)
    long = n_trains > 3000
    assert long.sum() == 1, n_trains
    ok = np.abs(counts.n_cycles - n_trains) <= np.maximum(3, 0.05 * n_trains)
    assert ok[long].all(), (counts.n_cycles, n_trains)
    assert not (counts.crepitus & ~crepitus).any(), (counts.crepitus, crepitus)


def test_sparse_pieces_of_a_run_leave_a_patch_to_the_periodicity(tmp_path):
    """Session 4001 of ``--first-seed 4000``: a 22 s motion with 1988 slips of trains whose
    period steps from 13 to 7.5 ms in a patch at 75-77.4 s (slips scoring 5-7 noise sds,
    few above the threshold). The run's events there are pieces of 3-5 slips 47-98 ms
    apart, and their spans were covered, so the gated peaks' periodicity (7.4-7.9 ms) was
    not looked for there: 1763 counted on main of f8ea462 (11.3 % short). A sparse piece
    now covers nothing (`periodic._sparse_pieces`): 1862; with the share of a periodicity
    stretch's found slips taken over its whole grid (`periodic._stretch_slips`), 1897,
    within max(3, 5 %); no false crepitus."""
    counts, n_trains, crepitus = _held_out_session(tmp_path, 4001, first_seed=4000)
    long = n_trains > 1900
    assert long.sum() == 1, n_trains
    ok = np.abs(counts.n_cycles - n_trains) <= np.maximum(3, 0.05 * n_trains)
    assert ok[long].all(), (counts.n_cycles, n_trains)
    assert (counts.n_cycles[long] <= n_trains[long]).all(), (counts.n_cycles, n_trains)
    assert not (counts.crepitus & ~crepitus).any(), (counts.crepitus, crepitus)
