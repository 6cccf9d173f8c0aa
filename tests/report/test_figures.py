"""The figure functions: what they draw, legibility, palette, degenerate input."""

from __future__ import annotations

import io

import matplotlib.colors as mcolors
import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.markers import MarkerStyle

from vag.report import read_process_outputs
from vag.report.figures import (
    MIN_FONT_PT,
    OKABE_ITO,
    figure_png,
    plot_burst,
    plot_prevalence,
    plot_session,
    plot_velocity,
)
from vag.report.orbit import model_orbit

LINES = {"critical_deg_s": 9.5, "critical_low_damping_deg_s": 13.35,
         "critical_high_damping_deg_s": 6.87, "damping_ratio": 0.27,
         "sliding_radius_mm": 35.25}
ALLOWED = {mcolors.to_hex(c) for c in OKABE_ITO.values()} | {"#ffffff"}


def _texts(fig: Figure):
    return [t for t in fig.findobj(lambda a: hasattr(a, "get_fontsize")
                                   and hasattr(a, "get_text")) if t.get_text().strip()]


def assert_paper_ready(fig: Figure) -> None:
    """Every text at least 9 pt, every axis labelled, only Okabe-Ito colours."""
    sizes = [t.get_fontsize() for t in _texts(fig)]
    assert sizes and min(sizes) >= MIN_FONT_PT
    for ax in fig.axes:
        if ax.get_xticks().size and ax.axison and ax.get_visible():
            # Axes sharing x with a lower panel have their label on that panel.
            shared = len(ax.get_shared_x_axes().get_siblings(ax)) > 1
            assert ax.get_xlabel() or shared, ax
            assert ax.get_ylabel() or not ax.get_yticks().size, ax
    used = set()
    for artist in fig.findobj(lambda a: a is not fig and a.get_visible()):
        for color in _drawn_colors(artist):
            try:
                values = np.atleast_2d(mcolors.to_rgba_array(color))
            except (ValueError, TypeError):
                continue
            used |= {mcolors.to_hex(v) for v in values if v[3] > 0}
    assert used <= ALLOWED, used - ALLOWED


def _drawn_colors(artist):
    """The colours an artist actually paints (a Line2D without line style paints none)."""
    if isinstance(artist, Line2D):
        colors = []
        if artist.get_linestyle() not in ("None", "", " "):
            colors.append(artist.get_color())
        if artist.get_marker() not in ("None", "", " ", None):
            colors.append(artist.get_markeredgecolor())
            if MarkerStyle(artist.get_marker()).is_filled():
                colors.append(artist.get_markerfacecolor())
        return colors
    return [getattr(artist, g)() for g in ("get_facecolor", "get_edgecolor", "get_color")
            if hasattr(artist, g)]


def _decode(png: bytes) -> np.ndarray:
    return mpimg.imread(io.BytesIO(png), format="png")


def test_session_figure(outputs_factory):
    out = read_process_outputs(outputs_factory())
    fig = plot_session(out.trace, motions=out.motions, events=out.events, mic_unit="V")
    assert len(fig.axes) == 2
    assert fig.axes[0].get_ylabel() == "microphone (V)"
    assert fig.axes[1].get_ylabel() == "knee flexion (deg)"
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["microphone envelope", "knee angle", "upward motion (6)", "burst (3)"]
    assert_paper_ready(fig)
    image = _decode(figure_png(fig, dpi=100))
    assert image.shape[:2] == (460, 700)


def test_session_figure_without_goniometer(outputs_factory):
    out = read_process_outputs(outputs_factory(kind="no_goniometer"))
    fig = plot_session(out.trace, motions=out.motions, events=out.events)
    assert len(fig.axes) == 1 and fig.axes[0].get_xlabel() == "time (s)"
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["microphone envelope", "burst (2)"]
    assert_paper_ready(fig)


@pytest.mark.parametrize("value", [None, 0.0, 3.0])
def test_session_figure_empty_silent_constant(value):
    """No samples at all, a silent and a constant microphone: a figure, never a crash."""
    n = 0 if value is None else 50
    t = np.linspace(0, 5, n)
    trace = {"t_mic_s": t, "mic_min": np.full(n, value or 0.0), "mic_max": np.full(n, value or 0.0),
             "t_angle_s": t, "angle_deg": np.full(n, value or 0.0)}
    motions = pd.DataFrame(columns=["direction", "t_start_s", "t_end_s"])
    events = pd.DataFrame(columns=["time_s", "burst"])
    fig = plot_session(trace, motions=motions, events=events)
    assert _decode(figure_png(fig, dpi=60)).std() > 0


def test_burst_figure_has_both_orbits(outputs_factory):
    out = read_process_outputs(outputs_factory())
    orbit = model_orbit_default()
    fig = plot_burst(out.trace["zoom_t_s"], out.trace["zoom_mic"], out.trace["zoom_dmic"],
                     orbit=orbit, event_times_s=out.events["time_s"].to_numpy(), mic_unit="V")
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    assert "measured burst" in titles
    assert any(t.startswith("model at 5.00 mm/s (cycle ") for t in titles)
    for ax in fig.axes[1:]:
        assert ax.get_xlim() == pytest.approx((-1.12, 1.12))
    assert fig.axes[0].get_ylabel() == "band-passed mic (V)"
    assert_paper_ready(fig)


def model_orbit_default():
    from vag.model import ModelParams

    return model_orbit(ModelParams(), velocity_m_s=5e-3)


@pytest.mark.parametrize("value", [None, 0.0, 1.0])
def test_burst_figure_empty_silent_constant(value):
    n = 0 if value is None else 100
    t = np.arange(n) / 1e4
    zoom = np.full(n, value or 0.0)
    fig = plot_burst(t, zoom, np.zeros(n), orbit=None, event_times_s=np.array([]))
    if value is None:
        texts = [t.get_text() for t in _texts(fig)]
        assert any("No stick-slip burst" in t for t in texts)
        assert any("does not stick-slip" in t for t in texts)
    assert_paper_ready(fig)
    assert _decode(figure_png(fig, dpi=60)).std() > 0


def _motions(omega, cycles):
    return pd.DataFrame({"mean_angular_velocity_deg_s": omega, "n_cycles": cycles,
                         "crepitus": [c >= 5 for c in cycles]})


def test_velocity_figure_lines_and_points():
    fig = plot_velocity(_motions([4.0, 8.0, 12.0], [400, 120, 0]), crepitus_min_cycles=5,
                        estimate_deg_s=9.1, estimate_ci_deg_s=(7.9, 10.4), **LINES)
    ax = fig.axes[0]
    xs = sorted(round(line.get_xdata()[0], 2) for line in ax.get_lines()
                if line.get_xdata()[0] == line.get_xdata()[1])
    assert xs == [6.87, 9.1, 9.5, 13.35]
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[:2] == ["crepitus (2)", "no crepitus (1)"]
    assert "model, ξ = 0.27 (9.50 deg/s)" in labels
    assert "model, ξ × 0.75 and × 1.25 (13.35, 6.87 deg/s)" in labels
    assert "data's estimate, 95 % CI" in labels
    assert ax.get_xlim()[1] == pytest.approx(1.12 * 13.35)
    assert_paper_ready(fig)
    fig = plot_velocity(_motions([4.0, 12.0], [400, 0]), estimate_deg_s=9.1,
                        estimate_ci_deg_s=(8.2, 10.0), confidence_level=0.9, **LINES)
    assert "data's estimate, 90 % CI" in [t.get_text() for t in fig.legends[0].get_texts()]


def test_velocity_figure_plots_the_cycles_the_crepitus_rule_counts():
    motions = _motions([4.0, 6.0, 12.0], [400, 14, 12])
    motions["n_lasting_cycles"] = [380, 2, 0]
    motions["crepitus"] = [True, False, False]
    fig = plot_velocity(motions, crepitus_min_cycles=5, crepitus_skip_s=0.5, **LINES)
    ax = fig.axes[0]
    points = np.concatenate([c.get_offsets() for c in ax.collections])
    assert sorted(points[:, 1].tolist()) == [0.0, 2.0, 380.0]  # not 14 and 12 (ramp slips)
    assert ax.get_ylabel() == "stick-slip cycles after the first 0.5 s"
    assert 5.0 in [line.get_ydata()[0] for line in ax.get_lines()
                   if line.get_ydata()[0] == line.get_ydata()[-1]]  # the threshold drawn
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "crepitus: ≥ 5 cycles after the first 0.5 s" in labels
    # Without the column (older outputs): all cycles, and the rule in the legend only.
    fig = plot_velocity(motions.drop(columns="n_lasting_cycles"), crepitus_min_cycles=5,
                        crepitus_skip_s=0.5, **LINES)
    assert fig.axes[0].get_ylabel() == "stick-slip cycles per upward motion"
    assert_paper_ready(fig)


def test_velocity_figure_without_estimate_or_motions():
    fig = plot_velocity(_motions([], []), **LINES)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[:2] == ["crepitus (0)", "no crepitus (0)"]
    assert not any("estimate" in label for label in labels)
    assert_paper_ready(fig)


def test_prevalence_figure_prints_counts_in_boxes():
    fig = plot_prevalence(["20-29", "30-39", "40-90"], [5, 4, 0], [4, 1, 0],
                          wilson_low=[0.38, 0.05, np.nan], wilson_high=[0.96, 0.70, np.nan])
    ax = fig.axes[0]
    counts = sorted(t.get_text() for t in ax.texts)
    assert counts == ["1", "1", "3", "4", "no subjects"]
    heights = [p.get_height() for p in ax.patches]
    assert heights[:3] == pytest.approx([80.0, 25.0, 0.0])
    assert ax.get_ylabel() == "subjects (%)" and ax.get_xlabel() == "age group (years)"
    assert "Wilson 95 % interval" in [t.get_text() for t in fig.legends[0].get_texts()]
    assert_paper_ready(fig)
    fig = plot_prevalence(["20-29"], [5], [4], wilson_low=[0.45], wilson_high=[0.93],
                          confidence_level=0.9)
    assert "Wilson 90 % interval" in [t.get_text() for t in fig.legends[0].get_texts()]


def test_prevalence_figure_all_empty_groups():
    fig = plot_prevalence(["20-29"], [0], [0], wilson_low=[np.nan], wilson_high=[np.nan])
    assert [t.get_text() for t in fig.axes[0].texts] == ["no subjects"]


def test_png_is_deterministic(outputs_factory):
    out = read_process_outputs(outputs_factory())
    pngs = [figure_png(plot_session(out.trace, motions=out.motions, events=out.events), dpi=50)
            for _ in range(2)]
    assert pngs[0] == pngs[1]
    assert b"Software" not in pngs[0] and b"tIME" not in pngs[0]
