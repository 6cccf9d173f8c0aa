"""The ``matched`` detection function against its definition, computed directly.

``d[k] = |sum_j y_a[k + j] conj(h[j])| / sum |h|^2`` over ``k + j < n``: ``y_a`` the
analytic signal (``scipy.signal.hilbert``) of the band-passed span, zero beyond it. The
band-pass is ``scipy.signal.sosfiltfilt`` of the span continued as sosfiltfilt continues
it (its odd extension of ``padlen`` samples, then the constant it reaches), here written
out over `CONTEXT_S` on either side so that the oracle's own Hilbert transform sees
nothing but zeros at its ends. The kernel folds the band-pass into one spectrum in single
precision; the direct sum must agree to float32 rounding:

- on a whole recording (`at_start`, `at_end`): every sample, head and tail;
- on an interior span (context on both sides, what the engine passes for inner blocks):
  the samples `plan.pad` or more from the span's ends (what the engine reads); nearer its
  ends the kernel sees the span's zero padding and is not compared.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from vag.config import load_config
from vag.pipeline.detect import _plan
from vag.pipeline.detectors import DETECTORS
from vag.pipeline.detectors.matched import matched_detection, slip_template

MATCHED = load_config().replace("detect", method="matched").detect
#: Bound on |d - definition| relative to the largest d of the compared samples: float32's
#: 6e-8 grown over log2(m) FFT stages (1e-8 to 3e-7 measured on these spans).
FLOAT32_TOL = 2e-6
#: The oracle's explicit continuation on either side, s.
CONTEXT_S = 4.0


def _padlen(plan, n: int) -> int:
    return min(3 * (2 * plan.sos.shape[0] + 1), n - 1)  # sosfiltfilt's default


def _continued(x: np.ndarray, plan) -> tuple[np.ndarray, int]:
    """`x` with sosfiltfilt's continuation (odd extension, then its last value) over
    `CONTEXT_S` on either side, and the offset of x[0] in it."""
    p, q = _padlen(plan, x.size), round(CONTEXT_S * plan.sampling_rate)
    left, right = 2 * x[0] - x[p:0:-1], 2 * x[-1] - x[-2:-p - 2:-1]
    return np.concatenate([np.full(q, left[0]), left, x, right, np.full(q, right[-1])]), q + p


def _direct(x: np.ndarray, plan) -> np.ndarray:
    h = slip_template(plan.sampling_rate, frequency_hz=plan.template_frequency_hz,
                      damping_ratio=plan.template_damping_ratio)
    n = x.size
    u, at = _continued(x, plan)
    y_a = signal.hilbert(signal.sosfiltfilt(plan.sos, u))[at:at + n]
    windows = np.lib.stride_tricks.sliding_window_view(
        np.concatenate([y_a, np.zeros(h.size)]), h.size)[:n]
    return np.abs(windows @ np.conj(h)) / np.sum(np.abs(h) ** 2)


def _signal(n: int, rate: float, seed: int) -> np.ndarray:
    """Noise on an offset, with a strong click every 9 ms."""
    x = np.random.default_rng(seed).standard_normal(n) + 3.0
    x[::round(0.009 * rate)] += 6.0
    return x


@pytest.mark.parametrize("rate", [8000.0, 20000.0])
@pytest.mark.parametrize("n", [3, 60, 300, 2049, 6000, 40000])
def test_matched_detection_is_its_definition(rate, n):
    plan = _plan(rate, MATCHED)
    x = _signal(n, rate, n)
    d = matched_detection(x, rate, plan=plan)
    assert d.shape == (n,) and d.dtype == np.float64 and np.all(d >= 0)
    ref = _direct(x, plan)
    np.testing.assert_allclose(d, ref, rtol=0, atol=FLOAT32_TOL * ref.max())


@pytest.mark.parametrize("pad", [1001, 1002])
def test_odd_and_even_context_is_the_definition(pad):
    """The two half-length inverse FFTs give the even and the odd samples of the
    correlation: with a context of odd length the span's first sample is an odd one."""
    plan = dataclasses.replace(_plan(8000.0, MATCHED), pad=pad)
    x = _signal(5001, 8000.0, pad)
    d = matched_detection(x, 8000.0, plan=plan)
    ref = _direct(x, plan)
    np.testing.assert_allclose(d, ref, rtol=0, atol=FLOAT32_TOL * ref.max())


def test_a_workspace_changes_no_bit():
    """Buffers reused across spans of other lengths give the same d, bit for bit."""
    from vag.pipeline.detectors._engine import Workspace

    plan = _plan(20000.0, MATCHED)
    work = Workspace()
    for n, seed in ((40000, 1), (6000, 2), (40000, 3), (2049, 4)):
        x = _signal(n, 20000.0, seed)
        for at_start, at_end in ((True, True), (False, True), (True, False)):
            fresh = matched_detection(x, 20000.0, plan=plan, at_start=at_start,
                                      at_end=at_end)
            reused = matched_detection(x, 20000.0, plan=plan, at_start=at_start,
                                       at_end=at_end, work=work)
            assert np.array_equal(fresh, reused)


@pytest.mark.parametrize("rate", [2000.0, 8000.0, 20000.0])
def test_interior_span_is_the_definition_beyond_its_context(rate):
    """An inner block's span: its samples `plan.pad` or more from the span's ends are
    those of the definition, whatever lies beyond the span."""
    plan = _plan(rate, MATCHED)
    n = plan.block_len // 4 + 2 * plan.pad
    x = _signal(n, rate, int(rate))
    d = matched_detection(x, rate, plan=plan, at_start=False, at_end=False)
    core = slice(plan.pad, n - plan.pad)
    ref = _direct(x, plan)[core]
    np.testing.assert_allclose(d[core], ref, rtol=0, atol=FLOAT32_TOL * ref.max())


def test_the_continuation_is_sosfiltfilts_at_the_start():
    """At a recording's start the continuation gives sosfiltfilt's own band-pass (its
    forward pass starts in the steady state of the constant, its backward pass ends
    there): the same to 1e-12. (At the end, sosfiltfilt's backward pass starts in the
    steady state of its last forward output instead: there they differ, up to ~0.1 of the
    largest |y| within the band-pass's ring-down of the end.)"""
    plan = _plan(20000.0, MATCHED)
    x = _signal(40000, 20000.0, 1)
    u, at = _continued(x, plan)
    ours = signal.sosfiltfilt(plan.sos, u)[at:at + x.size]
    theirs = signal.sosfiltfilt(plan.sos, x)
    head = slice(0, plan.pad)
    np.testing.assert_allclose(ours[head], theirs[head], rtol=0,
                               atol=1e-12 * np.abs(theirs).max())


@pytest.mark.parametrize("value", [0.0, 1.0, -3e5])
def test_matched_detection_empty_silent_constant(value):
    plan = _plan(20000.0, MATCHED)
    assert matched_detection(np.empty(0), 20000.0, plan=plan).size == 0
    for n in (1, 2, 500):  # no band-passed signal: zero
        assert np.array_equal(matched_detection(np.full(n, value), 20000.0, plan=plan),
                              np.zeros(n))


@pytest.mark.parametrize("scale", [2.0**-100, 1e-30, 1e30, 2.0**100])
def test_matched_detection_at_any_mic_scale(scale):
    """Single precision at any scale (the span is brought near 1 by a power of two, an
    exact scaling): d of a scaled input is the scaled d, to rounding; for a power of two
    bit for bit."""
    plan = _plan(20000.0, MATCHED)
    x = _signal(6000, 20000.0, 5)
    d = matched_detection(x, 20000.0, plan=plan)
    scaled = matched_detection(x * scale, 20000.0, plan=plan)
    if np.log2(scale).is_integer():
        assert np.array_equal(scaled, d * scale)
    else:
        np.testing.assert_allclose(scaled / scale, d, rtol=0, atol=FLOAT32_TOL * d.max())


def test_matched_detection_non_finite_input():
    """NaN or inf in the span gives NaN, as the time-domain filter did (no error)."""
    plan = _plan(20000.0, MATCHED)
    for bad in (np.nan, np.inf):
        x = _signal(3000, 20000.0, 2)
        x[1000] = bad
        assert np.isnan(matched_detection(x, 20000.0, plan=plan)).any()


@pytest.mark.parametrize("n", [3, 300, 6000])
def test_matched_detection_needed_keeps_the_head_bit_for_bit(n):
    """With `needed`, d[:needed] is what the whole computation gives, bit for bit; the
    template's tail is skipped (NaN) only where it lies wholly beyond `needed`."""
    plan = _plan(20000.0, MATCHED)
    x = _signal(n, 20000.0, n)
    full = matched_detection(x, 20000.0, plan=plan)
    tail = slip_template(20000.0, frequency_hz=plan.template_frequency_hz,
                         damping_ratio=plan.template_damping_ratio).size - 1
    for needed in sorted({0, 1, max(0, n - tail - 1), max(0, n - tail), n - 1, n}):
        d = matched_detection(x, 20000.0, plan=plan, needed=needed)
        head = max(n - tail, 0)
        assert np.array_equal(d[:max(needed, head)], full[:max(needed, head)])
        if needed <= head:
            assert np.all(np.isnan(d[head:]))
        else:
            assert np.array_equal(d, full)


def test_the_detector_reads_the_raw_span():
    assert DETECTORS["matched"].raw_span and not DETECTORS["envelope"].raw_span


@pytest.mark.parametrize("rate", [8000.0, 20000.0])
def test_blocks_equal_with_the_whole_detection_function(rate):
    """The engine reads no sample of d beyond what it asks for (`needed`): its blocks,
    first, interior and last, are those computed with every sample of d."""
    from vag.pipeline.detectors import _engine

    plan = _plan(rate, MATCHED)
    x = np.random.default_rng(int(rate)).standard_normal(round(2.5 * plan.block_len))
    x[::97] += 8.0  # peaks up to the blocks' ends

    def whole(x_ext, sampling_rate, *, plan, needed=None, at_start=True, at_end=True,
              work=None, extremes=None):  # (the span's extremes found again, too)
        return matched_detection(x_ext, sampling_rate, plan=plan, at_start=at_start,
                                 at_end=at_end)

    whole.raw_span = True  # type: ignore[attr-defined]
    for a, s, e, b in _engine.block_spans(x.size, plan):
        got = _engine.process_block(x[a:b], a, s, e, x.size, plan, matched_detection, None)
        ref = _engine.process_block(x[a:b], a, s, e, x.size, plan, whole, None)
        for name in ("frame_median", "frame_mad", "frame_flat", "peaks", "onsets", "values"):
            assert np.array_equal(getattr(got, name), getattr(ref, name)), name


@pytest.mark.parametrize("scale", [1.0, 3e-7, 2.0**90])
@pytest.mark.parametrize("rate", [8000.0, 20000.0])
def test_engine_on_the_unscaled_magnitude_is_bit_for_bit(rate, scale, monkeypatch):
    """The engine picks the peaks and takes the frame statistics of `matched_magnitude`'s
    float32 magnitude, dividing only what it keeps: every block's output (inner blocks,
    the last one with its float64 direct sum, a block with a NaN) is what the scaled
    float64 detection function gives."""
    from vag.pipeline.detectors import _engine, matched

    plan = _plan(rate, MATCHED)
    x = _signal(round(19.3 * rate), rate, 7) * scale
    x[round(3.1 * rate)] = np.nan
    det = DETECTORS["matched"]

    def outputs():
        work = _engine.Workspace()
        return [_engine.process_block(x[a:b], a, s, e, x.size, plan, det.function,
                                      det.onset_fraction, work)
                for a, s, e, b in _engine.block_spans(x.size, plan)]

    ours = outputs()
    monkeypatch.delattr(matched.matched_detection, "magnitude")
    theirs = outputs()
    assert len(ours) == len(theirs) == 3
    for a, b in zip(ours, theirs, strict=True):
        for field in dataclasses.fields(a):
            u, v = getattr(a, field.name), getattr(b, field.name)
            assert np.asarray(u).dtype == np.asarray(v).dtype
            assert np.array_equal(u, v, equal_nan=True), field.name
    assert ours[1].peaks.size > 50
