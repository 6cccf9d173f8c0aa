"""Stage 4, detect: each stick-slip slip transient located in time, and bursts of them.

At every break-away the patella's acceleration jumps by N (mu_s - mu_d) / m and rings
down at the contact's natural frequency (219 Hz, xi = 0.27 by default); the microphone
sees that transient. Stick-slip repeats it every few ms to tens of ms, quasi-periodically,
for as long as the sliding velocity stays below the critical one; an isolated impact
click is a single transient, mains hum and background noise are stationary.

So the detector (docs/detection.md):

1. band-passes the microphone (zero-phase Butterworth, `band_low_hz`-`band_high_hz`,
   clamped below the Nyquist limit, with a warning, for low sampling rates);
2. computes a detection function with the chosen method (`DETECTORS`): ``envelope``
   (Hilbert envelope) or ``matched`` (correlation with the model's slip transient);
3. picks its local maxima (the largest within +- `min_separation_ms`) that exceed the
   noise baseline by `threshold_sigma` robust standard deviations (low quantiles, over
   `noise_window_s` and over the whole recording, of per-frame medians and MADs), so no
   absolute level and no rig gain enters;
4. groups the events into bursts: runs of at least `min_burst_events` events whose gaps
   are at most `max_event_gap_ms` and regular (`max_burst_irregularity`), or whose gaps
   are whole multiples of a local period (`vag.pipeline.detectors.periodic`): the slips
   such a gap misses are looked for as weaker peaks (`gate_sigma`) at their expected
   times, or inferred there (`SlipEvents.inferred`; they count as cycles). Events outside
   bursts are isolated (clicks, not stick-slip).

`detect_stream` reads a stream in chunks and gives exactly (bit for bit) the events of
`detect_slips` on the whole stream: see `vag.pipeline.detectors._engine`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from vag import config as _config
from vag._checks import check_rate, check_signal
from vag._json import jsonable
from vag.config import DetectSection
from vag.errors import ParameterError, check_option
from vag.pipeline._stage import StageInfo, StageResult
from vag.pipeline.detectors import DETECTORS, slip_template
from vag.pipeline.detectors import _engine as engine
from vag.pipeline.detectors._exclude import drop_tracked_in_spans, exclude_spans
from vag.pipeline.detectors.bursts import Bursts
from vag.pipeline.detectors.periodic import PeriodRules, TrackedEvents, track_bursts

if TYPE_CHECKING:
    from vag.io import Stream

#: Keys of [detect] that only say how a stream is read.
READ_KEYS = ("chunk_s", "overlap_s")
#: Keys of config section [detect] that `detect_slips` takes as ``**params``: all of the
#: section's (`vag.config.DetectSection`, where each is declared and bounded once) but
#: the method and `READ_KEYS`.
PARAM_KEYS = tuple(k for k in DetectSection.model_fields if k not in ("method", *READ_KEYS))

__all__ = ["DETECTORS", "PARAM_KEYS", "Bursts", "DetectInputs", "SlipEvents", "detect_slips",
           "detect_stream", "detection_params", "methods_text", "run"]


@dataclass(frozen=True, eq=False)
class SlipEvents:
    """Slip events of one microphone stream and the bursts they form.

    Attributes
    ----------
    times_s : np.ndarray [shape=(n,)]
        Onset of each slip transient, s on the session clock.
    amplitudes : np.ndarray [shape=(n,)]
        Peak of the detection function (the band-passed transient's amplitude), mic units.
    burst_ids : np.ndarray [shape=(n,), int]
        0-based burst of each event; -1 for an isolated event (not stick-slip).
    bursts : Bursts
        ``start_s``, ``end_s`` (times of the first and last event), ``n_events``.
    sample_indices : np.ndarray [shape=(n,), int64]
        Onset sample of each event in the stream.
    noise_levels : np.ndarray [shape=(n,)]
        Robust noise scale at each event, mic units (amplitude / noise = SNR).
    inferred : np.ndarray [shape=(n,), bool]
        True for a slip a burst's period puts where nothing was detected (its expected
        time; amplitude NaN); such a slip is a cycle like a detected one.
    sampling_rate : float
        Hz of the microphone.
    method : str
    params : dict
        The effective parameters (band after clamping), for the summary's ``methods``.
    warnings : tuple of str
    """

    times_s: np.ndarray
    amplitudes: np.ndarray
    burst_ids: np.ndarray
    bursts: Bursts
    sample_indices: np.ndarray
    noise_levels: np.ndarray
    sampling_rate: float
    method: str
    params: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    inferred: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.inferred is None:
            object.__setattr__(self, "inferred", np.zeros(self.times_s.size, dtype=bool))

    @property
    def n_events(self) -> int:
        """Number of slip events (isolated ones included)."""
        return int(self.times_s.size)

    @property
    def n_bursts(self) -> int:
        """Number of stick-slip bursts."""
        return self.bursts.n_bursts

    @property
    def in_burst(self) -> np.ndarray:
        """Boolean mask [shape=(n,)] of the events that belong to a burst."""
        return self.burst_ids >= 0

    def __repr__(self) -> str:
        return (f"SlipEvents(method={self.method!r}, n_events={self.n_events}, "
                f"n_bursts={self.n_bursts}, sampling_rate={self.sampling_rate:g})")


def detection_params(section: Any) -> dict[str, Any]:
    """The ``**params`` of `detect_slips` from a config section [detect] (or a dict)."""
    data = section.model_dump() if hasattr(section, "model_dump") else dict(section)
    return {k: data[k] for k in PARAM_KEYS if k in data}


def _resolve(method: str | None, params: dict[str, Any]) -> DetectSection:
    """The [detect] section of the shipped config with `method` and `params` (validated by
    the section's own rules: the ranges are declared once, in `vag.config`)."""
    if method is None:
        method = _config.section("detect").method
    check_option("detection method", method, DETECTORS)
    unknown = sorted(set(params) - set(PARAM_KEYS))
    if unknown:
        raise ParameterError(f"unknown detection parameter {unknown[0]!r}; known: "
                             f"{', '.join(PARAM_KEYS)}")
    # the same values again (every block of a batch, every call of a benchmark) give the
    # same frozen section: validating the whole config for it costs ~1 ms a call
    key = tuple(sorted((k, type(v), v) for k, v in params.items()))  # (1, 1.0, True apart)
    try:
        return _validated_section(method, key)
    except TypeError:  # an unhashable value: validated (and worded) as it comes
        return _config.section("detect", method=method, **params)


@lru_cache(maxsize=32)
def _validated_section(method: str, items: tuple[tuple[str, type, Any], ...]) -> DetectSection:
    return _config.section("detect", method=method, **{k: v for k, _, v in items})


def _plan(sampling_rate: float, p: DetectSection) -> engine.DetectorPlan:
    sampling_rate = check_rate(sampling_rate)
    template_s = 0.0
    if p.method == "matched":
        template_s = slip_template(float(sampling_rate), frequency_hz=p.template_frequency_hz,
                                   damping_ratio=p.template_damping_ratio).size / sampling_rate
    try:
        return engine.make_plan(float(sampling_rate), p, template_s=template_s)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None


def _run(read: Callable[[int, int], np.ndarray], n_samples: int, plan: engine.DetectorPlan,
         p: DetectSection, starting_time_s: float,
         exclude_s: Sequence[tuple[float, float]] = ()) -> SlipEvents:
    detector = DETECTORS[plan.method]
    work = engine.Workspace()
    outputs: Iterator[engine.BlockOutput] = (
        engine.process_block(read(a, b), a, s, e, n_samples, plan, detector.function,
                             detector.onset_fraction, work)
        for a, s, e, b in engine.block_spans(n_samples, plan))
    cand = engine.collect(outputs)
    if exclude_s:  # BAD annotations: no events there, and left out of the noise floor
        cand = exclude_spans(cand, exclude_s, plan, starting_time_s=starting_time_s)
    levels: tuple[np.ndarray, np.ndarray] | None = None
    running: tuple[np.ndarray, np.ndarray] | None = None
    if cand.peaks.size:  # the levels once for events and scores; the running ones for both
        running = engine.running_levels(cand, plan)  # passes (they do not depend on `busy`)
        levels = engine.noise_levels(cand, plan, running=running)
    rate = plan.sampling_rate
    cand_times = starting_time_s + cand.onsets / rate
    span = (starting_time_s + plan.edge / rate, starting_time_s + (n_samples - plan.edge) / rate)
    sigma, tracked = _tracked(cand, plan, p, levels, cand_times, span)
    if levels is not None:
        # weak stick-slip that no event marks (slips in a friction patch) is no noise: where
        # trains cover frames taken as quiet, the levels again with the trains' frames busy,
        # and the trains again where the levels change
        busy = engine.train_frames(tracked.times_s - starting_time_s, tracked.burst_ids,
                                   cand, plan)
        if (busy & engine.quiet_frames(cand, plan, levels)).any():
            again = engine.noise_levels(cand, plan, busy=busy, running=running)
            if _levels_moved(again, levels):
                levels = again
                sigma, tracked = _tracked(cand, plan, p, levels, cand_times, span)
    if exclude_s:  # no slip inferred inside a BAD span either (a period bridging it)
        tracked = drop_tracked_in_spans(tracked, exclude_s)
    c = tracked.candidate
    found = c >= 0
    cc = np.where(found, c, 0)
    times = tracked.times_s
    onsets = np.where(found, cand.onsets[cc] if cand.onsets.size else 0,
                      np.rint((times - starting_time_s) * rate)).astype(np.int64)
    if sigma.size:  # an inferred slip takes the noise level of the nearest candidate
        near = np.clip(np.searchsorted(cand.onsets, onsets), 0, cand.onsets.size - 1)
        noise = sigma[np.where(found, cc, near)]
    else:
        noise = np.empty(0)
    amplitudes = np.where(found, cand.values[cc] if cand.values.size else 0.0, np.nan)
    params = {**detection_params(p), "band_high_hz": plan.band_hz[1],
              "band_requested_high_hz": p.band_high_hz, "context_s": plan.context_s}
    return SlipEvents(times_s=times, amplitudes=amplitudes, burst_ids=tracked.burst_ids,
                      bursts=_bursts(tracked), sample_indices=onsets, noise_levels=noise,
                      sampling_rate=rate, method=plan.method, params=params,
                      warnings=plan.warnings, inferred=~found)


#: Relative change of a frame's noise baseline or sd (`_levels_moved`) below which the
#: trains are not tracked again with the levels re-taken around them.
LEVEL_CHANGE = 0.03


def _levels_moved(again: tuple[np.ndarray, np.ndarray],
                  levels: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether the levels re-taken with the trains' frames busy differ from the first by
    more than `LEVEL_CHANGE` in some frame (or are defined in other frames).

    Busy trains leave fewer quiet frames, so the recording's quantile of them moves a
    little everywhere (0.2-1.2 % on `bench_detect`'s signal, every frame): tracking the
    trains again for that cost the detector a third more time and moved nothing a lab
    would see. The cases the second pass is for move them 10 % to 2x (weak slips in a
    friction patch taken as noise; the lowest-gain level where few frames are quiet).
    """
    for a, b in zip(again, levels, strict=True):
        if not np.array_equal(np.isnan(a), np.isnan(b)):
            return True
        both = ~np.isnan(b)
        with np.errstate(divide="ignore", invalid="ignore"):
            change = np.abs(a[both] - b[both]) / np.abs(b[both])
        if change.size and not np.all(change <= LEVEL_CHANGE):  # inf/NaN (0 before) too
            return True
    return False


def _tracked(cand: engine.Candidates, plan: engine.DetectorPlan, p: DetectSection,
             levels: tuple[np.ndarray, np.ndarray] | None, cand_times: np.ndarray,
             span: tuple[float, float]) -> tuple[np.ndarray, TrackedEvents]:
    """Noise sd per candidate and the period-aware bursts at these noise levels."""
    keep, sigma = engine.finalize(cand, plan, levels=levels)
    tracked = track_bursts(cand_times, engine.candidate_scores(cand, plan, levels=levels), keep,
                           _period_rules(p), span_s=span)
    return sigma, tracked


def _period_rules(p: DetectSection) -> PeriodRules:
    return PeriodRules(
        gate=p.gate_sigma, edge_gate=p.edge_gate_sigma, max_gap_s=p.max_event_gap_ms * 1e-3,
        min_events=p.min_burst_events, max_irregularity=p.max_burst_irregularity,
        period_tolerance=p.period_tolerance, slot_tolerance_s=p.slot_tolerance_ms * 1e-3,
        max_missed=p.max_missed_slips, max_edge_missed=p.max_edge_missed_slips,
        min_periodic_fraction=p.min_periodic_fraction,
        min_found_fraction=p.min_found_fraction, min_period_s=p.min_separation_ms * 1e-3,
        periodicity_gate=p.periodicity_gate_sigma,
        periodicity_window_s=p.periodicity_window_s,
        periodicity_min_events=p.periodicity_min_events,
        periodicity_min_fraction=p.periodicity_min_fraction,
        decay_s=1.0 / (p.template_damping_ratio * 2 * math.pi * p.template_frequency_hz))


def _bursts(tracked: TrackedEvents) -> Bursts:
    """Per burst: first and last slip, slips, inferred slips, how it was counted."""
    ids = tracked.burst_ids
    n = len(tracked.counted_by)
    inb = ids >= 0
    t = tracked.times_s[inb]
    b = ids[inb]
    n_events = np.bincount(b, minlength=n).astype(np.int64)
    n_inferred = np.bincount(b, weights=(tracked.candidate[inb] < 0), minlength=n)
    start = np.full(n, np.nan)
    end = np.full(n, np.nan)
    if t.size:
        first = np.searchsorted(b, np.arange(n), side="left")  # b is sorted: bursts in order
        last = np.searchsorted(b, np.arange(n), side="right") - 1
        start, end = t[first], t[last]
    return Bursts(start_s=start, end_s=end, n_events=n_events,
                  n_inferred=n_inferred.astype(np.int64),
                  counted_by=tracked.counted_by)


def detect_slips(mic: np.ndarray, sampling_rate: float, *, method: str | None = None,
                 starting_time_s: float = 0.0,
                 exclude_s: Sequence[tuple[float, float]] = (), **params: Any) -> SlipEvents:
    """Slip events and stick-slip bursts in a microphone signal held in memory.

    Parameters
    ----------
    mic : np.ndarray [shape=(n,)]
        Microphone samples, any unit (only ratios to the noise level matter).
    sampling_rate : float
        Hz. 8-100 kHz is the specified range; lower rates work with the band's upper edge
        clamped to 0.45 x the rate (a warning in the result).
    method : str, optional
        A key of `DETECTORS`: ``"envelope"`` or ``"matched"``; default: the shipped
        ``[detect] method``.
    starting_time_s : float
        Session time of ``mic[0]``, s.
    exclude_s : sequence of (float, float)
        Spans ``(start, end)`` on the session clock, s, left out: no events from them, and
        not in the noise estimate (the BAD annotations; `detectors._exclude`).
    **params
        Keys of config section [detect] (`PARAM_KEYS`); missing ones take the shipped
        defaults.

    Returns
    -------
    SlipEvents

    Raises
    ------
    ParameterError
        Unknown method or parameter, a value out of range, a signal that is not 1-D or
        not finite, or a sampling rate that leaves no band.
    """
    p = _resolve(method, params)
    x = check_signal(mic, name="mic")
    plan = _plan(sampling_rate, p)
    return _run(lambda a, b: x[a:b], x.size, plan, p, float(starting_time_s), exclude_s)


class _ChunkedReader:
    """Serves the blocks' padded spans from a stream read in chunks of whole blocks."""

    def __init__(self, stream: Stream, plan: engine.DetectorPlan, blocks_per_chunk: int) -> None:
        self.stream, self.plan, self.step = stream, plan, blocks_per_chunk * plan.block_len
        self.lo, self.values = 0, np.empty(0)

    def __call__(self, a: int, b: int) -> np.ndarray:
        hi = self.lo + self.values.size
        if a < self.lo or b > hi:
            start = a + self.plan.pad if a > 0 else 0  # the block's own first sample
            self.lo = a
            self.values = self.stream.read(a, min(self.stream.n_samples,
                                                  start + self.step + self.plan.pad))
        return self.values[a - self.lo:b - self.lo]


def detect_stream(stream: Stream, *, method: str | None = None, chunk_s: float,
                  overlap_s: float, exclude_s: Sequence[tuple[float, float]] = (),
                  **params: Any) -> SlipEvents:
    """Slip events of a session stream, read in overlapping chunks (memory bounded).

    The result equals ``detect_slips(stream.read(), stream.rate, ...)`` exactly, for any
    `chunk_s`; times are on the session clock (``stream.starting_time`` added).

    Parameters
    ----------
    stream : vag.io.Stream
        The microphone stream.
    method : str, optional
        A key of `DETECTORS` (default: the shipped ``[detect] method``).
    chunk_s : float
        Samples read at a time, s (rounded up to whole internal blocks of
        `vag.pipeline.detectors._engine.BLOCK_S`, 8 s).
    overlap_s : float
        Overlap between consecutive reads, s; must cover the detector's context
        (`SlipEvents.params["context_s"]`, about 0.25 s with the defaults).
    exclude_s : sequence of (float, float)
        As for `detect_slips`.
    **params
        As for `detect_slips`.

    Raises
    ------
    ParameterError
        As for `detect_slips`, and for a non-positive `chunk_s` or an overlap shorter than
        the detector's context.
    """
    p = _resolve(method, params)
    plan = _plan(stream.rate, p)
    if not (math.isfinite(chunk_s) and chunk_s > 0):
        raise ParameterError(f"chunk_s must be a positive number of seconds, not {chunk_s!r}")
    if not (math.isfinite(overlap_s) and overlap_s >= plan.context_s):
        raise ParameterError(f"overlap_s = {overlap_s:g} s is shorter than the detector's "
                             f"context of {plan.context_s:.3g} s")
    blocks = max(1, math.ceil(chunk_s * plan.sampling_rate / plan.block_len))
    reader = _ChunkedReader(stream, plan, blocks)
    return _run(reader, stream.n_samples, plan, p, float(stream.starting_time), exclude_s)


_METHOD_WORDS = {
    "envelope": "the Hilbert envelope of the band-passed signal",
    "matched": "the magnitude of its correlation with the model's slip transient "
               "({template_frequency_hz:g} Hz, damping ratio {template_damping_ratio:g})",
}


def methods_text(events: SlipEvents) -> str:
    """A paragraph saying how `events` were detected, for a report's methods section."""
    p = events.params
    how = _METHOD_WORDS.get(events.method, events.method).format(**p)
    return (
        f"Slip events were detected in the microphone signal ({events.sampling_rate:g} Hz) "
        f"after a zero-phase Butterworth band-pass of order {p['filter_order']} "
        f"({p['band_low_hz']:g}-{p['band_high_hz']:g} Hz), as the maxima of {how} that were "
        f"the largest within {p['min_separation_ms']:g} ms and exceeded the running noise "
        f"baseline by {p['threshold_sigma']:g} robust standard deviations (quantiles of "
        f"{p['noise_frame_ms']:g} ms frames over {p['noise_window_s']:g} s). Runs of at least "
        f"{p['min_burst_events']} events with gaps of at most {p['max_event_gap_ms']:g} ms "
        f"and an irregularity of at most {p['max_burst_irregularity']:g} were stick-slip "
        f"bursts; {events.n_events} events, {int(events.in_burst.sum())} of them in "
        f"{events.n_bursts} bursts (vag, docs/detection.md)."
    )


@dataclass(frozen=True)
class DetectInputs:
    """What the detect stage reads.

    Attributes
    ----------
    mic : vag.io.Stream
        The microphone stream (read in chunks of ``[detect] chunk_s``).
    exclude_s : sequence of (float, float)
        Spans left out, s on the session clock (the BAD annotations).
    """

    mic: Stream
    exclude_s: Sequence[tuple[float, float]] = ()


def run(inputs: DetectInputs, section: DetectSection) -> StageResult[SlipEvents]:
    """The detect stage: `detect_stream` with the method and parameters of `section`.

    The info's parameters are the effective ones (`SlipEvents.params`: the band after
    clamping below the Nyquist frequency, the band asked for, the context read).
    """
    events = detect_stream(inputs.mic, method=section.method, exclude_s=inputs.exclude_s,
                           chunk_s=section.chunk_s, overlap_s=section.overlap_s,
                           **detection_params(section))
    info = StageInfo.of(section.method, section, warnings=events.warnings)
    if events.params:
        info = StageInfo(section.method, jsonable(events.params), events.warnings)
    return StageResult(events, info)
