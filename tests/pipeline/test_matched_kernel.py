"""The ``matched`` detection function against its definition, computed directly.

``d[k] = |sum_j y_a[k + j] conj(h[j])| / sum |h|^2``, with ``y_a`` the analytic signal of
`y` (``scipy.signal.hilbert`` over the FFT length the kernel uses) and zero beyond the
block: the spectral product and the direct sum must agree to rounding, head and tail.
The kernel's FFTs are single precision (as the envelope's Hilbert transform): rounding of
2-3e-7 of the largest d, so the bound is `FLOAT32_TOL` of it.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import fft, signal

from vag.config import load_config
from vag.pipeline.detect import _plan
from vag.pipeline.detectors.matched import matched_detection, slip_template

MATCHED = load_config().replace("detect", method="matched").detect
#: Bound on |d - definition| relative to the block's largest d: float32's 6e-8 grown over
#: log2(m) FFT stages (2-3e-7 measured on these blocks).
FLOAT32_TOL = 2e-6


def _direct(y: np.ndarray, plan) -> np.ndarray:
    h = slip_template(plan.sampling_rate, frequency_hz=plan.template_frequency_hz,
                      damping_ratio=plan.template_damping_ratio)
    n = y.size
    ya = np.concatenate([signal.hilbert(y, N=fft.next_fast_len(n, real=True))[:n],
                         np.zeros(h.size)])
    z = np.array([np.sum(ya[k:k + h.size] * np.conj(h)) for k in range(n)])
    return np.abs(z) / np.sum(np.abs(h) ** 2)


@pytest.mark.parametrize("rate", [8000.0, 20000.0])
@pytest.mark.parametrize("n", [3, 60, 300, 2049, 6000])
def test_matched_detection_is_its_definition(rate, n):
    plan = _plan(rate, MATCHED)
    y = np.random.default_rng(n).standard_normal(n)
    d = matched_detection(y, rate, plan=plan)
    assert d.shape == (n,) and d.dtype == np.float64 and np.all(d >= 0)
    ref = _direct(y, plan)
    np.testing.assert_allclose(d, ref, rtol=0, atol=FLOAT32_TOL * ref.max())


@pytest.mark.parametrize("value", [0.0, 1.0])
def test_matched_detection_empty_silent_constant(value):
    plan = _plan(20000.0, MATCHED)
    assert matched_detection(np.empty(0), 20000.0, plan=plan).size == 0
    d = matched_detection(np.full(500, value), 20000.0, plan=plan)
    assert np.all(np.isfinite(d)) and np.all(d >= 0)
    ref = _direct(np.full(500, value), plan)
    np.testing.assert_allclose(d, ref, rtol=0, atol=FLOAT32_TOL * max(ref.max(), 1e-300))


@pytest.mark.parametrize("n", [3, 300, 6000])
def test_matched_detection_needed_keeps_the_head_bit_for_bit(n):
    """With `needed`, d[:needed] is what the whole computation gives, bit for bit; the
    template's tail is skipped (NaN) only where it lies wholly beyond `needed`."""
    plan = _plan(20000.0, MATCHED)
    y = np.random.default_rng(n).standard_normal(n)
    full = matched_detection(y, 20000.0, plan=plan)
    tail = slip_template(20000.0, frequency_hz=plan.template_frequency_hz,
                         damping_ratio=plan.template_damping_ratio).size - 1
    for needed in sorted({0, 1, max(0, n - tail - 1), max(0, n - tail), n - 1, n}):
        d = matched_detection(y, 20000.0, plan=plan, needed=needed)
        head = max(n - tail, 0)
        assert np.array_equal(d[:max(needed, head)], full[:max(needed, head)])
        if needed <= head:
            assert np.all(np.isnan(d[head:]))
        else:
            assert np.array_equal(d, full)


@pytest.mark.parametrize("rate", [8000.0, 20000.0])
def test_blocks_equal_with_the_whole_detection_function(rate):
    """The engine reads no sample of d beyond what it asks for (`needed`): its blocks,
    interior and last, are those computed with every sample of d."""
    from vag.pipeline.detectors import _engine

    plan = _plan(rate, MATCHED)
    x = np.random.default_rng(int(rate)).standard_normal(round(2.5 * plan.block_len))
    x[::97] += 8.0  # peaks up to the blocks' ends

    def whole(y, sampling_rate, *, plan, needed=None):
        return matched_detection(y, sampling_rate, plan=plan)

    for a, s, e, b in _engine.block_spans(x.size, plan):
        got = _engine.process_block(x[a:b], a, s, e, x.size, plan, matched_detection, None)
        ref = _engine.process_block(x[a:b], a, s, e, x.size, plan, whole, None)
        for name in ("frame_median", "frame_mad", "frame_flat", "peaks", "onsets", "values"):
            assert np.array_equal(getattr(got, name), getattr(ref, name)), name
