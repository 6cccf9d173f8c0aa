"""The noise level follows the gain, not the bursts (`_engine.noise_levels`, issue 13).

The level is taken from the quiet frames (farther than ``max_event_gap_ms`` from every
event) nearest in time: under strong gain drift it follows the gain (a cap by the quietest
1 % of the whole recording took the level of its lowest-gain stretch everywhere), and
inside a burst longer than the noise window it is that of the quiet frames around it.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from vag.model import ModelParams
from vag.pipeline import detect
from vag.pipeline.detect import detect_slips
from vag.pipeline.detectors import _engine as engine

_spec = importlib.util.spec_from_file_location("pipeline_sessions",
                                               Path(__file__).with_name("_sessions.py"))
sessions = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sessions)

PARAMS = ModelParams()
FS = 8000.0


def _stick_slip(duration_s: float, runs: list[tuple[float, float, float]]):
    """Times, acceleration (m/s^2) and break-away times (s) of runs ``(t0, t1, velocity_mm_s)``."""
    x, truth = sessions.stick_slip(PARAMS, FS, duration_s, runs)
    return np.arange(x.size) / FS, x, truth


def _nearest(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a[:, None] - b[None, :]).min(axis=1) if b.size else np.full(a.size, np.inf)


@pytest.fixture(scope="module")
def drifting():
    """120 s, the gain going from 0.4 to 1.6 and back (+-60 %, a 60 s period), slips in
    three short runs; white noise 16 dB below the slips' RMS at gain 1."""
    rng = np.random.default_rng(3)
    t, x, truth = _stick_slip(120.0, [(14.0, 16.0, 4.0), (44.0, 46.0, 4.0),
                                      (74.0, 76.0, 4.0)])
    noise_sd = 0.16 * np.sqrt(np.mean(x[(t > 14) & (t < 16)] ** 2))
    gain = 1.0 + 0.6 * np.sin(2 * np.pi * t / 60.0)
    y = gain * (x + noise_sd * rng.standard_normal(t.size))
    return t, y, truth, gain


#: Half a noise window (20 s) from either end: there the centred window is cut off, and
#: where the gain changes at its steepest the level lags behind it (a known limit: 500
#: false events in the last 10 s of this signal, where the gain doubles; docs/detection.md).
INTERIOR_S = (10.0, 110.0)


def test_noise_level_follows_the_gain(drifting):
    t, y, _, gain = drifting
    ev = detect_slips(y, FS)
    inner = (ev.times_s > INTERIOR_S[0]) & (ev.times_s < INTERIOR_S[1])
    level = ev.noise_levels[inner] / np.interp(ev.times_s[inner], t, gain)
    # the level over the gain is nearly constant (measured max / min 1.35); a level capped
    # by the quietest 1 % of the recording was constant itself, 4x too low at gain 1.6
    assert level.max() / level.min() < 1.4, (level.min(), level.max())


def test_no_false_trains_where_the_gain_is_high(drifting):
    _, y, truth, _ = drifting
    ev = detect_slips(y, FS)
    found = ev.times_s[ev.in_burst]
    found = found[(found > INTERIOR_S[0]) & (found < INTERIOR_S[1])]
    assert np.mean(_nearest(truth, found) <= 0.002) >= 0.99  # recall
    false = found[_nearest(found, truth) > 0.002]
    assert false.size <= 2, false  # measured 1
    starts = ev.bursts.start_s
    assert np.count_nonzero((starts > INTERIOR_S[0]) & (starts < INTERIOR_S[1])) == 3


def _frame_sigma(x: np.ndarray, **params) -> np.ndarray:
    """The noise sd per frame, as `detect_slips` computes it."""
    p = detect._resolve(None, params)
    plan = detect._plan(FS, p)
    method = detect.DETECTORS[plan.method]
    c = engine.collect(engine.process_block(x[a:b], a, s, e, x.size, plan, method.function,
                                            method.onset_fraction)
                       for a, s, e, b in engine.block_spans(x.size, plan))
    return engine.noise_levels(c, plan)[1]


def test_burst_longer_than_the_window_between_quiet_stretches():
    """A 40 s burst with 20 s of noise on either side and a 10 s noise window: the level
    inside the burst is that of the quiet frames around it, not lifted by the burst."""
    rng = np.random.default_rng(4)
    t, x, truth = _stick_slip(80.0, [(20.0, 60.0, 2.0)])
    noise = 0.05 * np.sqrt(np.mean(x[(t > 20) & (t < 60)] ** 2)) * rng.standard_normal(t.size)
    sigma = _frame_sigma(x + noise, noise_window_s=10.0)
    alone = _frame_sigma(noise, noise_window_s=10.0)
    frames = np.arange(sigma.size) * 0.05
    inside = (frames > 25) & (frames < 55)
    # within 10 % of the level of the noise alone (measured 1.01-1.02)
    ratio = sigma[inside] / np.median(alone)
    assert ((ratio > 0.9) & (ratio < 1.1)).all(), np.quantile(ratio, [0, 1])
    ev = detect_slips(x + noise, FS, noise_window_s=10.0)
    found = ev.times_s[ev.in_burst]
    assert np.mean(_nearest(truth, found) <= 0.002) >= 0.99
    assert np.mean(_nearest(found, truth) <= 0.002) >= 0.99


def test_trains_are_tracked_again_only_where_the_levels_moved():
    """`detect._levels_moved`: the second pass runs for a change above LEVEL_CHANGE (3 %)
    in some frame, or a frame defined in one and not the other; not for the ~1 % shift of
    the quiet quantile that busy trains give every frame."""
    from vag.pipeline.detect import LEVEL_CHANGE, _levels_moved

    base, sd = np.full(50, 2.0), np.full(50, 0.5)
    assert not _levels_moved((base, sd), (base, sd))
    assert not _levels_moved((base * 1.012, sd * 0.99), (base, sd))
    lifted = sd.copy()
    lifted[7] *= 1 + 2 * LEVEL_CHANGE
    assert _levels_moved((base, lifted), (base, sd))
    undefined = base.copy()
    undefined[3] = np.nan
    assert _levels_moved((undefined, sd), (base, sd))
    assert not _levels_moved((undefined, sd), (undefined, sd))
    zero = sd.copy()
    zero[0] = 0.0
    assert _levels_moved((base, sd), (base, zero))  # from 0: an infinite change
