"""Features stage: the per-motion parameters of statistical vibroarthrography.

So that labs doing statistical VAG can use vag too, each motion's microphone window gets
the parameters of Bączkowicz & Majorczyk (2014), with x the mic signal of the motion minus
its mean, in mic units (u):

- ``vms`` (u^2): variation of mean squares, the standard deviation of the mean-squared
  values MS_i = mean(x^2) over consecutive windows of ``vms_window_s``;
- ``r4`` (u): mean of the four largest values of x minus mean of the four smallest;
- ``power_50_250_hz`` and ``power_250_450_hz`` (u^2): the Welch power spectral density
  (Hann segments of ``welch_segment_s``, 50 % overlap, one-sided) integrated over the band
  (``low_band_hz``, ``high_band_hz``; each column is named after its band, so other bands
  give other names, e.g. ``power_20_100_hz``);
- ``rms`` (u): sqrt(mean(x^2));
- ``spectral_centroid_hz``: sum f P(f) / sum P(f) over the Welch spectrum above 0 Hz.

All are accumulated over pieces of the window (`MotionFeatures`), so a long motion is never
read whole; the result does not depend on how the window was cut.

Reference: D. Bączkowicz, E. Majorczyk, "Joint motion quality in vibroacoustic signal
analysis for patients with patellofemoral joint disorders", BMC Musculoskeletal Disorders
15:426 (2014).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import fft as sp_fft
from scipy import signal

from vag import config as _config
from vag._checks import check_rate
from vag.pipeline._stage import StageInfo, StageResult
from vag.pipeline.detectors._engine import Workspace

if TYPE_CHECKING:
    import pandas as pd

    from vag.config import FeaturesSection
    from vag.io import Stream

#: The feature set (the pipeline's ``features.method``); the only one: no registry.
METHOD = "baczkowicz"


def feature_names(section: FeaturesSection) -> tuple[str, ...]:
    """The feature names, in the order of the motions.csv columns (bands of `section`)."""
    return ("vms", "r4", band_power_name(section.low_band_hz),
            band_power_name(section.high_band_hz), "rms", "spectral_centroid_hz")


def band_below_nyquist(band: tuple[float, float], sampling_rate: float) -> bool:
    """Whether a band's power can be measured at `sampling_rate` (NaN otherwise)."""
    return band[1] <= sampling_rate / 2


def band_power_name(band: tuple[float, float]) -> str:
    """``power_50_250_hz`` for the band 50-250 Hz."""
    return f"power_{band[0]:g}_{band[1]:g}_hz"


def __getattr__(name: str) -> Any:
    if name == "FEATURE_NAMES":  # with the shipped bands; read on first use, not at import
        return feature_names(_config.section("features"))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Welch segments transformed per FFT call (bounds the temporary memory).
_SEGMENTS_AT_ONCE = 256


def _extreme(x: np.ndarray, k: int) -> np.ndarray:
    """The `k` largest values of `x` (all of them when fewer)."""
    return x if x.size <= k else np.partition(x, x.size - k)[-k:]


def _candidates(blocks: np.ndarray, tail: np.ndarray, score: np.ndarray | None) -> np.ndarray:
    """Samples of the four blocks of highest `score`, and the tail."""
    if score is None:
        return tail
    rows = slice(None) if score.size <= 4 else np.argpartition(score, score.size - 4)[-4:]
    return np.concatenate((blocks[rows].reshape(-1), tail))


class MotionFeatures:
    """Accumulate the features of one signal window fed in consecutive pieces.

    Parameters
    ----------
    sampling_rate : float
        Rate of the signal, Hz.
    n_samples : int
        Total length of the window that will be pushed (fixes the Welch segment for
        windows shorter than one segment).
    settings : FeaturesSection
        Windows and bands (``[features]``).
    work : Workspace, optional
        Buffers for the tapered segments, shared by the windows of one stream (fresh
        memory for every group of segments costs page faults; results are the same).
    """

    def __init__(self, sampling_rate: float, n_samples: int, settings: FeaturesSection, *,
                 work: Workspace | None = None) -> None:
        self.fs = check_rate(sampling_rate)
        self._work = work or Workspace()
        self.s = settings
        self.n_total = int(n_samples)
        self.win = max(1, round(settings.vms_window_s * self.fs))
        self.nperseg = max(1, min(round(settings.welch_segment_s * self.fs), self.n_total))
        self.hop = max(1, self.nperseg // 2)
        self._taper = signal.get_window("hann", self.nperseg) if self.nperseg > 2 else \
            np.ones(self.nperseg)
        self._taper_fft = sp_fft.rfft(self._taper)
        mag = np.abs(self._taper_fft)
        self._taper_bins = np.flatnonzero(mag > 1e-12 * mag.max())
        self._n = 0
        self._sum = 0.0
        self._sumsq = 0.0
        self._win_sum: list[np.ndarray] = []  # per VMS window: sum x, sum x^2
        self._win_sumsq: list[np.ndarray] = []
        self._win_tail = np.zeros(0)
        self._top = np.zeros(0)
        self._bottom = np.zeros(0)
        self._psd = np.zeros(self.nperseg // 2 + 1)
        self._n_seg = 0
        self._seg_tail = np.zeros(0)

    def push(self, x: np.ndarray) -> None:
        """Add the next piece [shape=(m,)] of the window."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size == 0:
            return
        self._n += x.size
        self._sum += float(x.sum())
        # A pairwise sum, not np.dot: BLAS's threaded dot product rounds differently with
        # the number of threads (results changed with the machine) and its spinning worker
        # threads took the second core from the rest of the pipeline.
        self._sumsq += float(np.add.reduce(x * x))
        self._push_windows(x)
        self._push_segments(x)

    def _push_windows(self, x: np.ndarray) -> None:
        """Complete VMS windows and the R4 extremes (no copy of `x`: its windows are views)."""
        lead, none = self._win_tail.size, np.empty((0, self.win))
        if lead + x.size < self.win:  # no window completes
            head, body, tail = none, none, np.concatenate((self._win_tail, x))
        else:
            k = self.win - lead if lead else 0
            head = np.concatenate((self._win_tail, x[:k]))[None] if lead else none
            n_body = (x.size - k) // self.win
            body = x[k:k + n_body * self.win].reshape(n_body, self.win)
            tail = x[k + n_body * self.win:]
        for rows in (head, body):
            self._win_sum.append(rows.sum(axis=1))
            self._win_sumsq.append(np.einsum("ij,ij->i", rows, rows))
        # R4 needs only the four extremes seen so far; they lie in the (at most four)
        # windows with the largest maxima (smallest minima), the first window or the tail.
        both = np.concatenate((head.reshape(-1), tail))
        score = body.max(axis=1) if body.shape[0] else None
        self._top = np.sort(np.concatenate((self._top, _extreme(
            _candidates(body, both, score), 4))))[-4:]
        score = -body.min(axis=1) if body.shape[0] else None
        self._bottom = np.sort(np.concatenate((self._bottom, -_extreme(
            -_candidates(body, both, score), 4))))[:4]
        self._win_tail = tail.copy()  # a view would keep the whole piece alive

    def _push_segments(self, x: np.ndarray) -> None:
        """Complete Welch segments (each detrended by its own mean, as scipy's default).

        Segment j starts at ``j * hop`` in ``tail + x``; only the (at most two) segments
        that begin in the tail are copied, the others are views into `x`. Segments are
        transformed in groups of `_SEGMENTS_AT_ONCE` counted from the first one.
        """
        lead, n, hop = self._seg_tail.size, self.nperseg, self.hop
        total = lead + x.size
        n_seg = (total - n) // hop + 1 if total >= n else 0
        n_head = min(n_seg, -(-lead // hop))  # segments that begin in the tail
        head_view = np.empty((0, n))
        if n_head:
            head = np.concatenate((self._seg_tail, x[:(n_head - 1) * hop + n - lead]))
            head_view = np.lib.stride_tricks.sliding_window_view(head, n)[::hop][:n_head]
        first_body = n_head * hop - lead  # index in x of the first segment not in the head
        body_view = np.lib.stride_tricks.sliding_window_view(x, n)[first_body::hop] \
            if n_seg > n_head else np.empty((0, n))
        for first in range(0, n_seg, _SEGMENTS_AT_ONCE):
            last = min(n_seg, first + _SEGMENTS_AT_ONCE)
            if first >= n_head:
                segs = body_view[first - n_head:last - n_head]
            else:
                segs = np.concatenate((head_view[first:min(last, n_head)],
                                       body_view[:max(0, last - n_head)]))
            # FFT((seg - mean) taper) = FFT(seg taper) - mean FFT(taper), and the periodic
            # Hann window's FFT is zero beyond bin 1: the mean touches two bins only.
            tapered = self._work.array("tapered", segs.size).reshape(segs.shape)
            spec = sp_fft.rfft(np.multiply(segs, self._taper, out=tapered), axis=1,
                               overwrite_x=True)
            nz = self._taper_bins
            spec[:, nz] -= segs.mean(axis=1)[:, None] * self._taper_fft[nz]
            flat = spec.view(np.float64)  # (re, im) pairs, contiguous
            power = np.einsum("ij,ij->j", flat, flat)
            self._psd += power[0::2] + power[1::2]
        self._n_seg += n_seg
        rest = n_seg * hop - lead  # where the next push's first segment begins, in x
        self._seg_tail = (x[rest:].copy() if rest >= 0 else
                          np.concatenate((self._seg_tail[n_seg * hop:], x)))

    def result(self) -> dict[str, float]:
        """The features (NaN for an empty window)."""
        nan = dict.fromkeys(feature_names(self.s), float("nan"))
        if self._n == 0:
            return nan
        mean = self._sum / self._n
        var = max(self._sumsq / self._n - mean**2, 0.0)
        out = dict(nan, rms=float(np.sqrt(var)),
                   r4=float(self._top.mean() - self._bottom.mean()))
        sums = np.concatenate(self._win_sum)
        sumsq = np.concatenate(self._win_sumsq)
        counts = np.full(sums.size, float(self.win))
        if self._win_tail.size:  # the last, partial window counts with its own length
            sums = np.append(sums, self._win_tail.sum())
            sumsq = np.append(sumsq, np.add.reduce(self._win_tail**2))
            counts = np.append(counts, float(self._win_tail.size))
        ms = (sumsq - 2 * mean * sums) / counts + mean**2  # mean of (x - mean)^2 per window
        out["vms"] = float(ms.std())
        if self._n_seg:
            scale = 1.0 / (self.fs * np.sum(self._taper**2))
            psd = self._psd / self._n_seg * scale
            if psd.size > 2:
                psd[1:-1 if self.nperseg % 2 == 0 else None] *= 2  # one-sided
            # A constant window leaves only rounding residue of the mean's removal.
            if psd.sum() * self.fs / self.nperseg <= 1e-20 * (mean**2 + var):
                psd[:] = 0.0
            freqs = np.fft.rfftfreq(self.nperseg, 1.0 / self.fs)
            df = self.fs / self.nperseg
            for lo, hi in (self.s.low_band_hz, self.s.high_band_hz):
                name = band_power_name((lo, hi))
                band = (freqs >= lo) & (freqs < hi)
                out[name] = (float(psd[band].sum() * df)
                             if band_below_nyquist((lo, hi), self.fs) else float("nan"))
            pos = freqs > 0
            total = psd[pos].sum()
            out["spectral_centroid_hz"] = (float((freqs[pos] * psd[pos]).sum() / total)
                                           if total > 0 else float("nan"))
        return out


class MotionsFeatures:
    """The features of every motion's window of one stream, fed the stream in order.

    Parameters
    ----------
    motions : Motions
        Their windows are the stream's samples from ``start_s`` to ``end_s``.
    mic : vag.io.Stream
        The stream (its rate, length and starting time).
    settings : FeaturesSection
    """

    def __init__(self, motions: Any, mic: Stream, settings: FeaturesSection) -> None:
        self.settings = settings
        i0 = np.clip(np.round((motions.start_s - mic.starting_time) * mic.rate), 0,
                     mic.n_samples)
        i1 = np.clip(np.round((motions.end_s - mic.starting_time) * mic.rate) + 1, 0,
                     mic.n_samples)
        self.i0 = i0.astype(np.int64)
        self.i1 = np.maximum(i1.astype(np.int64), self.i0)
        work = Workspace()
        self.accs = [MotionFeatures(mic.rate, int(b - a), settings, work=work)
                     for a, b in zip(self.i0, self.i1, strict=True)]

    def push(self, start: int, x: np.ndarray) -> None:
        """Samples ``start .. start + len(x)`` of the stream."""
        stop = start + x.size
        for k in np.flatnonzero((self.i0 < stop) & (self.i1 > start)):
            self.accs[k].push(x[max(self.i0[k], start) - start:min(self.i1[k], stop) - start])

    def columns(self) -> dict[str, np.ndarray]:
        """Per name of `feature_names`, the feature of each motion [shape=(n_motions,)]."""
        rows = [a.result() for a in self.accs]
        return {name: np.array([row[name] for row in rows], dtype=float)
                for name in feature_names(self.settings)}

    def result(self) -> pd.DataFrame:
        """One row per motion, one column per name of `feature_names`."""
        import pandas as pd  # the pipeline itself uses `columns`: no pandas to import

        return pd.DataFrame([a.result() for a in self.accs],
                            columns=list(feature_names(self.settings)))


@dataclass(frozen=True)
class FeaturesInputs:
    """What the features stage reads: the motions and the microphone stream."""

    motions: Any
    mic: Stream


def run(inputs: FeaturesInputs, section: FeaturesSection) -> StageResult[MotionsFeatures]:
    """The features stage: an accumulator of every motion's features, to be fed the mic.

    The microphone is read once for several stages (`process_session` feeds the same
    pieces to the detector, the trace envelope, the integrity checks and this), so the
    result is the streaming `MotionsFeatures`; its ``result()`` is the table. A band
    above the mic's Nyquist frequency is a warning (its column is NaN).
    """
    rate = inputs.mic.rate
    warnings = [f"features: the band {lo:g}-{hi:g} Hz reaches above the mic's Nyquist "
                f"frequency ({rate / 2:g} Hz); its power column is empty (NaN)"
                for lo, hi in (section.low_band_hz, section.high_band_hz)
                if not band_below_nyquist((lo, hi), rate)]
    return StageResult(MotionsFeatures(inputs.motions, inputs.mic, section),
                       StageInfo.of(METHOD, section, warnings=warnings))
