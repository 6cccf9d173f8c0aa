"""Figures of the model: the paper's Figure 3 and the bifurcation curve and map.

Drawing only (data come from `vag.model.runs` and `vag.model.bifurcation`); each
function returns a matplotlib Figure and the caller saves and closes it. Colours are the
Okabe-Ito colour-blind-safe palette.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from vag.model.runs import Run

OKABE_ITO = {"black": "#000000", "orange": "#E69F00", "sky": "#56B4E9", "green": "#009E73",
             "yellow": "#F0E442", "blue": "#0072B2", "vermillion": "#D55E00",
             "purple": "#CC79A7"}
_RUN_COLOURS = (OKABE_ITO["blue"], OKABE_ITO["vermillion"], OKABE_ITO["green"],
                OKABE_ITO["purple"], OKABE_ITO["orange"])

_STYLE = {"font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "legend.fontsize": 8.5,
          "axes.spines.top": False, "axes.spines.right": False}


def _mark(ax, x: float, y: float, label: str, colour: str, offset: tuple[float, float]) -> None:
    ax.plot([x], [y], "o", ms=6, mfc="white", mec=colour, mew=1.6, zorder=5)
    ax.annotate(label, (x, y), textcoords="offset points", xytext=offset, fontweight="bold",
                color=colour, ha="center", va="center")


def plot_figure3(runs: Sequence[Run], *, title: str | None = None) -> Figure:
    """Figure 3: displacement and velocity against time, and the state space (x, x').

    One row per run: x(t) (um), x'(t) (mm/s, with the belt velocity dashed) and the
    orbit in (x, x'), with break-away A, re-stick B and the stationary point C.
    """
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(len(runs), 3, figsize=(11.5, 3.1 * len(runs) + 0.4),
                                 squeeze=False, gridspec_kw={"width_ratios": [1.2, 1.2, 1]},
                                 layout="constrained")
        for row, run in enumerate(runs):
            colour = _RUN_COLOURS[row % len(_RUN_COLOURS)]
            ax_x, ax_v, ax_s = axes[row]
            t_ms = run.t_s * 1e3
            v_mm = run.velocity_m_s * 1e3
            label = f"v = {v_mm:g} mm/s: {run.regime}"
            ax_x.plot(t_ms, run.x_m * 1e6, color=colour, lw=1.2)
            ax_x.axhline(run.stationary_xy[0] * 1e6, color=OKABE_ITO["black"], lw=0.8, ls=":")
            ax_x.set_ylabel("displacement x (µm)")
            ax_x.set_title(label, loc="left", fontweight="bold")
            ax_x.text(0.98, 0.04, "dotted: stationary point C", transform=ax_x.transAxes,
                      ha="right", va="bottom", fontsize=8.5)
            ax_v.plot(t_ms, run.xd_m_s * 1e3, color=colour, lw=1.2)
            ax_v.axhline(v_mm, color=OKABE_ITO["black"], lw=0.9, ls="--")
            ax_v.set_ylabel("velocity x' (mm/s)")
            ax_v.set_title("dashed: belt velocity v", loc="left")
            for ax in (ax_x, ax_v):
                ax.set_xlim(t_ms[0], t_ms[-1])
                ax.set_xlabel("time (ms)")
            # the orbit after the first break-away (the loading ramp from x = 0 is left out)
            t_first = run.breakaway_times_s[0] if run.breakaway_times_s.size else 0.0
            after = run.t_s >= t_first
            xs = np.r_[run.breakaway_xy[0], run.x_m[after]] * 1e6
            vs = np.r_[run.breakaway_xy[1], run.xd_m_s[after]] * 1e3
            ax_s.plot(xs, vs, color=colour, lw=1.0)
            ax_s.axhline(v_mm, color=OKABE_ITO["black"], lw=0.9, ls="--")
            if xs.size:
                pad = 0.08 * max(float(np.ptp(xs)), 1e-3)
                ax_s.set_xlim(float(xs.min()) - pad, float(xs.max()) + pad)
            xa, va = run.breakaway_xy
            _mark(ax_s, xa * 1e6, va * 1e3, "A", OKABE_ITO["black"], (9, 9))
            if run.restick_xy is not None:
                xb, vb = run.restick_xy
                _mark(ax_s, xb * 1e6, vb * 1e3, "B", OKABE_ITO["black"], (-9, 9))
            xc, vc = run.stationary_xy
            _mark(ax_s, xc * 1e6, vc * 1e3, "C", OKABE_ITO["black"], (10, -9))
            ax_s.set_xlabel("displacement x (µm)")
            ax_s.set_ylabel("velocity x' (mm/s)")
            ax_s.set_title("state space (A break-away, B re-stick)", loc="left")
        if title:
            fig.suptitle(title)
    return fig


def plot_bifurcation_curve(damping_ratio: np.ndarray, critical_deg_s: np.ndarray, *,
                           marked: Sequence[float] = (0.20, 0.27, 0.34),
                           marked_deg_s: Sequence[float] = ()) -> Figure:
    """Critical knee angular velocity (deg/s) against the damping ratio xi.

    Below the curve a knee motion stick-slips, above it the contact slides steadily.
    `marked` xi values (the paper's 0.20 / 0.27 / 0.34) get a point and a label.
    """
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(6.0, 4.0), layout="constrained")
        ax.plot(damping_ratio, critical_deg_s, color=OKABE_ITO["blue"], lw=1.8)
        ax.fill_between(damping_ratio, 0, critical_deg_s, color=OKABE_ITO["sky"], alpha=0.25,
                        lw=0, label="stick-slip")
        for xi, w in zip(marked, marked_deg_s, strict=False):
            ax.plot([xi], [w], "o", color=OKABE_ITO["vermillion"], ms=6, zorder=5)
            ax.annotate(f"ξ = {xi:.2f}\n{w:.2f} deg/s", (xi, w), textcoords="offset points",
                        xytext=(8, 6), fontsize=8.5)
        ax.set_xlabel("damping ratio ξ")
        ax.set_ylabel("critical angular velocity (deg/s)")
        ax.set_xlim(float(np.min(damping_ratio)), float(np.max(damping_ratio)))
        ax.set_ylim(bottom=0)
        ax.text(0.97, 0.95, "steady sliding", transform=ax.transAxes, ha="right", va="top")
        ax.legend(loc="lower left", frameon=False)
    return fig


def plot_bifurcation_map(damping_ratio: np.ndarray, friction_difference: np.ndarray,
                         critical_deg_s: np.ndarray, *,
                         point: tuple[float, float] | None = None) -> Figure:
    """Map of the critical angular velocity (deg/s) over xi (x axis) and mu_s - mu_d (y).

    Parameters
    ----------
    critical_deg_s : np.ndarray [shape=(n_xi, n_dmu)]
    point : (xi, mu_s - mu_d), optional
        The current parameters, marked with a cross.
    """
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
        mesh = ax.pcolormesh(damping_ratio, friction_difference, critical_deg_s.T,
                             shading="auto", cmap="cividis")
        levels = [lv for lv in (2, 5, 10, 20, 40, 80) if lv < np.nanmax(critical_deg_s)]
        if levels:
            cs = ax.contour(damping_ratio, friction_difference, critical_deg_s.T, levels=levels,
                            colors="white", linewidths=0.8)
            ax.clabel(cs, fmt="%g", fontsize=8)
        if point is not None:
            ax.plot([point[0]], [point[1]], "+", color=OKABE_ITO["vermillion"], ms=12, mew=2)
        fig.colorbar(mesh, ax=ax, label="critical angular velocity (deg/s)")
        ax.set_xlabel("damping ratio ξ")
        ax.set_ylabel("friction difference μs − μd")
    return fig
