"""Figure 7 (the paper's Figure 7): crepitus prevalence by age group."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from vag.report.figures._style import COLORS, new_figure, report_style

#: A box lower than this (fraction of subjects) gets its count printed beside the bar.
_MIN_BOX_FOR_TEXT = 0.08


def plot_prevalence(
    labels: Sequence[str],
    n_subjects: Sequence[int],
    n_crepitus: Sequence[int],
    *,
    wilson_low: Sequence[float],
    wilson_high: Sequence[float],
    confidence_level: float = 0.95,
) -> Figure:
    """Stacked bars of subjects with and without crepitus per age group.

    Each bar spans 100 % of its group's subjects: the lower box those with crepitus (its
    height is the prevalence), the upper box those without; the number of subjects is
    printed in each box, and the Wilson interval of the prevalence is an error bar at
    the top of the lower box.

    Parameters
    ----------
    labels : sequence of str [shape=(n_groups,)]
        Age-group labels, e.g. ``"20-29"``.
    n_subjects, n_crepitus : sequence of int [shape=(n_groups,)]
        Subjects in each group, and those with crepitus.
    wilson_low, wilson_high : sequence of float [shape=(n_groups,)]
        Wilson interval of the prevalence, as fractions in [0, 1] (NaN for empty groups).
    confidence_level : float
        The intervals' coverage, for the legend (``[cohort] confidence_level``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = np.asarray(n_subjects, dtype=float)
    k = np.asarray(n_crepitus, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        prev = np.where(n > 0, k / n, np.nan)
    low = np.asarray(wilson_low, dtype=float)
    high = np.asarray(wilson_high, dtype=float)
    x = np.arange(len(labels), dtype=float)
    width = 0.62
    with report_style():
        fig = new_figure(max(4.5, 1.0 + 0.85 * len(labels)), 3.9)
        ax = fig.subplots()
        crep = np.nan_to_num(prev) * 100
        ax.bar(x, crep, width, color=COLORS["crepitus"], edgecolor="black", lw=0.6)
        ax.bar(x, np.where(n > 0, 100 - crep, 0), width, bottom=crep,
               color=COLORS["no_crepitus"], edgecolor="black", lw=0.6)
        for i in range(len(labels)):
            if n[i] == 0:
                ax.text(x[i], 2, "no subjects", ha="center", va="bottom", rotation=90,
                        color=COLORS["signal"], fontsize=9)
                continue
            _box_count(ax, x[i], width, 0.0, crep[i], int(k[i]))
            _box_count(ax, x[i], width, crep[i], 100.0, int(n[i] - k[i]))
        ok = np.isfinite(prev) & np.isfinite(low) & np.isfinite(high)
        if ok.any():
            ax.errorbar(x[ok], crep[ok],
                        yerr=[(prev - low)[ok] * 100, (high - prev)[ok] * 100],
                        fmt="none", ecolor="black", elinewidth=1.2, capsize=4, capthick=1.2,
                        zorder=4)
        ax.set_xticks(x, labels)
        ax.set_xlim(-0.6, len(labels) - 0.4)
        ax.set_ylim(0, 100)
        ax.set_xlabel("age group (years)")
        ax.set_ylabel("subjects (%)")
        handles = [Patch(facecolor=COLORS["crepitus"], edgecolor="black", label="crepitus"),
                   Patch(facecolor=COLORS["no_crepitus"], edgecolor="black",
                         label="no crepitus"),
                   Line2D([], [], color="black", marker="_", ms=8, ls="-",
                          label=f"Wilson {100 * confidence_level:g} % interval")]
        fig.legend(handles=handles, loc="outside upper center", ncol=3)
    return fig


def _box_count(ax, x: float, width: float, bottom: float, top: float, count: int) -> None:
    """Print `count` in the box [bottom, top] (percent), or beside it if too low."""
    if count == 0:
        return
    if (top - bottom) >= _MIN_BOX_FOR_TEXT * 100:
        # Offset from the centre so the count does not sit under the error bar.
        ax.text(x - width * 0.22, (bottom + top) / 2, str(count), ha="center", va="center",
                color="white", fontsize=10, fontweight="bold")
    else:
        ax.text(x + width / 2 + 0.03, (bottom + top) / 2, str(count), ha="left",
                va="center", color="black", fontsize=9)
