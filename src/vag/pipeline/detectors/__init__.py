"""Slip-transient detectors: the detection functions behind `vag.pipeline.detect`.

Each method turns the band-passed microphone signal of one block (or, for a method that
does the band-pass itself, `Detector.raw_span`, the raw padded span) into a non-negative
detection function in the signal's own units (an instantaneous amplitude), on which the
shared engine (`vag.pipeline.detectors._engine`) picks slip events. The registry maps a
method name to a `Detector`; `vag.pipeline.detect.DETECTORS` is this dict.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from vag.pipeline.detectors.envelope import envelope_detection
from vag.pipeline.detectors.matched import matched_detection, slip_template


class Detector(NamedTuple):
    """One detection method.

    Attributes
    ----------
    function : callable
        ``function(y, sampling_rate, *, plan, needed=None) -> d``, `d` the same shape as
        `y`, >= 0, in the units of `y`; with `needed`, only ``d[:needed]`` must be
        computed (the rest may be NaN: the engine never reads it).
    onset_fraction : float or None
        The event time is where `d` last rises through this fraction of the peak before
        the peak (the transient's onset); None: the peak itself marks the onset.
    """

    function: Callable[..., np.ndarray]
    onset_fraction: float | None

    @property
    def raw_span(self) -> bool:
        """Whether `function` takes the raw padded span and band-passes it itself (its
        attribute ``raw_span``): it is then called as ``function(x_ext, sampling_rate, *,
        plan, needed, at_start, at_end, work, extremes)``, the flags saying whether the
        span begins (ends) at the recording's first (last) sample, `work` the engine's
        buffers and `extremes` the span's largest and smallest sample. The engine reads it
        from the function, so a caller that passes the function alone gets the same."""
        return bool(getattr(self.function, "raw_span", False))


#: method name -> `Detector`.
DETECTORS: dict[str, Detector] = {
    # The envelope of a band-passed step-and-ring rises within ~1 / bandwidth and peaks a
    # little after the onset; its half-rise point marks the onset.
    "envelope": Detector(envelope_detection, onset_fraction=0.5),
    # The matched filter's output is a two-sided exponential centred on the onset.
    "matched": Detector(matched_detection, onset_fraction=None),
}

__all__ = ["DETECTORS", "Detector", "envelope_detection", "matched_detection", "slip_template"]
