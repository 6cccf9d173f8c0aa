"""The block engine shared by every detection method.

Detection is defined on a fixed grid of blocks of `DetectorPlan.block_len` samples,
anchored at the first sample of the stream and independent of how the stream is read.
Each block is processed with `DetectorPlan.pad` samples of context on either side, more
than any rule looks at (the band-pass filter's ring-down, the detection function's
support, the peak-picking and onset windows), and keeps only what falls inside it:

1. band-pass (zero-phase Butterworth, second-order sections),
2. the method's detection function `d` (an instantaneous amplitude),
3. per frame of `frame_len` samples (frames tile the blocks): the median of `d` and its
   median absolute deviation (MAD),
4. candidates: samples where `d` is the largest within +- `separation` samples (the
   first sample of a plateau), with their onset time.

Because a block's output depends only on the samples of its own padded span, processing
the stream whole or in chunks of any size gives bit-for-bit the same output. What needs a
wider view (the running noise level, the threshold, bursts) is done afterwards on the
small per-frame and per-candidate arrays (`finalize`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy import signal

from vag.pipeline.detectors._running import running_median, running_quantile
from vag.pipeline.detectors.bursts import quantile

try:  # the in-place kernel behind scipy.signal.sosfilt (saves a copy of every block)
    from scipy.signal._sosfilt import _sosfilt
except ImportError:  # pragma: no cover - a scipy that moved it
    _sosfilt = None

#: Robust standard deviation per median absolute deviation (exact for a Gaussian).
MAD_TO_SIGMA = 1.4826
#: The band's upper edge is kept below this fraction of the sampling rate.
MAX_BAND_FRACTION_OF_RATE = 0.45
#: Length of the internal block grid, s (rounded to whole frames).
BLOCK_S = 8.0
#: The onset is searched for this far before a peak at most, s (a slip's envelope rises
#: within a fraction of a ms).
ONSET_SEARCH_S = 0.0015
#: Peaks this close to the start or end of the recording are edge effects, in periods of
#: the band's lower edge.
EDGE_PERIODS = 1.0
#: Frame statistics use every k-th sample, k = frame_len // STAT_SAMPLES (so 256-511 per frame).
STAT_SAMPLES = 256
#: Smallest context on each side of a block, s (the Hilbert transform's tails reach far).
MIN_PAD_S = 0.25
#: Relative level to which the band-pass impulse response must decay inside the context.
RINGDOWN_LEVEL = 1e-9
#: A noise level below this fraction of the stream's largest |sample| is taken as zero
#: signal (rounding noise of a constant or silent input must not yield events).
SILENCE_FRACTION = 1e-9
#: A frame in which more than this fraction of the samples repeat their predecessor
#: exactly is digital silence (a recorder not running, a zero-filled gap).
FLAT_FRACTION = 0.9


@dataclass(frozen=True)
class DetectorPlan:
    """Everything the engine derives from the parameters and the sampling rate.

    Attributes
    ----------
    method : str
    sampling_rate : float
        Hz.
    band_hz : tuple of float
        The band-pass edges actually used (after clamping to the sampling rate), Hz.
    sos : np.ndarray [shape=(n_sections, 6)]
    frame_len, block_len, pad, separation, onset_span, edge : int
        Samples.
    params : DetectSection
        The validated ``[detect]`` section the plan was made from; its keys are read as
        attributes of the plan (``plan.threshold_sigma``, ``plan.noise_window_s``,
        ``plan.template_frequency_hz``, ...), never copied.
    warnings : tuple of str
    """

    method: str
    sampling_rate: float
    band_hz: tuple[float, float]
    sos: np.ndarray
    frame_len: int
    block_len: int
    pad: int
    separation: int
    onset_span: int
    edge: int
    params: Any
    warnings: tuple[str, ...]

    def __getattr__(self, name: str) -> Any:
        params = self.__dict__.get("params")  # absent while unpickling
        if params is None or name.startswith("_") or name not in type(params).model_fields:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return getattr(params, name)

    @property
    def context_s(self) -> float:
        """Context read on either side of a block, s (the chunk overlap must cover it)."""
        return self.pad / self.sampling_rate


def _butter_sos(order: int, low: float, high: float, rate: float) -> np.ndarray:
    """The Butterworth band-pass sections (a copy of a cached design, which costs ~1 ms)."""
    return _butter_design(order, low, high, rate).copy()


@lru_cache(maxsize=32)
def _butter_design(order: int, low: float, high: float, rate: float) -> np.ndarray:
    return signal.butter(order, [low, high], btype="bandpass", fs=rate, output="sos")


@lru_cache(maxsize=32)
def _ringdown_s(order: int, low: float, high: float, rate: float) -> float:
    """Time for the band-pass impulse response to decay to `RINGDOWN_LEVEL`, s."""
    sos = _butter_sos(order, low, high, rate)
    n = int(min(rate * 20.0 / low + 16, 50 * rate))
    impulse = np.zeros(n)
    impulse[0] = 1.0
    h = np.abs(signal.sosfilt(sos, impulse))
    tail = np.maximum.accumulate(h[::-1])[::-1]
    below = np.flatnonzero(tail < RINGDOWN_LEVEL * h.max())
    return (below[0] if below.size else n) / rate


def make_plan(sampling_rate: float, params: Any, *, template_s: float) -> DetectorPlan:
    """Derive the plan; the band is clamped below the Nyquist limit with a warning.

    `params` is the validated ``[detect]`` section (its ``method`` is the plan's).
    `template_s` is the support of the method's detection function beyond a sample (s),
    part of the context. Raises ValueError when no band remains (the caller words it).
    """
    band_low_hz, band_high_hz = params.band_low_hz, params.band_high_hz
    filter_order, min_separation_ms = params.filter_order, params.min_separation_ms
    warnings: list[str] = []
    top = MAX_BAND_FRACTION_OF_RATE * sampling_rate
    high = band_high_hz
    if high > top:
        high = top
        warnings.append(
            f"microphone sampled at {sampling_rate:g} Hz: detection band "
            f"{band_low_hz:g}-{band_high_hz:g} Hz clamped to {band_low_hz:g}-{high:g} Hz "
            "(vag is specified for 8-100 kHz)")
    if band_low_hz >= high:
        raise ValueError(f"sampling rate {sampling_rate:g} Hz leaves no detection band above "
                         f"band_low_hz = {band_low_hz:g} Hz")
    sos = _butter_sos(filter_order, band_low_hz, high, sampling_rate)
    frame_len = max(1, round(params.noise_frame_ms * 1e-3 * sampling_rate))
    block_len = frame_len * max(1, round(BLOCK_S * sampling_rate / frame_len))
    separation = max(1, round(min_separation_ms * 1e-3 * sampling_rate))
    # forward + backward ring-down, plus what the detection function and the peak and onset
    # windows reach beyond a sample
    ring = _ringdown_s(filter_order, band_low_hz, high, sampling_rate)
    pad_s = max(MIN_PAD_S, 2 * ring + template_s + 2 * min_separation_ms * 1e-3)
    pad = math.ceil(pad_s * sampling_rate)
    return DetectorPlan(method=params.method, sampling_rate=float(sampling_rate),
                        band_hz=(float(band_low_hz), float(high)), sos=sos,
                        frame_len=frame_len, block_len=block_len, pad=pad,
                        separation=separation,
                        edge=math.ceil(EDGE_PERIODS * sampling_rate / band_low_hz),
                        onset_span=min(separation, max(1, round(ONSET_SEARCH_S * sampling_rate))),
                        params=params, warnings=tuple(warnings))


@dataclass(frozen=True)
class BlockOutput:
    """What one block contributes (global sample indices)."""

    frame_median: np.ndarray  # (n_frames,) median of d per frame
    frame_mad: np.ndarray  # (n_frames,) median absolute deviation of d per frame
    frame_flat: np.ndarray  # (n_frames,) bool, digital silence
    peak_abs: float  # largest |x| of the block: the scale for `SILENCE_FRACTION`
    peaks: np.ndarray  # (n_candidates,) int64, sample of the maximum of d
    onsets: np.ndarray  # (n_candidates,) int64, onset sample
    values: np.ndarray  # (n_candidates,) d at the peak


class Workspace:
    """Buffers reused from block to block (fresh memory for every block costs page faults).

    ``array(name, n)`` returns the first `n` elements of a float64 buffer kept under `name`
    (of `dtype` if given), grown when too small. An array obtained from it is overwritten by
    the next block.
    """

    def __init__(self) -> None:
        self._buffers: dict[str, np.ndarray] = {}

    def array(self, name: str, n: int, dtype: Any = np.float64) -> np.ndarray:
        """A buffer of at least `n` elements, its first `n` returned (uninitialised)."""
        buf = self._buffers.get(name)
        if buf is None or buf.size < n or buf.dtype != dtype:
            buf = self._buffers[name] = np.empty(n, dtype=dtype)
        return buf[:n]


@lru_cache(maxsize=32)
def _sos_zi(sos_bytes: bytes, n_sections: int) -> np.ndarray:
    """`scipy.signal.sosfilt_zi` of the sections, cached (the plan's filter is fixed)."""
    zi = signal.sosfilt_zi(np.frombuffer(sos_bytes).reshape(n_sections, 6))
    zi.setflags(write=False)
    return zi


def _bandpass(x: np.ndarray, sos: np.ndarray, work: Workspace | None = None) -> np.ndarray:
    """``scipy.signal.sosfiltfilt(sos, x, padlen=...)``, bit for bit, with less overhead.

    The same odd extension, initial conditions and two `sosfilt` passes, but the
    extension is built once in the buffer the forward pass filters in place, and the
    initial conditions of the sections are computed once per filter (`_sos_zi`). With a
    `work` space, the result lives in one of its buffers (valid until the next block).
    """
    if x.size < 2:
        return np.zeros_like(x)
    padlen = min(3 * (2 * sos.shape[0] + 1), x.size - 1)
    n = x.size
    zi = _sos_zi(np.ascontiguousarray(sos, dtype=np.float64).tobytes(), sos.shape[0])
    work = work or Workspace()
    ext = work.array("bandpass", n + 2 * padlen)[None]
    e = ext[0]
    e[padlen:padlen + n] = x
    e[:padlen] = 2 * x[0] - x[padlen:0:-1]  # scipy.signal._arraytools.odd_ext
    e[padlen + n:] = 2 * x[-1] - x[-2:-padlen - 2:-1]
    e = _sosfilt_inplace(sos, ext, zi * e[0])
    back = work.array("bandpass_back", e.size)[None]
    back[0] = e[::-1]
    return _sosfilt_inplace(sos, back, zi * back[0, 0])[::-1][padlen:padlen + n]


def _sosfilt_inplace(sos: np.ndarray, x2d: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """Filter the single row of C-contiguous float64 `x2d` (shape (1, n)), in place."""
    if _sosfilt is None:  # scipy without the private kernel: the public function (a copy)
        return signal.sosfilt(sos, x2d[0], zi=zi)[0]
    _sosfilt(np.ascontiguousarray(sos, dtype=np.float64), x2d, zi[None].copy())
    return x2d[0]


def _window_peaks(d: np.ndarray, lo: int, hi: int, sep: int) -> np.ndarray:
    """Samples of ``[lo, hi)`` where `d` is the largest within +- `sep` (local maxima).

    A local maximum rises from its left neighbour and is not below its right one (the first
    sample of a plateau); of two equal peaks within `sep` the earlier is kept. Working on
    the local maxima only (a few per ms) keeps this cheap.
    """
    a, b = max(lo - sep, 0), min(hi + sep, d.size)
    seg = d[a:b]
    if seg.size == 0:
        return np.empty(0, dtype=np.int64)
    if seg.size == 1:
        idx = np.flatnonzero(seg > 0)
    else:  # beyond both ends of the window counts as -inf
        # rising into a sample and not rising out of it (d is finite: not below the next)
        rise = seg[1:] > seg[:-1]
        idx = np.flatnonzero(rise[:-1] > rise[1:]) + 1
        idx = idx[seg[idx] > 0]
        head = [0] if seg[0] >= seg[1] and seg[0] > 0 else []
        tail = [seg.size - 1] if seg[-1] > seg[-2] and seg[-1] > 0 else []
        if head or tail:
            idx = np.concatenate((head, idx, tail)).astype(np.int64)
    val = seg[idx]
    keep = np.ones(idx.size, dtype=bool)
    for j in range(1, idx.size):  # pairs of maxima j apart in rank, while any is within sep
        near = (idx[j:] - idx[:-j]) <= sep
        if not near.any():
            break
        # the earlier goes where it is below the later, the later where it is not above
        # (val > 0: no NaN, so "not below" is "not above"); for booleans a & ~b is a > b
        below = val[:-j] < val[j:]
        np.greater(keep[:-j], near & below, out=keep[:-j])
        np.greater(keep[j:], np.greater(near, below, out=below), out=keep[j:])
    # The window's maximum is a local maximum inside it or one of its two ends: a bump on
    # the decaying tail of a larger peak just beyond `sep` is not a slip of its own (tested
    # on the maxima kept so far, an eighth of them)
    idx, val = idx[keep], val[keep]
    peaks = idx[(val >= seg[np.maximum(idx - sep, 0)])
                & (val >= seg[np.minimum(idx + sep, seg.size - 1)])] + a
    return peaks[(peaks >= lo) & (peaks < hi)]


def _onsets(d: np.ndarray, peaks: np.ndarray, span: int, fraction: float | None) -> np.ndarray:
    """Last sample before each peak (within `span`) where d rises through fraction x peak."""
    if fraction is None or peaks.size == 0:
        return peaks.copy()
    # windows d[peak - span .. peak]; before the start of d, d[0] stands in (the few peaks
    # that close to it take the slower clipped gather)
    if peaks.min() >= span:
        window = np.lib.stride_tricks.sliding_window_view(d, span + 1)[peaks - span]
    else:
        window = d[np.clip(peaks[:, None] + np.arange(-span, 1), 0, d.size - 1)]
    below = window < (fraction * d[peaks])[:, None]
    last = span - np.argmax(below[:, ::-1], axis=1)  # index into the window of the last True
    onset = peaks - span + last + 1
    return np.where(below.any(axis=1), onset, np.maximum(peaks - span, 0))


def _frame_stats(d: np.ndarray, frame_len: int, work: Workspace | None = None, *,
                 divisor: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Median and MAD of ``d / divisor`` (in float64) per frame (the last frame may be
    shorter).

    From every k-th sample, k = frame_len // `STAT_SAMPLES` (256-511 per frame): `d` is smooth (its
    bandwidth is the band's), so more samples add cost but hardly information.
    """
    step = max(1, frame_len // STAT_SAMPLES)
    n_full = d.size // frame_len
    frames = [d[:n_full * frame_len].reshape(n_full, frame_len)[:, ::step]]
    if d.size > n_full * frame_len:
        frames.append(d[n_full * frame_len:][None, ::step])
    work = work or Workspace()
    meds, mads = [], []
    for f in frames:
        rows = work.array("frames", f.size).reshape(f.shape)
        if divisor != 1.0:
            np.divide(f, divisor, out=rows, dtype=np.float64)  # (as a copy, then divided)
        else:
            np.copyto(rows, f)
        m = _row_medians(rows, in_place=True)
        # the deviations in the partitioned rows themselves: a row's order does not change
        # the median of its deviations
        dev = np.subtract(rows, m[:, None], out=rows)
        meds.append(m)
        mads.append(_row_medians(np.abs(dev, out=dev), in_place=True))
    return np.concatenate(meds), np.concatenate(mads)


def _row_medians(f: np.ndarray, *, in_place: bool = False) -> np.ndarray:
    """``np.median(f, axis=1)`` for finite `f`, bit for bit, without its NaN check.

    With `in_place`, `f` (C-contiguous) is partitioned itself instead of a copy.
    """
    h = f.shape[1] // 2
    # one selection: for an even width the lower middle is the largest of the lower half
    # (numpy's partition at two kth is several times slower than at one)
    if in_place:
        f.partition(h, axis=1)
        part = f
    else:
        part = np.partition(f, h, axis=1)
    if f.shape[1] % 2:
        return part[:, h].copy()
    return (part[:, :h].max(axis=1) + part[:, h]) / 2


def _flat_frames(x: np.ndarray, lo: int, hi: int, frame_len: int) -> np.ndarray:
    """Per frame of ``x[lo:hi]``: whether it is digital silence (`FLAT_FRACTION`)."""
    core = x[lo:hi]
    if core.size == 0:
        return np.zeros(0, dtype=bool)
    same = np.empty(core.size, dtype=bool)
    same[0] = lo > 0 and x[lo - 1] == core[0]
    np.equal(core[1:], core[:-1], out=same[1:])
    n_full = core.size // frame_len
    # the share of repeats per frame, as the frame's mean of `same` (a float64 sum of
    # zeros and ones over its length) would give it; few repeats (a float signal) counted
    # from their positions (up to ~3 %: there it costs what counting along the rows does)
    full = same[:n_full * frame_len]
    if np.count_nonzero(full) <= full.size // 32:
        counts = np.bincount(np.flatnonzero(full) // frame_len, minlength=n_full)
    else:
        counts = np.count_nonzero(full.reshape(n_full, frame_len), axis=1)
    fractions = counts / frame_len
    if core.size > n_full * frame_len:
        rest = same[n_full * frame_len:]
        fractions = np.append(fractions, np.count_nonzero(rest) / rest.size)
    return fractions > FLAT_FRACTION


def process_block(x_ext: np.ndarray, ext_start: int, block_start: int, block_stop: int,
                  n_samples: int, plan: DetectorPlan, detection: Callable[..., np.ndarray],
                  onset_fraction: float | None, work: Workspace | None = None) -> BlockOutput:
    """Run steps 1-4 on one block given its padded span ``x_ext`` (from `ext_start`).

    `work` carries buffers from one block to the next (optional; results are the same).
    A detection that reads the raw span (``raw_span``) is also given the span's
    ``extremes`` (its largest and smallest sample, from the block's own and the context's).
    """
    work = work or Workspace()
    lo, hi = block_start - ext_start, block_stop - ext_start
    # what is read of d: the block, and the peak window beyond its end (`_window_peaks`)
    needed = min(x_ext.size, hi + plan.separation)
    divisor = 1.0  # d / divisor is the detection function (`_scaled_magnitude`)
    # the block's largest and smallest samples: the scale of digital silence (`_peak_abs`)
    extremes = _extremes(x_ext[lo:hi])
    if getattr(detection, "raw_span", False):  # it band-passes in its own spectrum
        scaled = _scaled_magnitude(detection, onset_fraction)
        # (it scales the span by its extremes: the block's and its context's)
        span = _joined(extremes, _extremes(x_ext[:lo]), _extremes(x_ext[hi:]))
        d = (scaled or detection)(x_ext, plan.sampling_rate, plan=plan, needed=needed,
                                  at_start=ext_start == 0,
                                  at_end=ext_start + x_ext.size == n_samples, work=work,
                                  extremes=span)
        if scaled:
            d, divisor = d
    else:
        d = detection(_bandpass(x_ext, plan.sos, work), plan.sampling_rate, plan=plan,
                      needed=needed)
    median, mad = _frame_stats(d[lo:hi], plan.frame_len, work, divisor=divisor)
    flat = _flat_frames(x_ext, lo, hi, plan.frame_len)
    # the filter and the Hilbert transform ring at the ends of the recording itself
    first, last = plan.edge - ext_start, n_samples - plan.edge - ext_start
    peaks = _window_peaks(d, max(lo, first), min(hi, last), plan.separation)
    onsets = _onsets(d, peaks, plan.onset_span, onset_fraction)
    return BlockOutput(frame_median=median.astype(np.float64), frame_mad=mad.astype(np.float64),
                       frame_flat=flat,
                       peak_abs=_peak_abs(x_ext[lo:hi], extremes),
                       peaks=(peaks + ext_start).astype(np.int64),
                       onsets=(onsets + ext_start).astype(np.int64),
                       values=d[peaks].astype(np.float64) / divisor)


def _scaled_magnitude(detection: Callable[..., Any], onset_fraction: float | None
                      ) -> Callable[..., tuple[np.ndarray, float]] | None:
    """The detection's ``magnitude`` (its attribute: ``(m, divisor)``, the function
    ``m / divisor`` in float64, `m` perhaps float32, in the same order and ties), where the
    engine reads no more than that order of `d` (no onset rule): the peaks are picked on
    `m` and only what is kept is divided (`matched.matched_magnitude`)."""
    return getattr(detection, "magnitude", None) if onset_fraction is None else None


def _peak_abs(x: np.ndarray, extremes: tuple[float, float] | None = None) -> float:
    """``float(np.max(np.abs(x)))`` (0 when empty) without the array of |x|: the larger of
    the maximum and minus the minimum (NaN if any is; ``abs`` makes a -0.0 one 0.0).
    `extremes`: `_extremes` of `x`, where known."""
    if x.size == 0:
        return 0.0
    hi, lo = _extremes(x) if extremes is None else extremes
    return abs(max(hi, -lo))


def _extremes(x: np.ndarray) -> tuple[float, float] | None:
    """``(float(x.max()), float(x.min()))``, None when `x` is empty."""
    return (float(x.max()), float(x.min())) if x.size else None


def _joined(*parts: tuple[float, float] | None) -> tuple[float, float]:
    """The `_extremes` of the concatenation of arrays from theirs (None: an empty one; at
    least one not), NaN both where any is NaN, as ``np.max`` and ``np.min`` of it. (Of
    equal zeros of either sign, whichever comes first: numpy's choice may differ, which no
    caller sees; `matched._continued` scales by their difference.)"""
    given = [p for p in parts if p is not None]
    if any(math.isnan(h) or math.isnan(lo) for h, lo in given):
        return float("nan"), float("nan")
    return max(h for h, _ in given), min(lo for _, lo in given)


def block_spans(n_samples: int, plan: DetectorPlan) -> Iterator[tuple[int, int, int, int]]:
    """``(ext_start, block_start, block_stop, ext_stop)`` of every block, in order."""
    for start in range(0, n_samples, plan.block_len):
        stop = min(start + plan.block_len, n_samples)
        yield max(0, start - plan.pad), start, stop, min(n_samples, stop + plan.pad)


@dataclass(frozen=True)
class Candidates:
    """The engine's output over a whole stream, before thresholding."""

    frame_median: np.ndarray
    frame_mad: np.ndarray
    frame_flat: np.ndarray
    peak_abs: float
    peaks: np.ndarray
    onsets: np.ndarray
    values: np.ndarray


def collect(outputs: Iterator[BlockOutput]) -> Candidates:
    """Concatenate the outputs of consecutive blocks."""
    parts = list(outputs)
    if not parts:
        empty_i, empty_f = np.empty(0, dtype=np.int64), np.empty(0)
        return Candidates(empty_f, empty_f, np.zeros(0, dtype=bool), 0.0, empty_i, empty_i,
                          empty_f)
    return Candidates(
        frame_median=np.concatenate([p.frame_median for p in parts]),
        frame_mad=np.concatenate([p.frame_mad for p in parts]),
        frame_flat=np.concatenate([p.frame_flat for p in parts]),
        peak_abs=max(p.peak_abs for p in parts),
        peaks=np.concatenate([p.peaks for p in parts]),
        onsets=np.concatenate([p.onsets for p in parts]),
        values=np.concatenate([p.values for p in parts]),
    )


#: Passes of the noise estimate: events from the running levels mark the busy frames, the
#: levels from the quiet frames give the next pass's events (a second pass finds the weaker
#: slips of a long burst that lifted the first one's levels).
NOISE_PASSES = 3
#: A running quantile of quiet frames needs at least 1 / this of its window quiet.
MIN_QUIET_PER_WINDOW = 10


def _noise_quantile(values: np.ndarray, silent: np.ndarray, plan: DetectorPlan) -> np.ndarray:
    """The running low quantile over `noise_window_s` (NaN where the window is all silent),
    per row of `values` [shape=(rows, n_frames)] or of 1-d `values`."""
    live = np.where(silent, np.nan, values)  # digital silence says nothing about the noise
    return running_quantile(live, _window_frames(plan), plan.noise_quantile)


def _window_frames(plan: DetectorPlan) -> int:
    return max(1, round(plan.noise_window_s * plan.sampling_rate / plan.frame_len))


def _quiet_quantile(values: np.ndarray, quiet: np.ndarray, plan: DetectorPlan) -> np.ndarray:
    """Per frame, the `noise_floor_quantile` of the quiet frames after their slow change
    (gain drift) is taken out; per row of `values` [shape=(rows, n_frames)] (the frames'
    medians and MADs: their running medians in one call), each as it would be alone.

    The slow change is the running median of the quiet frames within `noise_window_s`
    (the median follows a steep drift without lag; a low quantile reaches into the
    window's low-gain side), interpolated where a window holds fewer than
    1 / `MIN_QUIET_PER_WINDOW` quiet frames (inside a long burst); each quiet frame is
    taken relative to it, and the recording's `noise_floor_quantile` of those ratios
    scales it: without drift, the quietest 1 % of the quiet frames, as the
    whole-recording cap was.
    """
    window = _window_frames(plan)
    trends = running_median(np.where(quiet, values, np.nan), window,
                            min_periods=max(1, window // MIN_QUIET_PER_WINDOW))
    out = []
    for row, trend in zip(values, trends, strict=True):
        known = np.flatnonzero(np.isfinite(trend))
        trend = np.interp(np.arange(row.size), known, trend[known])
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = row[quiet] / trend[quiet]
        ratio = ratio[np.isfinite(ratio)]
        out.append((quantile(ratio, plan.noise_floor_quantile) if ratio.size else 1.0)
                   * trend)
    return np.array(out)


def _silent(c: Candidates) -> np.ndarray:
    """Frames of digital silence (or as good as: median below `SILENCE_FRACTION` of the
    peak)."""
    return c.frame_flat | (c.frame_median <= SILENCE_FRACTION * c.peak_abs)


def _enough_quiet(quiet: np.ndarray, silent: np.ndarray, plan: DetectorPlan) -> bool:
    """Whether the quiet frames can give the levels (`_quiet_quantile`): the recording
    is at least a window long, some window holds 1 / `MIN_QUIET_PER_WINDOW` of it quiet
    (the trend is interpolated between such windows) and there are 1 /
    `noise_floor_quantile` quiet frames at least (fewer, and that quantile of their ratios
    to the trend is their lowest: 55 quiet frames of a recording that stick-slips
    throughout put the level 11 % lower and added 136 false slips in its trains)."""
    window = _window_frames(plan)
    if (np.count_nonzero(~silent) < window
            or np.count_nonzero(quiet) < math.ceil(1.0 / plan.noise_floor_quantile)):
        return False
    counts = np.cumsum(np.concatenate(([0], quiet.astype(np.int64))))
    per_window = counts[min(window, quiet.size):] - counts[:max(quiet.size - window, 0) + 1]
    return bool(per_window.max() >= max(1, window // MIN_QUIET_PER_WINDOW))


def _busy_frames(c: Candidates, base: np.ndarray, sigma: np.ndarray,
                 plan: DetectorPlan) -> np.ndarray:
    """Frames within ``max_event_gap_ms`` of an event at these noise levels."""
    frame = c.peaks // plan.frame_len
    # the event threshold per frame (the candidates' own arithmetic, on the frames: one
    # gather per candidate), none in digital silence
    with np.errstate(invalid="ignore"):
        level = base + plan.threshold_sigma * np.maximum(sigma, SILENCE_FRACTION * c.peak_abs)
        level[c.frame_flat] = np.inf
        over = c.values > level[frame]
    n = c.frame_median.size
    hit = np.zeros(n, dtype=bool)  # the frames with an event (`np.unique` of them, sorted)
    hit[frame[over]] = True
    hit = np.flatnonzero(hit)
    reach = round(plan.max_event_gap_ms * 1e-3 * plan.sampling_rate / plan.frame_len)
    marks = (np.bincount(np.clip(hit - reach, 0, None), minlength=n + 1)
             - np.bincount(np.minimum(hit + reach + 1, n), minlength=n + 1))
    return np.cumsum(marks[:-1]) > 0


def running_levels(c: Candidates, plan: DetectorPlan) -> tuple[np.ndarray, np.ndarray]:
    """The plain running levels that `noise_levels` starts from: the running
    `noise_quantile` over `noise_window_s` of the per-frame medians and of the MADs
    (x 1.4826), digital silence left out (NaN where a window holds nothing else)."""
    base, mad = _noise_quantile(np.stack((c.frame_median, c.frame_mad)), _silent(c), plan)
    return base, MAD_TO_SIGMA * mad


def noise_levels(c: Candidates, plan: DetectorPlan, *, busy: np.ndarray | None = None,
                 running: tuple[np.ndarray, np.ndarray] | None = None,
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Noise baseline and robust standard deviation of `d`, per frame.

    Each comes from the per-frame medians and MADs (x 1.4826) of the *quiet* frames,
    those farther than ``max_event_gap_ms`` from every event: their running
    `noise_quantile` over `noise_window_s` follows the slow gain drift, and the recording's
    `noise_floor_quantile` of the quiet frames relative to it scales it (`_quiet_quantile`;
    without drift, the quietest 1 % of the quiet frames, as the whole-recording cap was).
    The events that mark the busy frames come first from the plain running quantile over
    the window, then (`NOISE_PASSES`) from the quiet frames' levels. A frame inside a burst
    takes the level of the quiet frames around it, however long the burst (a 1 deg/s motion
    lasts 80 s, all of it stick-slip). Before, a cap by the quietest 1 % of the whole
    recording handled such bursts but took the level of its lowest-gain stretch
    everywhere: under +-60 % drift 2x too low where the gain was high, and noise peaks
    made trains there. `busy` (per frame, optional): more frames that are not quiet, those
    of the trains found at these levels (`train_frames`: weak stick-slip that no event
    marks would lift the level). Where the recording is shorter than the window, or no
    window holds 1 / `MIN_QUIET_PER_WINDOW` of it quiet (stick-slip throughout;
    `_enough_quiet`), the running quantile is capped by the `noise_floor_quantile` of all
    the recording's frames instead, as before (before, also wherever fewer quiet frames
    than one window remained: under drift that cap, the level of the lowest-gain stretch,
    made hundreds of false slips where the gain was 2x higher). Median and spread are
    kept apart so that a stationary tone (mains hum), which lifts the baseline but hardly
    the spread, neither triggers events nor hides them. Frames of digital silence (90 % of
    samples repeating exactly: the Hilbert transform leaks a faint copy of the neighbouring
    signal into them) are left out, and `finalize` takes no event from them; where nothing
    else is left the levels are NaN. `running`: the `running_levels` of `c` when already
    computed (they do not depend on `busy`).
    """
    if c.frame_median.size == 0:
        return c.frame_median.copy(), c.frame_mad.copy()
    silent = _silent(c)
    run_base, run_sigma = running_levels(c, plan) if running is None else running
    undefined = np.isnan(run_base)
    base, sigma = run_base, run_sigma
    frames = np.stack((c.frame_median, c.frame_mad))  # (`_quiet_quantile` of both at once)
    previous = None
    for _ in range(NOISE_PASSES):
        quiet = ~silent & ~_busy_frames(c, base, sigma, plan)
        if busy is not None and _enough_quiet(quiet & ~busy, silent, plan):
            quiet &= ~busy  # (where the trains leave too few quiet frames, the events rule)
        if previous is not None and np.array_equal(quiet, previous):
            break  # the same quiet frames give the same levels
        previous = quiet
        if not _enough_quiet(quiet, silent, plan):
            kept = ~silent
            if not kept.any():
                return run_base, run_sigma
            return (np.fmin(run_base, np.quantile(c.frame_median[kept],
                                                  plan.noise_floor_quantile)),
                    np.fmin(run_sigma, MAD_TO_SIGMA * np.quantile(
                        c.frame_mad[kept], plan.noise_floor_quantile)))
        level, mad = _quiet_quantile(frames, quiet, plan)
        base = np.where(undefined, np.nan, level)
        sigma = np.where(undefined, np.nan, MAD_TO_SIGMA * mad)
    return base, sigma


def finalize(c: Candidates, plan: DetectorPlan, *,
             levels: tuple[np.ndarray, np.ndarray] | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Indices into the candidates that are events, and the noise sd at each candidate.

    A candidate is a slip event when its peak exceeds the noise baseline by more than
    `threshold_sigma` robust standard deviations of the noise. `levels`: the
    `noise_levels` of `c` when already computed.
    """
    if c.peaks.size == 0:
        return np.empty(0, dtype=np.int64), np.empty(0)
    base_frames, sigma_frames = noise_levels(c, plan) if levels is None else levels
    frame = c.peaks // plan.frame_len
    sigma = np.maximum(sigma_frames[frame], SILENCE_FRACTION * c.peak_abs)
    keep = np.flatnonzero((c.values > base_frames[frame] + plan.threshold_sigma * sigma)
                          & ~c.frame_flat[frame])
    return keep, sigma


def candidate_scores(c: Candidates, plan: DetectorPlan, *,
                     levels: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Each candidate's peak above the noise baseline in robust noise sds (-inf in digital
    silence or where the noise is undefined): what period-aware bursts gate on.
    `levels`: the `noise_levels` of `c` when already computed."""
    if c.peaks.size == 0:
        return np.empty(0)
    base_frames, sigma_frames = noise_levels(c, plan) if levels is None else levels
    frame = c.peaks // plan.frame_len
    sigma = np.maximum(sigma_frames[frame], SILENCE_FRACTION * c.peak_abs)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = (c.values - base_frames[frame]) / sigma
    z[~np.isfinite(z) | c.frame_flat[frame]] = -np.inf
    return z


def quiet_frames(c: Candidates, plan: DetectorPlan,
                 levels: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Per frame, whether it is quiet at these `levels` (`noise_levels`): not digital
    silence and farther than ``max_event_gap_ms`` from every event."""
    return ~_silent(c) & ~_busy_frames(c, levels[0], levels[1], plan)


def train_frames(times_s: np.ndarray, burst_ids: np.ndarray, c: Candidates,
                 plan: DetectorPlan) -> np.ndarray:
    """Per frame, whether it lies within ``max_event_gap_ms`` of a burst's span, from its
    first to its last slip (`times_s` from the stream's first sample, s; `burst_ids` -1
    for an isolated event): stick-slip, however weak its slips, and not the noise."""
    n = c.frame_median.size
    inb = burst_ids >= 0
    if not inb.any():
        return np.zeros(n, dtype=bool)
    b, t = burst_ids[inb], times_s[inb]
    lo_t = np.full(b.max() + 1, np.inf)
    hi_t = np.full(b.max() + 1, -np.inf)
    np.minimum.at(lo_t, b, t)
    np.maximum.at(hi_t, b, t)
    used = np.isfinite(lo_t)
    reach = plan.max_event_gap_ms * 1e-3
    per_s = plan.sampling_rate / plan.frame_len
    lo = np.clip(np.floor((lo_t[used] - reach) * per_s).astype(np.int64), 0, n)
    hi = np.clip(np.floor((hi_t[used] + reach) * per_s).astype(np.int64) + 1, 0, n)
    marks = np.zeros(n + 1, dtype=np.int64)
    np.add.at(marks, lo, 1)
    np.add.at(marks, hi, -1)
    return np.cumsum(marks[:-1]) > 0
