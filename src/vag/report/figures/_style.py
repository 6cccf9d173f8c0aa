"""Shared look of the report figures: palette, fonts, sizes, PNG export.

Figures are built on `matplotlib.figure.Figure` directly, never through pyplot: no global
figure registry, nothing to close, no backend to select, and safe in worker processes.
The Agg canvas that `Figure.savefig` uses needs no display.
"""

from __future__ import annotations

import contextlib
import struct
import zlib
from collections.abc import Iterator

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure

from vag.report.figures._layout import QuickConstrainedLayout

#: Okabe & Ito (2008), "Color Universal Design": distinguishable with every common
#: colour-vision deficiency and in greyscale when paired with distinct markers.
OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "purple": "#CC79A7",
    "grey": "#999999",
}

#: Roles of the palette in every figure, so a colour means the same thing throughout.
COLORS = {
    "signal": OKABE_ITO["black"],
    "angle": OKABE_ITO["blue"],
    "upward": OKABE_ITO["sky_blue"],
    "burst": OKABE_ITO["vermillion"],
    "crepitus": OKABE_ITO["vermillion"],
    "no_crepitus": OKABE_ITO["blue"],
    "model": OKABE_ITO["green"],
    "estimate": OKABE_ITO["purple"],
    "muted": OKABE_ITO["grey"],
}

#: Double-column width of a journal page, inches.
FULL_WIDTH_IN = 7.0
#: Smallest font at the saved size, points (legible at 100 % on screen and in print).
MIN_FONT_PT = 9.0

_RC = {
    "font.size": 10.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 10.0,
    "xtick.labelsize": 9.0,
    "ytick.labelsize": 9.0,
    "legend.fontsize": 9.0,
    "figure.titlesize": 11.0,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.linewidth": 0.8,
    "lines.linewidth": 1.2,
    "legend.frameon": False,
    "font.family": "DejaVu Sans",
    "mathtext.fontset": "dejavusans",
    "svg.fonttype": "none",
    "figure.dpi": 100.0,
}


@contextlib.contextmanager
def report_style() -> Iterator[None]:
    """Apply the report's rcParams while figures are built (restored afterwards)."""
    with mpl.rc_context(_RC):
        yield


def new_figure(width_in: float, height_in: float, *,
               start: dict[str, float] | None = None) -> Figure:
    """A figure of the given size, with constrained layout (`QuickConstrainedLayout`),
    outside pyplot.

    `start`: `SubplotParams` (``left``, ``right``, ``bottom``, ``top``, ``wspace``,
    ``hspace``) where the layout starts from, e.g. where it ends on a typical session:
    from there its first pass may be the last (see `QuickConstrainedLayout`). The result
    does not depend on it beyond a pixel.
    """
    fig = Figure(figsize=(width_in, height_in), layout=QuickConstrainedLayout())
    if start is not None:  # (the constructor's subplotpars= is reset by its clear())
        fig.subplotpars.update(**start)
    return fig


#: zlib level of the PNG files: level 1 encodes these line plots in about a third of the
#: time of level 6, for files 5-10 % larger (the pixels are the same).
PNG_COMPRESS_LEVEL = 1


def figure_rgb(fig: Figure, *, dpi: float) -> np.ndarray:
    """The figure rendered once by Agg at `dpi`, on white: RGB pixels [shape=(h, w, 3), uint8].

    The same pixels as ``fig.savefig(format="png", facecolor="white")`` (which lays the
    figure out in a draw of its own before the one it saves); the figure is opaque, so
    the alpha channel is dropped.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    with report_style():
        face, old_dpi = fig.get_facecolor(), fig.dpi
        fig.set_facecolor("white")
        fig.set_dpi(dpi)
        try:
            canvas = FigureCanvasAgg(fig)
            canvas.draw()
            rgb = np.array(np.asarray(canvas.buffer_rgba())[..., :3])
        finally:
            fig.set_facecolor(face)
            fig.set_dpi(old_dpi)
    return rgb


def png_bytes(rgb: np.ndarray, *, dpi: float) -> bytes:
    """RGB pixels as a PNG file at `dpi`, without time-dependent metadata.

    Written here rather than by PIL: every row unfiltered (PNG filter type 0) and deflated
    at `PNG_COMPRESS_LEVEL`. On these figures (flat white with thin lines) that is 2-3x
    faster than PIL's adaptive per-row filters, for files at most ~8 % larger; the
    pixels are the same (PNG is lossless), and any PNG reader reads it.

    Parameters
    ----------
    rgb : np.ndarray [shape=(h, w, 3), uint8]
    dpi : float
        Recorded in the ``pHYs`` chunk (pixels per metre, rounded as PIL rounds them).
    """
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    height, width = rgb.shape[:2]
    if rgb.ndim != 3 or rgb.shape[2] != 3 or not height or not width:
        raise ValueError(f"expected RGB pixels of shape (h, w, 3), got {rgb.shape}")
    rows = np.zeros((height, 1 + 3 * width), dtype=np.uint8)  # a 0 (no filter) per row
    rows[:, 1:] = rgb.reshape(height, 3 * width)
    ppm = int(dpi / 0.0254 + 0.5)
    return b"".join((
        b"\x89PNG\r\n\x1a\n",
        _png_chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)),
        _png_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)),
        _png_chunk(b"IDAT", zlib.compress(rows, PNG_COMPRESS_LEVEL)),
        _png_chunk(b"IEND", b""),
    ))


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data, CRC-32 of type and data."""
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind))))


def figure_png(fig: Figure, *, dpi: float) -> bytes:
    """The figure as PNG bytes at `dpi`, without time-dependent metadata.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    dpi : float
        Dots per inch of the saved image.

    Returns
    -------
    bytes
        A PNG file (RGB); identical bytes for identical figures (no timestamp is written).
    """
    return png_bytes(figure_rgb(fig, dpi=dpi), dpi=dpi)


def note_axes(ax, text: str) -> None:
    """Replace an empty axes' content by a centred sentence saying why it is empty."""
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_visible(False)
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            color=COLORS["signal"], wrap=True, fontsize=10)
