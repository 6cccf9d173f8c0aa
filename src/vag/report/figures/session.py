"""Figure 1 (the paper's Figure 4): the whole session at a glance."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from vag.report.figures._style import COLORS, FULL_WIDTH_IN, new_figure, report_style

#: A burst narrower than this fraction of the session is drawn this wide, so it shows.
_MIN_MARK_FRACTION = 0.004


def plot_session(
    trace: Mapping[str, np.ndarray],
    *,
    motions: Any,
    events: Any,
    mic_unit: str = "a.u.",
    bad_spans_s: Sequence[tuple[float, float]] = (),
) -> Figure:
    """Microphone envelope and knee angle over the session, motions and bursts marked.

    Parameters
    ----------
    trace : mapping of str to np.ndarray
        The arrays of ``trace.npz``: ``t_mic_s``, ``mic_min``, ``mic_max`` [shape=(n_bins,)]
        and ``t_angle_s``, ``angle_deg`` [shape=(n_angle,)], empty without goniometer.
    motions : ColumnTable or pandas.DataFrame
        Rows of ``motions.csv`` (``direction``, ``t_start_s``, ``t_end_s``); upward motions
        are shaded.
    events : ColumnTable or pandas.DataFrame
        Rows of ``events.csv`` (``time_s``, ``burst``); each burst is marked as a bar over
        the span of its events.
    mic_unit : str
        Physical unit of the microphone signal, for the axis label.
    bad_spans_s : sequence of (float, float)
        ``(start, end)`` of the BAD annotations, s: shaded grey and hatched (not counted).
        Upward motions they excluded (flag ``excluded``) are not shaded as motions.

    Returns
    -------
    matplotlib.figure.Figure
        One panel (microphone) without goniometer, two sharing the time axis otherwise.
    """
    t_mic = np.asarray(trace["t_mic_s"], dtype=float)
    t_angle = np.asarray(trace["t_angle_s"], dtype=float)
    has_angle = t_angle.size > 0
    with report_style():
        fig = new_figure(FULL_WIDTH_IN, 4.6 if has_angle else 2.9)
        if has_angle:
            ax_mic, ax_angle = fig.subplots(2, 1, sharex=True, height_ratios=[1.2, 1.0])
        else:
            ax_mic, ax_angle = fig.subplots(1, 1), None
        axes = [ax for ax in (ax_mic, ax_angle) if ax is not None]

        up = _upward_spans(motions)
        for ax in axes:
            for start, end in up:
                ax.axvspan(start, end, color=COLORS["upward"], alpha=0.28, lw=0, zorder=0)
            for start, end in bad_spans_s:
                ax.axvspan(start, end, facecolor=COLORS["muted"], alpha=0.35, hatch="///",
                           edgecolor=COLORS["signal"], lw=0, zorder=1)

        if t_mic.size:
            ax_mic.fill_between(t_mic, trace["mic_min"], trace["mic_max"], step="mid",
                                color=COLORS["signal"], lw=0, zorder=2)
        ax_mic.set_ylabel(f"microphone ({mic_unit})")

        span = _time_span(t_mic, t_angle, events)
        bursts = _burst_spans(events)
        if bursts:
            min_width = _MIN_MARK_FRACTION * (span[1] - span[0])
            bars = [(s, max(e - s, min_width)) for s, e in bursts]
            ax_mic.broken_barh(bars, (0.93, 0.06), transform=ax_mic.get_xaxis_transform(),
                               color=COLORS["burst"], zorder=3)
        ax_mic.set_xlim(*span)

        if ax_angle is not None:
            ax_angle.plot(t_angle, trace["angle_deg"], color=COLORS["angle"], zorder=2)
            ax_angle.set_ylabel("knee flexion (deg)")
            ax_angle.set_xlabel("time (s)")
        else:
            ax_mic.set_xlabel("time (s)")

        handles = [Line2D([], [], color=COLORS["signal"], lw=4,
                          label="microphone envelope")]
        if has_angle:
            handles.append(Line2D([], [], color=COLORS["angle"], label="knee angle"))
            handles.append(Patch(color=COLORS["upward"], alpha=0.5,
                                 label=f"upward motion ({len(up)})"))
        handles.append(Patch(color=COLORS["burst"], label=f"burst ({len(bursts)})"))
        if len(bad_spans_s):
            handles.append(Patch(facecolor=COLORS["muted"], alpha=0.5, hatch="///",
                                 edgecolor=COLORS["signal"],
                                 label=f"BAD span, not counted ({len(bad_spans_s)})"))
        fig.legend(handles=handles, loc="outside upper center",
                   ncol=len(handles) if len(handles) <= 4 else 3)
    return fig


def _upward_spans(motions: Any) -> list[tuple[Any, Any]]:
    """(start, end) of each upward motion not excluded by a BAD span, in table order."""
    if not len(motions):
        return []
    keep = np.asarray(motions["direction"], dtype=object) == "up"
    if "flags" in motions:
        keep &= ~np.array(["excluded" in str(f).split(";") for f in motions["flags"]],
                          dtype=bool)
    return list(zip(np.asarray(motions["t_start_s"])[keep].tolist(),
                    np.asarray(motions["t_end_s"])[keep].tolist(), strict=True))


def _burst_spans(events: Any) -> list[tuple[float, float]]:
    """(first, last) event time of each burst, in time order."""
    if not len(events) or "burst" not in events:
        return []
    burst = np.asarray(events["burst"], dtype=float)
    time_s = np.asarray(events["time_s"], dtype=float)
    keep = ~np.isnan(burst)
    spans = []
    for b in np.unique(burst[keep]):
        times = time_s[keep & (burst == b)]
        spans.append((float(np.nanmin(times)), float(np.nanmax(times))))
    return sorted(spans)


def _time_span(t_mic: np.ndarray, t_angle: np.ndarray, events: Any) -> tuple[float, float]:
    times = [t for t in (t_mic, t_angle) if t.size]
    if len(events):
        times.append(np.asarray(events["time_s"], dtype=float))
    if not times:
        return 0.0, 1.0
    lo = min(float(np.min(t)) for t in times)
    hi = max(float(np.max(t)) for t in times)
    return (lo, hi) if hi > lo else (lo - 0.5, lo + 0.5)
