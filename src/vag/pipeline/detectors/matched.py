"""The ``matched`` detector: correlation with the model's slip transient.

At break-away the mass's acceleration jumps and rings down as ``exp(-xi w_n t)
cos(w_d t)``, with ``w_n = sqrt(k / m)`` and ``w_d = w_n sqrt(1 - xi^2)`` (the paper's
oscillator; 219 Hz and xi = 0.27 by default). Correlating the band-passed signal with
the complex template ``h(t) = exp(-xi w_n t) exp(i w_d t)`` is the matched filter for that
waveform at an unknown phase: in white noise it maximises the signal-to-noise ratio, and
its magnitude peaks at the transient's onset, with no ripple.

The detector reads the raw span of a block (``matched_detection.raw_span``) and does the
band-pass in the same spectrum as the correlation: the zero-phase Butterworth band-pass
(``sosfiltfilt``) has the gain ``|H(f)|^2``, the analytic signal doubles the positive
frequencies, and the correlation multiplies by ``conj(T(f))``; one real FFT, one product
with the cached ``2 |H|^2 conj(T)`` and the complex inverse FFT, in single precision (as
`envelope`'s Hilbert transform: its ~1e-7 relative rounding is far below any noise a
threshold compares with). The spectrum is zero over the negative frequencies, so the
inverse FFT is two of half the length, one for the even and one for the odd samples: the
same arithmetic, but half the scratch memory, which pocketfft allocates afresh on every
call (a whole-length one cost ~5 000 page faults per minute of 20 kHz signal, ~15 ms).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from scipy import fft, signal

if TYPE_CHECKING:
    from vag.pipeline.detectors._engine import DetectorPlan, Workspace

#: Template length in decay time constants 1 / (xi w_n): exp(-5) of the start remains.
TEMPLATE_TIME_CONSTANTS = 2.0
#: The analytic band-pass kernel is kept out to where it falls below this fraction of its
#: peak (for the last outputs of a recording, summed directly).
KERNEL_LEVEL = 1e-10


def slip_template(
    sampling_rate: float, *, frequency_hz: float, damping_ratio: float
) -> np.ndarray:
    """The complex slip template ``exp(-xi w_n t) exp(i w_d t)``, t = 0 .. 5 / (xi w_n).

    Parameters
    ----------
    sampling_rate : float
        Hz.
    frequency_hz : float
        Undamped natural frequency f_n = w_n / (2 pi), Hz.
    damping_ratio : float
        xi, in (0, 1).

    Returns
    -------
    np.ndarray [shape=(L,), complex]
    """
    w_n = 2 * math.pi * frequency_hz
    decay = damping_ratio * w_n
    w_d = w_n * math.sqrt(max(1.0 - damping_ratio**2, 1e-6))
    n = max(2, math.ceil(TEMPLATE_TIME_CONSTANTS / decay * sampling_rate))
    t = np.arange(n) / sampling_rate
    return np.exp(-decay * t) * np.exp(1j * w_d * t)


def matched_detection(x: np.ndarray, sampling_rate: float, *, plan: DetectorPlan,
                      needed: int | None = None, at_start: bool = True,
                      at_end: bool = True, work: Workspace | None = None,
                      extremes: tuple[float, float] | None = None) -> np.ndarray:
    """Magnitude of the correlation of the band-passed `x` with the slip template.

    Scaled so that a transient ``A exp(-xi w_n t) cos(w_d t + phi)`` that matches the
    template gives ``A`` at its onset: ``d[k] = |sum_j y_a[k + j] conj(h[j])| / sum |h|^2``
    over ``k + j < n``: ``y_a`` is the analytic signal of the zero-phase band-pass of `x`
    (the plan's sections forward and back, as ``scipy.signal.sosfiltfilt``), zero beyond
    the span. Where the span ends at an end of the recording (`at_start`, `at_end`), `x` is
    continued there as ``sosfiltfilt`` continues it (its odd extension of ``padlen``
    samples, then the constant that reaches) over `plan.pad` samples, so the band-pass sees
    no step; elsewhere the span's `plan.pad` of context holds the ring-down of the
    circular wrap away from the block (`RINGDOWN_LEVEL`).

    Parameters
    ----------
    x : np.ndarray [shape=(n,)]
        Raw microphone signal of one padded block (mic units).
    sampling_rate : float
        Hz.
    plan : DetectorPlan
        Supplies ``sos``, ``pad``, ``template_frequency_hz`` and ``template_damping_ratio``.
    needed : int, optional
        Only ``d[:needed]`` is used (the block engine reads no further than its block's
        end plus the peak window); where that ends before the last L - 1 samples, which
        see the zeros beyond the span and take a direct sum of their own, those are not
        computed and left NaN. None: all of `d`.
    at_start, at_end : bool
        Whether the span begins (ends) at the recording's first (last) sample.
    work : Workspace, optional
        Buffers reused from block to block (fresh ones cost a page fault per 4 KiB); the
        result then lives in one of them, valid until the next block.
    extremes : (float, float), optional
        ``(x.max(), x.min())`` where already known (the block engine has its block's, and
        takes the context's: a pass over the span less).

    Returns
    -------
    np.ndarray [shape=(n,), float64]
        Detection function, mic units, >= 0 (NaN beyond `needed` where not computed).
    """
    magnitude, divisor = matched_magnitude(x, sampling_rate, plan=plan, needed=needed,
                                           at_start=at_start, at_end=at_end, work=work,
                                           extremes=extremes)
    d = np.empty(x.size) if work is None else work.array("matched", x.size)
    return np.divide(magnitude, np.float64(divisor), out=d)  # (in float64)


def matched_magnitude(x: np.ndarray, sampling_rate: float, *, plan: DetectorPlan,
                      needed: int | None = None, at_start: bool = True,
                      at_end: bool = True, work: Workspace | None = None,
                      extremes: tuple[float, float] | None = None,
                      ) -> tuple[np.ndarray, float]:
    """`matched_detection` as ``(m, divisor)``, ``d = m.astype(float64) / divisor``.

    `m` is the correlation's magnitude before the scaling, float32 where it is computed in
    single precision (every block but a recording's last, whose last L - 1 outputs are a
    float64 direct sum; float64 for a non-finite `x`). Dividing by the positive `divisor`
    keeps the order of float32 values and ties (their gaps, 2^-24 relative or more, stay
    apart in float64): the block engine picks the peaks of `m` itself, and divides only
    what it keeps (the peaks' values, the samples of the frame statistics). Parameters as
    `matched_detection`'s.
    """
    n = x.size
    if n < 2:  # nothing to band-pass (as the engine's band-pass of under 2 samples)
        return np.zeros(n), 1.0
    h = slip_template(sampling_rate, frequency_hz=plan.template_frequency_hz,
                      damping_ratio=plan.template_damping_ratio)
    sos_key = np.ascontiguousarray(plan.sos, dtype=np.float64).tobytes()
    left, right = plan.pad * at_start, plan.pad * at_end
    m = 2 * fft.next_fast_len((left + n + right + 1) // 2, real=True)
    buf, scale = _continued(x, left, right, m, plan.sos.shape[0], work, extremes)
    head = max(0, n - h.size + 1)  # z[:head] needs y_a[:n] only: one product of spectra
    tail = head < n and (needed is None or needed > head)
    # float32 where every output is: the spectrum's (the tail's direct sum is float64)
    dtype = np.float32 if buf.dtype == np.float32 and not tail else np.float64
    d = (np.empty(n, dtype=dtype) if work is None
         else work.array(f"matched_{np.dtype(dtype).name}", n, dtype))
    if tail:  # the last L - 1 outputs see the zeros beyond the span: a direct sum
        kernel = _analytic_kernel(sos_key, plan.pad)
        y_a = _analytic_part(buf, left + head, left + n, kernel)
        d[head:] = np.abs(signal.oaconvolve(y_a, np.conj(h[::-1]), mode="full")[
            h.size - 1:h.size - 1 + n - head])
    elif head < n:
        d[head:] = np.nan  # not read by the caller
    if head:
        half = fft.rfft(buf, overwrite_x=True)
        even, odd = _correlation_spectra(sos_key, h.tobytes(), m, half.dtype.str)
        top = even.size  # m / 2: the negative frequencies and the Nyquist bin are zero
        spectrum = (np.empty(m, dtype=half.dtype) if work is None
                    else work.array("matched_spectrum", m, half.dtype))
        for phase, product in ((0, even), (1, odd)):
            part = spectrum[phase * top:(phase + 1) * top]
            with np.errstate(invalid="ignore"):  # NaN in x: NaN out, as through sosfilt
                np.multiply(half[:top], product, out=part)
            z = fft.ifft(part, overwrite_x=True)
            first = (left - phase + 1) // 2  # z[2 j + phase] is this z[j]
            start = 2 * first + phase - left
            np.abs(z[first:first + (head - start + 1) // 2], out=d[start:head:2])
    return d, scale * float(np.sum(np.abs(h) ** 2))


#: Marks for the block engine: this detector takes the raw span, not the band-passed one,
#: and its unscaled magnitude is `matched_magnitude`.
matched_detection.raw_span = True  # type: ignore[attr-defined]
matched_detection.magnitude = matched_magnitude  # type: ignore[attr-defined]


def _continued(x: np.ndarray, left: int, right: int, m: int, n_sections: int,
               work: Workspace | None = None, extremes: tuple[float, float] | None = None,
               ) -> tuple[np.ndarray, float]:
    """`x` scaled into the FFT buffer of length `m`: `left` and `right` samples of
    ``sosfiltfilt``'s continuation on either side (none where 0), zeros after.

    The buffer holds ``(x - c) * scale``, c the mid-range of `x` and `scale` a power of two
    that brings its peak near 1: single precision then neither overflows nor loses digits
    at any mic scale (the band-pass has no gain at DC, so c changes nothing), and the
    scaling is exact. A non-finite `x` is kept as it is, in float64. `extremes`: ``(x.max(),
    x.min())`` where known.
    """
    hi, lo = (float(x.max()), float(x.min())) if extremes is None else extremes
    peak = (hi - lo) / 2
    if not math.isfinite(peak):
        buf = np.zeros(m)  # NaN or inf propagate as through the time-domain filter
        buf[left:left + x.size] = x
        return buf, 1.0
    c = lo + peak
    scale = 2.0 ** -math.frexp(peak)[1] if peak > 0 else 1.0
    buf = (np.empty(m, dtype=np.float32) if work is None
           else work.array("matched_span", m, np.float32))
    core = buf[left:left + x.size]
    np.subtract(x, c, out=core, casting="same_kind")
    core *= np.float32(scale)
    n = x.size
    buf[left + n + right:] = 0.0
    padlen = min(3 * (2 * n_sections + 1), n - 1)  # sosfiltfilt's default
    if left:
        p = min(padlen, left)
        buf[left - p:left] = 2 * core[0] - core[p:0:-1]
        buf[:left - p] = buf[left - p]
    if right:
        p = min(padlen, right)
        buf[left + n:left + n + p] = 2 * core[-1] - core[-2:-p - 2:-1]
        buf[left + n + p:left + n + right] = buf[left + n + p - 1]
    return buf, scale


def _analytic_part(buf: np.ndarray, start: int, stop: int, kernel: np.ndarray
                   ) -> np.ndarray:
    """``y_a[start:stop]``: the analytic band-pass of the (circular) buffer, summed directly
    with the kernel ``g[-W..W]`` (complex128)."""
    w = kernel.size // 2
    seg = np.take(buf, np.arange(start - w, stop + w), mode="wrap").astype(np.float64)
    return (signal.convolve(seg, kernel.real, mode="valid")
            + 1j * signal.convolve(seg, kernel.imag, mode="valid"))


def _band_gain(sos_key: bytes, m: int) -> np.ndarray:
    """``2 |H(f)|^2`` at the rfft bins 0 .. ceil(m / 2) - 1 of length `m`, DC zeroed: the
    gain of the zero-phase band-pass with the analytic signal's doubling.

    Per section ``|b0 + b1 z^-1 + b2 z^-2|^2 = (b0 + b1 + b2)^2 - 4 (b0 b1 + b1 b2 + 4 b0 b2)
    s + 16 b0 b2 s^2`` with ``s = sin^2(w / 2)`` (and so the poles'): real arithmetic, ~20x
    cheaper than `scipy.signal.sosfreqz` (23 ms for a block's 86 400 bins at 20 kHz), and
    in `s` the zeros at DC keep their relative precision (in ``cos w`` they cancel to
    ~4e-7 at 100 Hz of 100 kHz). The bins are in cycles per sample: no sampling rate.
    """
    sos = np.frombuffer(sos_key).reshape(-1, 6)
    top = (m + 1) // 2
    s = np.sin(np.arange(top) * (np.pi / m))
    s *= s
    num, den = np.ones(top), np.ones(top)
    for b0, b1, b2, a0, a1, a2 in sos:
        for out, (c0, c1, c2) in ((num, (b0, b1, b2)), (den, (a0, a1, a2))):
            # (c0 + c1 + c2)^2 - 4 (c0 c1 + c1 c2 + 4 c0 c2) s + 16 c0 c2 s^2, by Horner
            out *= (16 * c0 * c2 * s - 4 * (c0 * c1 + c1 * c2 + 4 * c0 * c2)) * s \
                + (c0 + c1 + c2) ** 2
    gain = np.divide(num, den, out=num)
    gain *= 2.0
    gain[0] = 0.0
    return gain


@lru_cache(maxsize=8)
def _correlation_spectra(sos_key: bytes, h_bytes: bytes, m: int, dtype: str
                         ) -> tuple[np.ndarray, np.ndarray]:
    """The correlation spectrum over bins 0 .. m/2 - 1 for the even (r = 0) and for the odd
    (r = 1) samples, halved: as Z is zero from m / 2 on,
    ``z[2 j + r] = (1 / m) sum_k (Z_k e^(2 pi i k r / m)) e^(2 pi i k j / (m / 2))``, an
    inverse FFT of length m / 2 each (cached)."""
    even = _correlation_spectrum(sos_key, h_bytes, m)
    odd = even * _unit(np.arange(even.size) * (2 * np.pi / m))
    out = (even.astype(dtype) * 0.5, odd.astype(dtype) * 0.5)
    for a in out:
        a.setflags(write=False)
    return out


def _correlation_spectrum(sos_key: bytes, h_bytes: bytes, m: int) -> np.ndarray:
    """``2 |H|^2 conj(T)`` over the non-negative frequencies below Nyquist (complex128;
    `_correlation_spectra` caches what is made of it).

    The template is geometric, ``h[j] = q^j`` (``q = h[1]``), so its spectrum is the sum
    ``T = (1 - (q z)^L) / (1 - q z)``, ``z = exp(-i w)``: no FFT of length `m`.
    """
    gain = _band_gain(sos_key, m)
    h = np.frombuffer(h_bytes, dtype=complex)
    w = np.arange(gain.size) * (2 * np.pi / m)
    qz = _unit(-w) * h[1]
    template = (1 - h[-1] * qz * _unit(-w * (h.size - 1))) / (1 - qz)
    return np.multiply(gain, np.conj(template, out=template), out=template)


def _unit(angle: np.ndarray) -> np.ndarray:
    """``exp(i angle)`` from a cosine and a sine (numpy's complex exp is ~3x slower)."""
    out = np.empty(angle.size, dtype=complex)
    np.cos(angle, out=out.real)
    np.sin(angle, out=out.imag)
    return out


@lru_cache(maxsize=8)
def _analytic_kernel(sos_key: bytes, pad: int) -> np.ndarray:
    """The analytic zero-phase band-pass's impulse response ``g[-W..W]`` (complex), cut
    where it stays below `KERNEL_LEVEL` of its peak (W < `pad`, the context that holds
    the band-pass's ring-down both ways)."""
    m = fft.next_fast_len(8 * pad)
    spectrum = np.zeros(m, dtype=complex)
    gain = _band_gain(sos_key, m)
    spectrum[:gain.size] = gain
    g = np.fft.fftshift(fft.ifft(spectrum))
    above = np.flatnonzero(np.abs(g) > KERNEL_LEVEL * np.abs(g).max())
    centre = m // 2
    w = max(centre - above[0], above[-1] - centre)
    out = g[centre - w:centre + w + 1]
    out.setflags(write=False)
    return out
