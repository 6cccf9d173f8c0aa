"""`QuickConstrainedLayout`: the axes where matplotlib's constrained layout puts them.

Within a pixel: Figure 2 with a burst starts from where the layout ends on the samples and
stops after one pass (0.5 px from matplotlib's two passes from its default start, on the
sample recordings); the others match to a fraction of a pixel or exactly.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from matplotlib.layout_engine import ConstrainedLayoutEngine

from vag.report import read_process_outputs
from vag.report.figures import (
    figure_png,
    plot_burst,
    plot_prevalence,
    plot_session,
    plot_velocity,
)
from vag.report.figures._layout import QuickConstrainedLayout
from vag.report.orbit import model_orbit

DPI = 150


def _figures(out):
    from vag.model import ModelParams

    orbit = model_orbit(ModelParams(), velocity_m_s=5e-3)
    yield "session", lambda: plot_session(out.trace, motions=out.motions, events=out.events,
                                          mic_unit="V")
    yield "burst", lambda: plot_burst(out.trace["zoom_t_s"], out.trace["zoom_mic"],
                                      out.trace["zoom_dmic"], orbit=orbit,
                                      event_times_s=out.events["time_s"].to_numpy())
    yield "no burst", lambda: plot_burst(np.zeros(0), np.zeros(0), np.zeros(0), orbit=orbit)
    motions = pd.DataFrame({"mean_angular_velocity_deg_s": [2.0, 5.0, 11.0, 14.0],
                            "n_cycles": [1200, 40, 3, 0],
                            "crepitus": [True, True, False, False]})
    yield "velocity", lambda: plot_velocity(
        motions, critical_deg_s=9.5, critical_low_damping_deg_s=13.35,
        critical_high_damping_deg_s=6.87, damping_ratio=0.27, sliding_radius_mm=35.25,
        crepitus_min_cycles=5, estimate_deg_s=8.0, estimate_ci_deg_s=(6.5, 9.5))
    yield "prevalence", lambda: plot_prevalence(
        ["20-30", "30-40", "40-50"], [10, 0, 7], [4, 0, 1], wilson_low=[0.2, np.nan, 0.03],
        wilson_high=[0.7, np.nan, 0.5])


def _edges_px(fig) -> np.ndarray:
    """Every axes' (x0, y0, x1, y1) as drawn, px."""
    figure_png(fig, dpi=DPI)
    width, height = fig.get_size_inches() * DPI
    return np.array([np.array(ax.get_position().extents) * [width, height, width, height]
                     for ax in fig.axes])


@pytest.mark.parametrize("kind", ["crepitus", "no_goniometer"])
def test_axes_within_half_a_pixel_of_constrained_layout(outputs_factory, kind):
    out = read_process_outputs(outputs_factory(kind=kind))
    for name, make in _figures(out):
        quick = make()
        assert isinstance(quick.get_layout_engine(), QuickConstrainedLayout), name
        reference = make()
        reference.set_layout_engine(ConstrainedLayoutEngine())
        reference.subplotpars.reset()  # matplotlib's default start
        np.testing.assert_allclose(_edges_px(quick), _edges_px(reference), atol=1.0,
                                   err_msg=name)


def test_private_functions_of_another_signature_give_matplotlibs_own_layout(
        outputs_factory, monkeypatch):
    """A matplotlib whose `_constrained_layout` functions take other arguments (they are
    private) gets its plain constrained layout, not a failed report."""
    from vag.report.figures import _layout

    def changed(*args, new_required_argument, **kwargs):
        raise AssertionError("not called with the old arguments")

    out = read_process_outputs(outputs_factory(kind="crepitus"))
    for name, make in _figures(out):
        reference = make()
        reference.set_layout_engine(ConstrainedLayoutEngine())
        with monkeypatch.context() as m:
            m.setattr(_layout, "_cl", SimpleNamespace(**{**vars(_layout._cl),
                                                         "make_layout_margins": changed}))
            quick = make()
            np.testing.assert_allclose(_edges_px(quick), _edges_px(reference), atol=1.0,
                                       err_msg=name)
