"""The ``envelope`` detector: Hilbert envelope of the band-passed microphone signal."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy import fft

if TYPE_CHECKING:
    from vag.pipeline.detectors._engine import DetectorPlan


def envelope_detection(y: np.ndarray, sampling_rate: float, *, plan: DetectorPlan,
                       needed: int | None = None) -> np.ndarray:
    """Instantaneous amplitude ``|y + i H(y)|`` of the band-passed signal.

    A slip's damped oscillation ``A exp(-xi w t) sin(w_d t)`` has the smooth envelope
    ``A exp(-xi w t)``: one maximum per slip, at its onset, with no ripple at the
    oscillation frequency (which a squared or rectified signal would have).

    Parameters
    ----------
    y : np.ndarray [shape=(n,)]
        Band-passed microphone signal of one block (mic units).
    sampling_rate : float
        Hz (unused: the Hilbert transform needs no time scale).
    plan : DetectorPlan
        The detector's derived settings (unused here).
    needed : int, optional
        How much of the envelope the caller reads (unused: one FFT gives all of it).

    Returns
    -------
    np.ndarray [shape=(n,), float64]
        Envelope, mic units, >= 0.
    """
    del sampling_rate, plan, needed
    n = y.size
    if n == 0:
        return np.empty(0, dtype=np.float64)
    # sqrt(y^2 + H(y)^2) with the square of H in float32 as H itself, the sum and the
    # root in float64, computed in one buffer. Beyond float32's range (|y| above ~1e19, an
    # absurd mic scale but a valid one) the overflow flag sends it to float64 throughout.
    try:
        with np.errstate(over="raise", invalid="raise"):
            h = hilbert_transform(y)
            out = np.multiply(y, y)
            np.add(out, np.square(h, out=h), out=out)
            return np.sqrt(out, out=out)
    except FloatingPointError:
        return np.hypot(y, hilbert_transform(y, dtype=np.float64))


def hilbert_transform(y: np.ndarray, *, dtype: type = np.float32) -> np.ndarray:
    """The Hilbert transform of `y` (float32 by default), by real FFTs of a fast length.

    Single precision halves the cost of the dominant step; its 1e-7 relative rounding is
    far below any noise a detection threshold compares with. The zero padding to the fast
    length lies beyond the block's context margin.
    """
    n = y.size
    m = fft.next_fast_len(n, real=True)
    padded = np.empty(m, dtype=dtype)
    padded[:n] = y
    padded[n:] = 0.0
    spectrum = fft.rfft(padded, overwrite_x=True)
    spectrum *= -1j  # H: multiply positive frequencies by -i ...
    spectrum[0] = 0.0  # ... and drop DC and (for even m) the Nyquist bin
    if m % 2 == 0:
        spectrum[-1] = 0.0
    return fft.irfft(spectrum, m, overwrite_x=True)[:n]
