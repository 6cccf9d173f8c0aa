"""Constrained layout that stops after its first pass when that pass moved no tick.

Matplotlib's constrained layout measures every axes' decorations (tick labels, axis
labels, titles, legends outside the axes), solves the margins and moves the axes, twice:
the second pass is there because moving the axes can change their ticks (a locator picks
more or fewer ticks on a longer axis), and with them the labels' extents. When the first
pass leaves every tick where it was, the second one measures the same labels and finds
the same margins (to a pixel: an x tick label that overhangs the axes' end overhangs by
what its distance to the end scaled with the axes), so it is skipped here; otherwise, and
always for a figure with a fixed-aspect axes, it runs as in matplotlib. One pass is
~10-15 % of the drawing time of the report's Figures 1 and 3. The passes are matplotlib's own (`matplotlib._constrained_layout`); a
matplotlib without them gets its plain constrained layout.
"""

from __future__ import annotations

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
        return constrained_layout(fig, h_pad=p["h_pad"] / height, w_pad=p["w_pad"] / width,
                                  hspace=p["hspace"], wspace=p["wspace"], rect=p["rect"])


def constrained_layout(fig: Figure, *, h_pad: float, w_pad: float, hspace: float | None,
                       wspace: float | None, rect=(0, 0, 1, 1)):
    """matplotlib's `do_constrained_layout` (without `compress` and subfigure titles'
    special cases), its second pass only when the first changed a tick location.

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
    # A fixed-aspect axes draws in a box of its own inside its layout box, whose shape
    # changes as the layout box moves: its decorations move with it (by 6-16 px on the
    # report's Figure 2), so the second pass always runs.
    fixed_aspect = any(ax.get_aspect() != "auto" for ax in fig.axes)
    for _ in range(2):
        ticks = tick_locations(fig)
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
        if fixed_aspect or tick_locations(fig) != ticks:
            continue
        break
    return grids


def tick_locations(fig: Figure) -> list[tuple[float, ...]]:
    """Major and minor tick locations of every axis of `fig` (child axes included), as
    their locators place them at the axes' current sizes."""
    locs = []
    stack = list(fig.axes)
    while stack:
        ax = stack.pop()
        stack.extend(ax.child_axes)
        for axis in ax._axis_map.values():
            locs.append(tuple(axis.get_majorticklocs()))
            locs.append(tuple(axis.get_minorticklocs()))
    return locs
