"""Reading motions.csv and events.csv back into a `ColumnTable`, without pandas.

The report of `vag process` reads the tables the processing has just written: pandas
(with the pyarrow it imports, ~0.35 s) would cost more than drawing a figure. The
columns come out as ``pandas.read_csv(path, keep_default_na=False, na_values=[""])``
typed them, so the report prints what it printed: integers (float with NaN where a
cell is empty), floats (``inf`` included, not ``nan``), booleans (``True``/``true``/
``TRUE`` and the same for false; with an empty cell, an object column of bools and
NaN), words (NaN for an empty cell); an all-empty column is float NaN and a table
without rows has object columns.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from vag.pipeline._columns import ColumnTable

_TRUE = frozenset({"True", "TRUE", "true"})
_FALSE = frozenset({"False", "FALSE", "false"})


class CsvError(ValueError):
    """The file is not a CSV table (unterminated quote, a row wider than the header)."""


class EmptyCsvError(CsvError):
    """The file holds no header line."""


def read_csv_table(path: Path) -> tuple[ColumnTable, dict[str, list[str]]]:
    """The table of the CSV file `path`, and each column's cells as written.

    Raises
    ------
    FileNotFoundError, OSError, UnicodeDecodeError
        When the file cannot be read as UTF-8 text.
    EmptyCsvError
        When it holds no header line.
    CsvError
        When it is not a CSV table.
    """
    text = path.read_text(encoding="utf-8")
    try:
        rows = [row for row in csv.reader(io.StringIO(text, newline=""), strict=True)
                if row]
    except csv.Error as exc:
        raise CsvError(str(exc)) from None
    if not rows:
        raise EmptyCsvError("no columns to parse from file")
    header, body = rows[0], rows[1:]
    width = len(header)
    for number, row in enumerate(body, start=2):
        if len(row) > width:
            raise CsvError(f"expected {width} fields in line {number}, saw {len(row)}")
    cells = {name: [row[i] if i < len(row) else "" for row in body]
             for i, name in enumerate(header)}
    return ColumnTable({name: _typed(values) for name, values in cells.items()}), cells


def _typed(cells: list[str]) -> np.ndarray:
    """One column's cells as pandas' reader types them ("" is a missing cell)."""
    if not cells:
        return np.array([], dtype=object)
    present = [c for c in cells if c != ""]
    if not present:
        return np.full(len(cells), np.nan)
    missing = len(present) < len(cells)
    try:
        ints = [int(c) for c in present]
    except ValueError:
        ints = None
    if ints is not None and "_" not in "".join(present):
        if not missing:
            return np.array(ints, dtype=np.int64)
        return np.array([float(c) if c else np.nan for c in cells])
    if all(c in _TRUE or c in _FALSE for c in present):
        if not missing:
            return np.array([c in _TRUE for c in cells], dtype=bool)
        return np.array([(c in _TRUE) if c else np.nan for c in cells], dtype=object)
    floats = _floats(cells)
    if floats is not None:
        return floats
    return np.array([c if c else np.nan for c in cells], dtype=object)


def _floats(cells: list[str]) -> np.ndarray | None:
    """The cells as floats, or None when one is not a number (``nan`` is a word)."""
    values = []
    for c in cells:
        if not c:
            values.append(math.nan)
            continue
        if "_" in c:
            return None
        try:
            value = float(c)
        except ValueError:
            return None
        if math.isnan(value):
            return None
        values.append(value)
    return np.array(values, dtype=float)
