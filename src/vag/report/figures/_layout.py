"""Constrained layout that stops after its first pass when that pass moved no tick.

Matplotlib's constrained layout measures every axes' decorations (tick labels, axis
labels, titles, legends outside the axes), solves the margins and moves the axes, twice:
the second pass is there because moving the axes can change their ticks (a locator picks
more or fewer ticks on a longer axis), and with them the labels' extents. When the first
pass leaves every tick where it was, the second one measures the same labels and finds
the same margins (to a pixel: an x tick label that overhangs the axes' end overhangs by
what its distance to the end scaled with the axes), so it is skipped here. A fixed-aspect
axes draws in a box of its own inside its layout box, whose shape changes as the layout
box moves, and its decorations with it: the second pass is skipped only when that box
moved by at most `INSET_TOLERANCE_PX` (from a good start, `new_figure(start=)`; from
matplotlib's default start it moves by 1-36 px). Otherwise the second pass runs as in
matplotlib. One pass is ~10-15 % of the drawing time of the report's figures.

The passes are matplotlib's own (`matplotlib._constrained_layout`); a matplotlib without
them, or whose functions take other arguments, gets its plain constrained layout.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine

try:
    from matplotlib import _api
    from matplotlib import _constrained_layout as _cl

    _PASS = (_cl.make_layoutgrids, _cl.make_layout_margins, _cl.make_margin_suptitles,
             _cl.match_submerged_margins, _cl.check_no_collapsed_axes, _cl.reposition_axes,
             _cl.reset_margins)
except (ImportError, AttributeError):  # another matplotlib's internals
    _cl = None

#: A fixed-aspect axes' drawn box may move this much (px) in the first pass and the
#: second pass still be skipped: its decorations move with it, by as much.
INSET_TOLERANCE_PX = 0.5

#: matplotlib's warning when the margins leave the axes no room.
_COLLAPSED = ("constrained_layout not applied because axes sizes collapsed to zero.  Try "
              "making figure larger or Axes decorations smaller.")


class QuickConstrainedLayout(ConstrainedLayoutEngine):
    """`ConstrainedLayoutEngine` whose second pass runs only when the first moved ticks.

    Same parameters (`h_pad`, `w_pad`, `hspace`, `wspace`, `rect`, from the rcParams by
    default); `compress` is not supported (the report's figures do not use it).
    """

    def execute(self, fig: Figure):
        if _cl is None:
            return super().execute(fig)
        width, height = fig.get_size_inches()
        p = self._params
        try:
            return constrained_layout(fig, h_pad=p["h_pad"] / height, w_pad=p["w_pad"] / width,
                                      hspace=p["hspace"], wspace=p["wspace"], rect=p["rect"])
        except (AttributeError, KeyError, TypeError):
            # private functions of another matplotlib that take other arguments: its own
            # layout, which starts from the figure's margins as they were set
            return super().execute(fig)


def constrained_layout(fig: Figure, *, h_pad: float, w_pad: float, hspace: float | None,
                       wspace: float | None, rect=(0, 0, 1, 1)):
    """matplotlib's `do_constrained_layout` (without `compress` and subfigure titles'
    special cases), its second pass only when the first changed the `layout_state`.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    h_pad, w_pad : float
        Padding around the axes' decorations, fractions of the figure's height / width.
    hspace, wspace : float or None
        Space between the axes, fractions of the figure.
    rect : tuple of 4 float
        (left, bottom, width, height) of the area laid out, figure fractions.
    """
    renderer = fig._get_renderer()
    grids = _cl.make_layoutgrids(fig, None, rect=rect)
    if not grids["hasgrids"]:
        return None
    pads = {"h_pad": h_pad, "w_pad": w_pad}
    for _ in range(2):
        before = layout_state(fig)
        _cl.make_layout_margins(grids, fig, renderer, **pads, hspace=hspace, wspace=wspace)
        _cl.make_margin_suptitles(grids, fig, renderer, **pads)
        _cl.match_submerged_margins(grids, fig)
        grids[fig].update_variables()
        if not _cl.check_no_collapsed_axes(grids, fig):
            _api.warn_external(_COLLAPSED)
            _cl.reset_margins(grids, fig)
            return grids
        _cl.reposition_axes(grids, fig, renderer, **pads, hspace=hspace, wspace=wspace)
        suptitle = fig._suptitle
        if suptitle is not None and suptitle.get_in_layout() and suptitle._autopos:
            suptitle.set_position((suptitle.get_position()[0],
                                   grids[fig].get_inner_bbox().y1 + h_pad))
            suptitle.set_verticalalignment("bottom")
        _cl.reset_margins(grids, fig)
        if same_state(before, layout_state(fig)):
            break
    return grids


def layout_state(fig: Figure) -> tuple[list[tuple[float, ...]], np.ndarray]:
    """What the margins depend on besides the texts: the major and minor tick locations of
    every axis of `fig` (child axes included) as their locators place them at the axes'
    current sizes, and how far each fixed-aspect axes' drawn box lies inside its layout
    box, px ((left, bottom, right, top) per axes, in `fig.axes` order)."""
    ticks = []
    stack = list(fig.axes)
    while stack:
        ax = stack.pop()
        stack.extend(ax.child_axes)
        for axis in ax._axis_map.values():
            ticks.append(tuple(axis.get_majorticklocs()))
            ticks.append(tuple(axis.get_minorticklocs()))
    insets = []
    for ax in fig.axes:
        if ax.get_aspect() != "auto":
            ax.apply_aspect()  # as drawing does: the box fitted to the aspect
            outer, inner = ax.get_position(original=True), ax.get_position(original=False)
            insets.append(np.subtract(inner.extents, outer.extents))
    size = fig.get_size_inches() * fig.dpi
    return ticks, np.array(insets).reshape(-1, 4) * np.tile(size, 2)


def same_state(a, b) -> bool:
    """The same ticks, and each drawn box within `INSET_TOLERANCE_PX` of where it was."""
    return a[0] == b[0] and a[1].shape == b[1].shape and bool(
        np.all(np.abs(a[1] - b[1]) <= INSET_TOLERANCE_PX))
