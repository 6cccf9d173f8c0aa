"""The detector's fast kernels equal the library functions they replace, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from vag.pipeline.detectors import _engine
from vag.pipeline.detectors.envelope import envelope_detection, hilbert_transform

SOS = signal.butter(4, [100.0, 3000.0], btype="bandpass", fs=20_000.0, output="sos")


@pytest.mark.parametrize("n", [2, 3, 26, 27, 28, 29, 1000, 20_001])
@pytest.mark.parametrize("kernel", ["private", "public"])
def test_bandpass_equals_sosfiltfilt(n, kernel, monkeypatch):
    if kernel == "public":
        monkeypatch.setattr(_engine, "_sosfilt", None)
    x = np.random.default_rng(n).standard_normal(n)
    padlen = min(3 * (2 * SOS.shape[0] + 1), n - 1)
    expected = signal.sosfiltfilt(SOS, x, padlen=padlen)
    assert np.array_equal(_engine._bandpass(x, SOS), expected)


@pytest.mark.parametrize("x", [np.zeros(0), np.zeros(1), np.zeros(500), np.full(500, 3.0)])
def test_bandpass_empty_silent_constant(x):
    y = _engine._bandpass(x, SOS)
    assert y.shape == x.shape
    assert np.all(np.abs(y) <= 1e-12 * max(1.0, float(np.abs(x).max(initial=0.0))))


@pytest.mark.parametrize("shape", [(0, 4), (3, 1), (5, 2), (7, 333), (160, 334), (1, 1000)])
def test_row_medians_equal_numpy(shape):
    f = np.abs(np.random.default_rng(shape[1]).standard_normal(shape))
    f[:, ::7] = 1.0  # ties
    assert np.array_equal(_engine._row_medians(f), np.median(f, axis=1))


@pytest.mark.parametrize("n", [1, 2, 5, 1000, 1001])
def test_frame_stats_equal_numpy(n):
    d = np.abs(np.random.default_rng(n).standard_normal(n))
    median, mad = _engine._frame_stats(d, 7)
    frames = [d[i:i + 7] for i in range(0, n, 7)]
    assert np.array_equal(median, [np.median(f) for f in frames])
    assert np.array_equal(mad, [np.median(np.abs(f - np.median(f))) for f in frames])


def _peaks_reference(d: np.ndarray, lo: int, hi: int, sep: int) -> np.ndarray:
    """The original formulation: -inf beyond both ends of the window."""
    a, b = max(lo - sep, 0), min(hi + sep, d.size)
    seg = d[a:b]
    left = np.concatenate(([-np.inf], seg[:-1]))
    right = np.concatenate((seg[1:], [-np.inf]))
    idx = np.flatnonzero((seg > left) & (seg >= right) & (seg > 0))
    out = []
    for p in idx:
        near = np.abs(idx - p) <= sep
        before, after = near & (idx < p), near & (idx > p)
        if np.any(seg[idx[before]] >= seg[p]) or np.any(seg[idx[after]] > seg[p]):
            continue
        lo_end, hi_end = max(p - sep, 0), min(p + sep, seg.size - 1)
        if seg[p] >= seg[lo_end] and seg[p] >= seg[hi_end] and lo <= p + a < hi:
            out.append(p + a)
    return np.asarray(out, dtype=np.int64)


@pytest.mark.parametrize("seed", range(30))
def test_window_peaks_match_the_definition(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    d = np.round(np.abs(rng.standard_normal(n)), 1)  # plateaus and equal peaks
    d[rng.random(n) < 0.1] = 0.0  # zeros (no peak there)
    lo, hi = sorted(int(v) for v in rng.integers(0, n + 1, 2))
    for sep in (1, 3, 20):
        got = _engine._window_peaks(d, lo, hi, sep)
        assert np.array_equal(got, _peaks_reference(d, lo, hi, sep))
        # (in float32 too: `matched`'s magnitude; the reference on the same values)
        assert np.array_equal(_engine._window_peaks(d.astype(np.float32), lo, hi, sep), got)


def test_envelope_of_a_tone_and_edge_cases():
    t = np.arange(4000) / 20_000.0
    y = 2.0 * np.sin(2 * np.pi * 500.0 * t)
    d = envelope_detection(y, 20_000.0, plan=None)
    assert d.dtype == np.float64
    assert np.allclose(d[500:-500], 2.0, rtol=1e-4)
    assert envelope_detection(np.zeros(0), 20_000.0, plan=None).size == 0
    assert np.array_equal(envelope_detection(np.zeros(64), 20_000.0, plan=None), np.zeros(64))
    h = hilbert_transform(np.full(64, 3.0))
    assert np.allclose(h, 0.0, atol=1e-5)


def test_workspace_reuse_changes_nothing():
    from vag.pipeline.detect import _plan, _resolve
    from vag.pipeline.detectors import DETECTORS

    plan = _plan(8000.0, _resolve("envelope", {}))
    rng = np.random.default_rng(7)
    det = DETECTORS["envelope"]
    work = _engine.Workspace()
    for n in (30_000, 9_000, 30_000, 70):  # buffers grow, shrink and grow again
        x = rng.standard_normal(n)
        lo, hi = n // 5, n - n // 5
        fresh = _engine.process_block(x, 0, lo, hi, n, plan, det.function, det.onset_fraction)
        reused = _engine.process_block(x, 0, lo, hi, n, plan, det.function, det.onset_fraction,
                                       work)
        for name in ("frame_median", "frame_mad", "frame_flat", "peaks", "onsets", "values"):
            assert np.array_equal(getattr(fresh, name), getattr(reused, name)), name


@pytest.mark.parametrize("seed", range(4))
def test_onsets_match_the_clipped_definition(seed):
    rng = np.random.default_rng(seed)
    d = np.round(np.abs(rng.standard_normal(300)), 1)
    peaks = np.unique(rng.integers(0, 300, 25))
    for span in (1, 4, 30):
        window = d[np.clip(peaks[:, None] + np.arange(-span, 1), 0, d.size - 1)]
        below = window < 0.5 * d[peaks][:, None]
        expected = [p - span + int(np.flatnonzero(b)[-1]) + 1 if b.any() else max(p - span, 0)
                    for p, b in zip(peaks, below, strict=True)]
        assert np.array_equal(_engine._onsets(d, peaks, span, 0.5), expected)
        assert np.array_equal(_engine._onsets(d, peaks[peaks >= span], span, 0.5),
                              [e for e, p in zip(expected, peaks, strict=True) if p >= span])


@pytest.mark.parametrize("scale", [1e25, 1e40, 1e150])
def test_envelope_beyond_float32_range(scale):
    t = np.arange(4000) / 20_000.0
    y = 2.0 * np.sin(2 * np.pi * 500.0 * t)
    with np.errstate(over="raise"):
        d = envelope_detection(y * scale, 20_000.0, plan=None)
    assert np.allclose(d[500:-500] / scale, 2.0, rtol=1e-6)


@pytest.mark.parametrize("method", ["envelope", "matched"])
def test_noise_levels_given_once_change_nothing(method):
    from vag.pipeline.detect import _plan, _resolve
    from vag.pipeline.detectors import DETECTORS

    plan = _plan(8000.0, _resolve(method, {}))
    x = np.random.default_rng(3).standard_normal(3 * plan.block_len)
    x[::301] += 6.0
    det = DETECTORS[method]
    c = _engine.collect(_engine.process_block(x[a:b], a, s, e, x.size, plan, det.function,
                                              det.onset_fraction)
                        for a, s, e, b in _engine.block_spans(x.size, plan))
    levels = _engine.noise_levels(c, plan)
    for got, ref in zip(_engine.finalize(c, plan, levels=levels), _engine.finalize(c, plan),
                        strict=True):
        assert np.array_equal(got, ref)
    assert np.array_equal(_engine.candidate_scores(c, plan, levels=levels),
                          _engine.candidate_scores(c, plan))


def _flat_frames_reference(x: np.ndarray, lo: int, hi: int, frame_len: int) -> np.ndarray:
    """The original formulation: the mean of the repeats per frame."""
    core = x[lo:hi]
    if core.size == 0:
        return np.zeros(0, dtype=bool)
    before = x[lo - 1] if lo > 0 else np.nan
    same = np.concatenate(([core[0] == before], core[1:] == core[:-1]))
    n_full = core.size // frame_len
    fractions = list(same[:n_full * frame_len].reshape(n_full, frame_len).mean(axis=1))
    if core.size > n_full * frame_len:
        fractions.append(same[n_full * frame_len:].mean())
    return np.asarray(fractions) > _engine.FLAT_FRACTION


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_flat_frames_equal_the_reference(seed, dtype):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3000))
    x = rng.standard_normal(n).astype(dtype)
    for a, b in sorted(rng.integers(0, n, (4, 2)).tolist()):  # stretches of silence
        x[a:b + 1] = x[a]
    frame = int(rng.choice([1, 7, 10, 50]))
    for lo, hi in [(0, n), (1, n), (0, 1), (n // 3, n - n // 5), (n - 1, n)]:
        got = _engine._flat_frames(x, lo, hi, frame)
        assert np.array_equal(got, _flat_frames_reference(x, lo, hi, frame))


def test_flat_frames_share_at_the_threshold():
    """9 repeats in 10 is not more than 90 %, 10 in 10 is, whatever rounding gives."""
    x = np.array([1.0, 2.0] + [2.0] * 8 + [3.0] + [3.0] * 9 + [3.0] * 10)
    assert np.array_equal(_engine._flat_frames(x, 0, 30, 10), [False, False, True])
    assert np.array_equal(_engine._flat_frames(x, 0, 30, 10),
                          _flat_frames_reference(x, 0, 30, 10))
