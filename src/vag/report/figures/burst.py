"""Figure 2 (the paper's Figures 5 and 3): one burst in time and in state space."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from vag.report.figures._style import COLORS, FULL_WIDTH_IN, new_figure, note_axes, report_style
from vag.report.orbit import ModelOrbit, unit_scaled

_LIM = 1.12
#: Where constrained layout puts the panels of a burst on the sample recordings (figure
#: fractions), the layout's starting point (`new_figure`): from there one pass is enough.
#: (Without a burst the orbit's box moves by 1-4 px in every pass, from any start: both
#: passes run, from matplotlib's default start, as before.)
_START = {"left": 0.1025, "right": 0.994, "bottom": 0.0741, "top": 0.9537, "wspace": 0.2768,
          "hspace": 0.2903}


def plot_burst(
    zoom_t_s: np.ndarray,
    zoom_mic: np.ndarray,
    zoom_dmic: np.ndarray,
    *,
    orbit: ModelOrbit | None,
    event_times_s: np.ndarray | None = None,
    mic_unit: str = "a.u.",
    no_burst_reason: str = "No stick-slip burst was detected in this session.",
) -> Figure:
    """A burst's band-passed signal, its (signal, derivative) orbit and the model's orbit.

    Parameters
    ----------
    zoom_t_s, zoom_mic, zoom_dmic : np.ndarray [shape=(n,)]
        Time (s), band-passed microphone (`mic_unit`) and its time derivative
        (`mic_unit`/s) over a short window inside the longest burst; empty when the
        session has no burst.
    orbit : ModelOrbit or None
        The model's steady stick-slip cycles (relative velocity, acceleration); None when the model
        does not stick-slip at the chosen velocity.
    event_times_s : np.ndarray [shape=(n_events,)], optional
        Detected slip times, s; those inside the window are marked.
    mic_unit : str
        Physical unit of the microphone signal.
    no_burst_reason : str
        Sentence shown in place of the measured panels when there is no burst.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(zoom_t_s, dtype=float)
    has_burst = t.size >= 2
    with report_style():
        if has_burst:
            fig = new_figure(FULL_WIDTH_IN, 6.2, start=_START)
            axes = fig.subplot_mosaic([["trace", "trace"], ["measured", "model"]],
                                      height_ratios=[0.75, 1.0])
            _plot_trace(axes["trace"], t, np.asarray(zoom_mic, dtype=float),
                        event_times_s, mic_unit)
            ax = axes["measured"]
            ax.plot(unit_scaled(zoom_mic), unit_scaled(zoom_dmic), color=COLORS["signal"],
                    lw=0.6, alpha=0.85)
            _orbit_axes(ax, "measured burst",
                        "signal / its peak", "d signal/dt / its peak")
        else:
            fig = new_figure(FULL_WIDTH_IN, 3.4)
            axes = fig.subplot_mosaic([["note", "model"]])
            note_axes(axes["note"], _wrap(no_burst_reason, 34))
        _plot_model(axes["model"], orbit)
    return fig


def _plot_trace(ax, t, mic, event_times_s, mic_unit) -> None:
    t0 = float(t[0])
    ax.plot((t - t0) * 1e3, mic, color=COLORS["signal"], lw=0.7)
    ax.set_xlim(0.0, (t[-1] - t0) * 1e3)
    ax.set_xlabel(f"time from t = {t0:.3f} s (ms)")
    ax.set_ylabel(f"band-passed mic ({mic_unit})")
    if event_times_s is not None and len(event_times_s):
        ev = np.asarray(event_times_s, dtype=float)
        ev = ev[(ev >= t[0]) & (ev <= t[-1])]
        if ev.size:
            ax.plot((ev - t0) * 1e3, np.full(ev.size, 1.03), "v", ms=5,
                    transform=ax.get_xaxis_transform(), color=COLORS["burst"],
                    clip_on=False)
            ax.set_title(f"▼ detected slips ({ev.size})", loc="right",
                         color=COLORS["burst"], pad=10)


def _plot_model(ax, orbit: ModelOrbit | None) -> None:
    if orbit is None:
        note_axes(ax, _wrap("The model does not stick-slip at this velocity.", 34))
        return
    ax.plot(unit_scaled(orbit.relative_velocity_m_s), unit_scaled(orbit.acceleration_m_s2),
            color=COLORS["model"], lw=1.0)
    v_mm_s = orbit.velocity_m_s * 1e3
    _orbit_axes(ax, f"model at {v_mm_s:.2f} mm/s (cycle {orbit.period_s * 1e3:.1f} ms)",
                "(x' − v) / its peak", "x'' / its peak")


def _orbit_axes(ax, title: str, xlabel: str, ylabel: str) -> None:
    ax.set_xlim(-_LIM, _LIM)
    ax.set_ylim(-_LIM, _LIM)
    ax.set_aspect("equal")
    ax.axhline(0, color=COLORS["muted"], lw=0.5, zorder=0)
    ax.axvline(0, color=COLORS["muted"], lw=0.5, zorder=0)
    ax.set_title(title, loc="left")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)


def _wrap(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))
