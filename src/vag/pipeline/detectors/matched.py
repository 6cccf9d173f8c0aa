"""The ``matched`` detector: correlation with the model's slip transient.

At break-away the mass's acceleration jumps and rings down as ``exp(-xi w_n t)
cos(w_d t)``, with ``w_n = sqrt(k / m)`` and ``w_d = w_n sqrt(1 - xi^2)`` (the paper's
oscillator; 219 Hz and xi = 0.27 by default). Correlating the band-passed signal with
the complex template ``h(t) = exp(-xi w_n t) exp(i w_d t)`` is the matched filter for that
waveform at an unknown phase: in white noise it maximises the signal-to-noise ratio, and
its magnitude peaks at the transient's onset, with no ripple.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from scipy import fft, signal

if TYPE_CHECKING:
    from vag.pipeline.detectors._engine import DetectorPlan

#: Template length in decay time constants 1 / (xi w_n): exp(-5) of the start remains.
TEMPLATE_TIME_CONSTANTS = 2.0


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


def matched_detection(y: np.ndarray, sampling_rate: float, *, plan: DetectorPlan,
                      needed: int | None = None) -> np.ndarray:
    """Magnitude of the correlation of `y` with the slip template, in amplitude units.

    Scaled so that a transient ``A exp(-xi w_n t) cos(w_d t + phi)`` that matches the
    template gives ``A`` at its onset: ``d[n] = |sum_m y_a[n + m] conj(h[m])| / sum |h|^2``,
    with ``y_a`` the analytic signal of `y`.

    Parameters
    ----------
    y : np.ndarray [shape=(n,)]
        Band-passed microphone signal of one block (mic units).
    sampling_rate : float
        Hz.
    plan : DetectorPlan
        Supplies ``template_frequency_hz`` and ``template_damping_ratio``.
    needed : int, optional
        Only ``d[:needed]`` is used (the block engine reads no further than its block's
        end plus the peak window); where that ends before the last L - 1 samples, which
        see the zeros beyond `y` and take an inverse FFT and a convolution of their own,
        those are not computed and left NaN. None: all of `d`.

    Returns
    -------
    np.ndarray [shape=(n,)]
        Detection function, mic units, >= 0 (NaN beyond `needed` where not computed).
    """
    n = y.size
    if n == 0:
        return np.empty(0)
    h = slip_template(sampling_rate, frequency_hz=plan.template_frequency_hz,
                      damping_ratio=plan.template_damping_ratio)
    energy = float(np.sum(np.abs(h) ** 2))
    # Correlate the analytic signal y_a (not y itself), so the product has no component at
    # twice the ring frequency: the output is ripple-free with a single peak per slip.
    # y_a is `scipy.signal.hilbert(y, N=m)[:n]`, zero beyond n; output sample k looks
    # forward from k (the peak sits at the onset, not at its end):
    # z[k] = sum_j y_a[k + j] conj(h[j]).
    try:  # single precision, as the envelope's Hilbert transform (`envelope.py`)
        with np.errstate(over="raise", invalid="raise"):
            return _correlate(y, h, energy, needed, np.float32)
    except FloatingPointError:  # beyond float32's range (an absurd mic scale): float64
        return _correlate(y, h, energy, needed, np.float64)


def _correlate(y: np.ndarray, h: np.ndarray, energy: float, needed: int | None,
               dtype: type) -> np.ndarray:
    """`matched_detection`'s d, its FFTs in `dtype` (float32 or float64)."""
    n = y.size
    m = fft.next_fast_len(n, real=True)
    padded = np.empty(m, dtype=dtype)  # zero-padded here: no copy inside `rfft`
    padded[:n] = y
    padded[n:] = 0.0
    half = fft.rfft(padded, overwrite_x=True)
    d = np.empty(n)
    head = max(0, n - h.size + 1)  # z[:head] needs y_a[:n] only: one product of spectra
    if head:
        # y_a's spectrum (the positive frequencies doubled, the negative ones zero) times
        # the template's conjugate spectrum, in one product: doubling is exact, so
        # half x (2 conj H) is bit for bit (2 half) x conj H; the zero half is not multiplied.
        top = (m + 1) // 2
        spectrum = np.empty(m, dtype=half.dtype)
        spectrum[top:] = 0.0  # the negative frequencies (and the Nyquist bin, set below)
        once, twice = _conj_spectra(h, m, half.dtype)
        spectrum[0] = half[0] * once[0]
        np.multiply(half[1:top], twice[1:top], out=spectrum[1:top])
        if m % 2 == 0:
            spectrum[m // 2] = half[m // 2] * once[m // 2]
        z = fft.ifft(spectrum, overwrite_x=True)[:head]
        if not np.isfinite(z).all():  # pocketfft overflows without raising
            raise FloatingPointError("overflow in the FFT")
        np.abs(z, out=d[:head])
    if head < n and needed is not None and needed <= head:
        d[head:] = np.nan  # not read by the caller
    elif head < n:  # the last L - 1 outputs see the zeros beyond n: from y_a's own tail
        rotated = -1j * half.astype(complex)  # the Hilbert transform: positive frequencies
        rotated[0] = 0.0  # times -i, DC and (for even m) the Nyquist bin dropped
        if m % 2 == 0:
            rotated[-1] = 0.0
        tail = y[head:] + 1j * fft.irfft(rotated, m)[head:n]
        d[head:] = np.abs(signal.oaconvolve(tail, np.conj(h[::-1]), mode="full")[
            h.size - 1:h.size - 1 + n - head])
    d /= energy
    return d


def _conj_spectra(h: np.ndarray, m: int, dtype: np.dtype) -> tuple[np.ndarray, np.ndarray]:
    """conj(FFT) of the template zero-padded to `m`, and twice it, in the complex `dtype`
    (cached: blocks repeat their size)."""
    return _conj_spectra_cached(h.tobytes(), m, np.dtype(dtype).str)


@lru_cache(maxsize=8)
def _conj_spectra_cached(h_bytes: bytes, m: int, dtype: str) -> tuple[np.ndarray, np.ndarray]:
    once = np.conj(fft.fft(np.frombuffer(h_bytes, dtype=complex), m)).astype(dtype)
    twice = 2 * once
    once.setflags(write=False)
    twice.setflags(write=False)
    return once, twice
