"""Figure 3 (the paper's Figure 6): cycles per upward motion against angular velocity."""

from __future__ import annotations

import math
from typing import Any

import matplotlib.ticker as mticker
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from vag.report.figures._style import COLORS, FULL_WIDTH_IN, new_figure, report_style


def plot_velocity(
    motions: Any,
    *,
    critical_deg_s: float,
    critical_low_damping_deg_s: float,
    critical_high_damping_deg_s: float,
    damping_ratio: float,
    sliding_radius_mm: float,
    crepitus_min_cycles: int | None = None,
    crepitus_skip_s: float | None = None,
    estimate_deg_s: float | None = None,
    estimate_ci_deg_s: tuple[float | None, float | None] = (None, None),
    confidence_level: float = 0.95,
) -> Figure:
    """Stick-slip cycles of each upward motion against its mean angular velocity.

    Parameters
    ----------
    motions : ColumnTable or pandas.DataFrame
        Upward motions (``mean_angular_velocity_deg_s``, ``n_cycles``, ``crepitus``).
    critical_deg_s : float
        The model's critical knee angular velocity, deg/s (stick-slip below it).
    critical_low_damping_deg_s, critical_high_damping_deg_s : float
        The critical velocity with the damping ratio 25 % lower and 25 % higher, deg/s.
    damping_ratio : float
        The model's damping ratio xi, for the legend.
    sliding_radius_mm : float
        R of sliding velocity = R x angular velocity, mm; gives the top axis in mm/s.
    crepitus_min_cycles : int, optional
        Cycles at and above which a motion counts as crepitus (a dotted line).
    crepitus_skip_s : float, optional
        When given, only cycles later than this after a motion's start count towards
        `crepitus_min_cycles`: the y axis then shows those (column ``n_lasting_cycles``)
        with the threshold line; without that column the rule is stated in the legend.
    estimate_deg_s : float, optional
        The data's bifurcation estimate, deg/s.
    estimate_ci_deg_s : (float or None, float or None)
        Its confidence interval, deg/s; shaded when both ends are given.
    confidence_level : float
        The interval's coverage, for the legend (``[compare] confidence_level``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    omega = np.asarray(motions["mean_angular_velocity_deg_s"], dtype=float)
    # With a start-up allowance the crepitus rule counts only the cycles after it: plot
    # those (when the table has them), so that the threshold line applies to the points.
    lasting = crepitus_skip_s is not None and "n_lasting_cycles" in motions
    cycles = np.asarray(motions["n_lasting_cycles" if lasting else "n_cycles"], dtype=float)
    crep = np.asarray(motions["crepitus"], dtype=bool)
    with report_style():
        fig = new_figure(FULL_WIDTH_IN, 5.0)
        ax = fig.subplots()
        handles = []
        lo, hi = estimate_ci_deg_s
        if _finite(lo) and _finite(hi):
            ax.axvspan(lo, hi, color=COLORS["estimate"], alpha=0.18, lw=0, zorder=0)
            handles.append(Patch(color=COLORS["estimate"], alpha=0.35,
                                 label=f"data's estimate, {100 * confidence_level:g} % CI"))
        if _finite(estimate_deg_s):
            ax.axvline(estimate_deg_s, color=COLORS["estimate"], ls="-.", lw=1.8, zorder=2)
            handles.append(Line2D([], [], color=COLORS["estimate"], ls="-.", lw=1.8,
                                  label=f"data's estimate ({estimate_deg_s:.2f} deg/s)"))
        ax.axvline(critical_deg_s, color=COLORS["model"], lw=1.6, zorder=1)
        handles.append(Line2D([], [], color=COLORS["model"], lw=1.6,
                              label=f"model, ξ = {damping_ratio:.3g} ({critical_deg_s:.2f} deg/s)"))
        for value in (critical_low_damping_deg_s, critical_high_damping_deg_s):
            ax.axvline(value, color=COLORS["model"], ls="--", lw=1.0, zorder=1)
        handles.append(Line2D([], [], color=COLORS["model"], ls="--", lw=1.0,
                              label=f"model, ξ × 0.75 and × 1.25 "
                              f"({critical_low_damping_deg_s:.2f}, "
                              f"{critical_high_damping_deg_s:.2f} deg/s)"))
        if crepitus_min_cycles is not None and lasting:
            ax.axhline(crepitus_min_cycles, color=COLORS["muted"], ls=":", lw=1.0, zorder=1)
            handles.append(Line2D([], [], color=COLORS["muted"], ls=":",
                                  label=f"crepitus: ≥ {crepitus_min_cycles} cycles after "
                                  f"the first {crepitus_skip_s:g} s"))
        elif crepitus_min_cycles is not None and crepitus_skip_s is not None:
            # The rule counts only the cycles after the start, so no line on this axis
            # (of all cycles) can show it: say it in the legend instead.
            handles.append(Line2D([], [], ls="", label=f"crepitus: ≥ {crepitus_min_cycles} "
                                  f"cycles after the first {crepitus_skip_s:g} s"))
        elif crepitus_min_cycles is not None:
            ax.axhline(crepitus_min_cycles, color=COLORS["muted"], ls=":", lw=1.0, zorder=1)
            handles.append(Line2D([], [], color=COLORS["muted"], ls=":",
                                  label=f"crepitus threshold ({crepitus_min_cycles} cycles)"))
        ax.scatter(omega[crep], cycles[crep], s=30, marker="o", color=COLORS["crepitus"],
                   edgecolor="black", linewidth=0.4, zorder=3, clip_on=False)
        ax.scatter(omega[~crep], cycles[~crep], s=30, marker="s", facecolor="white",
                   edgecolor=COLORS["no_crepitus"], linewidth=1.2, zorder=3,
                   clip_on=False)
        handles.insert(0, Line2D([], [], ls="", marker="s", color=COLORS["no_crepitus"],
                                 markerfacecolor="white",
                                 markeredgecolor=COLORS["no_crepitus"], mew=1.2,
                                 label=f"no crepitus ({int((~crep).sum())})"))
        handles.insert(0, Line2D([], [], ls="", marker="o", color=COLORS["crepitus"],
                                 markeredgecolor="black", mew=0.4,
                                 label=f"crepitus ({int(crep.sum())})"))

        right = max([critical_low_damping_deg_s, critical_high_damping_deg_s,
                     critical_deg_s, *omega[np.isfinite(omega)]])
        ax.set_xlim(0.0, 1.12 * right)
        top = max([float(np.nanmax(cycles)) if cycles.size else 0.0,
                   float(crepitus_min_cycles or 0), 1.0])
        # Counts span from a few ramp cycles to thousands: a log axis (linear below 1, so
        # zero stays on the plot) shows both ends and the threshold line.
        ax.set_yscale("symlog", linthresh=1.0, linscale=0.4)
        ax.set_ylim(0.0, 10 ** math.ceil(math.log10(1.5 * top)))
        ax.yaxis.set_major_formatter(mticker.FuncFormatter(lambda y, _: f"{y:g}"))
        ax.set_xlabel("mean angular velocity of the upward motion (deg/s)")
        ax.set_ylabel(f"stick-slip cycles after the first {crepitus_skip_s:g} s" if lasting
                      else "stick-slip cycles per upward motion")
        k = math.pi / 180.0 * sliding_radius_mm
        top_axis = ax.secondary_xaxis("top", functions=(lambda w: w * k, lambda v: v / k))
        top_axis.set_xlabel("sliding velocity (mm/s)")
        fig.legend(handles=handles, loc="outside lower center", ncol=2)
    return fig


def _finite(value: float | None) -> bool:
    return value is not None and bool(np.isfinite(value))
