"""HTML rendering: Jinja2 templates shipped in the package, autoescaped, self-contained.

Figures are embedded as base64 PNG (no external file, no JavaScript), the CSS is inlined
by ``base.html``, and a Content-Security-Policy forbids the page any network request, so
a report opened from a USB stick or mailed as one file looks the same everywhere.
"""

from __future__ import annotations

import base64
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jinja2
import numpy as np
from matplotlib.figure import Figure

from vag import __version__
from vag.report.figures._style import figure_rgb, png_bytes


@dataclass(frozen=True)
class RenderedFigure:
    """A figure ready for the page and for its own PNG file.

    Attributes
    ----------
    key : str
        Anchor and file stem, e.g. ``"fig1_session"``.
    number : str
        Figure number as printed (``"1"``, ``"7"``).
    title : str
        Short bold title of the caption.
    caption : str
        The caption's sentences (plain text; escaped when rendered).
    png : bytes
        The PNG file at the configured dpi.
    html_png : bytes
        The PNG embedded in the page (capped in width).
    width_px, height_px : int
        Pixel size of `html_png`.
    """

    key: str
    number: str
    title: str
    caption: str
    png: bytes
    html_png: bytes
    width_px: int
    height_px: int

    @property
    def file_name(self) -> str:
        """Name of the figure's PNG file in ``figures/``."""
        return f"{self.key}.png"

    @property
    def data_uri(self) -> str:
        """The embedded PNG as a ``data:`` URI."""
        return "data:image/png;base64," + base64.b64encode(self.html_png).decode("ascii")


def render_figure(fig: Figure, *, key: str, number: str, title: str, caption: str,
                  dpi: int, max_width_px: int) -> RenderedFigure:
    """Save `fig` as PNG for the file and (capped to `max_width_px`) for the page.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    key, number, title, caption : str
        See `RenderedFigure`.
    dpi : int
        Resolution of the PNG file, dots per inch.
    max_width_px : int
        Largest width of the embedded image, px; a wider one is scaled down to it.

    Returns
    -------
    RenderedFigure
    """
    rgb = figure_rgb(fig, dpi=dpi)  # drawn once: both files come from these pixels
    png = png_bytes(rgb, dpi=dpi)
    html_png = _capped(rgb, max_width_px, dpi=dpi) or png
    width, height = _png_size(html_png)
    return RenderedFigure(key=key, number=number, title=title, caption=caption, png=png,
                          html_png=html_png, width_px=width, height_px=height)


def _capped(rgb: np.ndarray, max_width_px: int, *, dpi: float) -> bytes | None:
    """The pixels scaled down (bicubic) to at most `max_width_px` wide, as PNG; None if
    they are narrower already.

    Resampling the rendered image is several times faster than drawing the figure again
    at a lower dpi, and looks the same at these sizes. Bicubic rather than Lanczos: ~25 %
    faster (1050 -> 1000 px), and on the report's figures within 29 of 255 levels of
    Lanczos' pixels (0.03-0.09 % of them by more than 16).
    """
    from PIL import Image

    height, width = rgb.shape[:2]
    if width <= max_width_px:
        return None
    size = (max_width_px, max(1, round(height * max_width_px / width)))
    small = Image.fromarray(rgb).resize(size, Image.Resampling.BICUBIC)
    return png_bytes(np.asarray(small), dpi=dpi)


def _png_size(png: bytes) -> tuple[int, int]:
    # The IHDR chunk follows the 8-byte signature: length, type, then width and height.
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


_ENV: jinja2.Environment | None = None


def environment() -> jinja2.Environment:
    """The Jinja2 environment of the package templates (autoescape on for everything)."""
    global _ENV
    if _ENV is None:
        _ENV = jinja2.Environment(
            loader=jinja2.PackageLoader("vag.report", "templates"),
            autoescape=True,
            undefined=jinja2.StrictUndefined,
            trim_blocks=True,
            lstrip_blocks=True,
            keep_trailing_newline=True,
        )
        _ENV.filters["fmt"] = fmt
    return _ENV


def render(template: str, **context: Any) -> str:
    """Render one of the package templates with `context` (values are escaped)."""
    return environment().get_template(template).render(vag_version=__version__, **context)


def fmt(value: Any, digits: int = 4) -> str:
    """A table cell: '-' for missing, yes/no for booleans, `digits` significant digits.

    A number of more than `digits` digits before the point is rounded to an integer
    (``20000``) rather than written as ``2e+04``.
    """
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        if math.isfinite(value) and abs(value) >= 10 ** digits:
            return f"{value:.0f}"  # 20000, not 2e+04
        return f"{value:.{digits}g}"
    if hasattr(value, "item") and not isinstance(value, str | bytes):
        return fmt(value.item(), digits)
    if isinstance(value, list | tuple):
        return ", ".join(fmt(v, digits) for v in value)
    if isinstance(value, Mapping):
        return "; ".join(f"{k} = {fmt(v, digits)}" for k, v in value.items())
    return str(value)


@dataclass(frozen=True)
class Link:
    """A table cell that links to another page (a relative path in the same folder tree)."""

    text: str
    href: str


@dataclass(frozen=True)
class Table:
    """A table for the page: a header row and rows of already formatted cells.

    A header may hold a line break (``"start\\ns"``): the lines after the first (the unit)
    are set on lines of their own, in the normal weight.
    """

    columns: Sequence[str]
    rows: Sequence[Sequence[str | Link]]
    numeric: Sequence[bool] = ()
    #: Per row, a CSS class ("" for none), e.g. ``"excluded"`` (struck through).
    row_classes: Sequence[str] = ()


def key_value_table(items: Iterable[tuple[str, Any]], *, digits: int = 4) -> Table:
    """A two-column table of (name, value) pairs."""
    return Table(("", ""), [(name, fmt(value, digits)) for name, value in items])


def config_table(config: Any) -> Table:
    """The effective configuration as a (dotted key, value) table."""
    return Table(("key", "value"), [(k, fmt(v)) for k, v in flatten(config.to_dict())])


def frame_table(frame, *, columns: Sequence[str] | None = None, digits: int = 4) -> Table:
    """A table of the rows of a pandas DataFrame (selected `columns`, in order)."""
    columns = [c for c in (columns or list(frame.columns)) if c in frame.columns]
    rows = [[fmt(_plain(v), digits) for v in record]
            for record in frame[columns].itertuples(index=False, name=None)]
    numeric = [frame[c].dtype.kind in "iuf" for c in columns]
    return Table(columns, rows, numeric)


def column_table(table, *, columns: Sequence[str] | None = None, digits: int = 4) -> Table:
    """A table of the rows of a `vag.pipeline._columns.ColumnTable` (selected `columns`,
    in order), formatted as `frame_table` formats a DataFrame of the same columns."""
    columns = [c for c in (columns or list(table.columns)) if c in table]
    values = [np.asarray(table[c]) for c in columns]
    rows = [[fmt(_plain(v), digits) for v in record]
            for record in zip(*(v.tolist() for v in values), strict=True)] if values else \
        [[] for _ in range(len(table))]
    numeric = [v.dtype.kind in "iuf" for v in values]
    return Table(columns, rows, numeric)


def _plain(value: Any) -> Any:
    if type(value).__name__ in ("NAType", "NaTType"):  # pandas' missing values
        return None
    if hasattr(value, "item") and not isinstance(value, str | bytes):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def flatten(data: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Nested mappings as (dotted.key, value) pairs in key order."""
    items: list[tuple[str, Any]] = []
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            items += flatten(value, prefix=f"{name}.")
        else:
            items.append((name, value))
    return items
