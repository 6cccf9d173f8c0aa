"""Reading motions.csv and events.csv back into a `ColumnTable`, without pandas.

The report of `vag process` reads the tables the processing has just written: pandas
(with the pyarrow it imports, ~0.35 s) would cost more than drawing a figure. The
columns come out as ``pandas.read_csv(path, keep_default_na=False, na_values=[""])``
typed them, so the report prints what it printed: integers (float with NaN where a
cell is empty), floats (``inf`` included, not ``nan``), booleans (``True``/``true``/
``TRUE`` and the same for false; with an empty cell, an object column of bools and
NaN), words (NaN for an empty cell); an all-empty column is float NaN and a table
without rows has object columns.

The file is parsed `CHUNK_ROWS` rows at a time and each chunk's columns are typed as they
come; only the cells of columns that are not numbers stay as strings (a repeated word is
one string), so a table of 200 000 events costs its arrays, not millions of strings. The
cells of a numeric column are read again from the file when they are asked for.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vag.pipeline._columns import ColumnTable

_TRUE = frozenset({"True", "TRUE", "true"})
_FALSE = frozenset({"False", "FALSE", "false"})
_BOOL_WORDS = _TRUE | _FALSE

#: Rows parsed and typed at a time (tests make it small to put boundaries everywhere).
CHUNK_ROWS = 8192
#: Distinct words a column keeps one copy of.
_WORD_CACHE = 4096


class CsvError(ValueError):
    """The file is not a CSV table (unterminated quote, a row wider than the header)."""


class EmptyCsvError(CsvError):
    """The file holds no header line."""


def read_csv_table(path: Path) -> tuple[ColumnTable, Mapping[str, list[str]]]:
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
    try:  # newlines translated, as `read_text` did: a quoted "\r" reads as "\n"
        with path.open(encoding="utf-8") as handle:
            header, chunks = _read_chunks(csv.reader(handle, strict=True))
    except (csv.Error, UnicodeDecodeError, _TooWide):
        _raise_first_error(path)
        raise CsvError("the file changed while it was read") from None
    columns = {name: i for i, name in enumerate(header)}  # a repeated name: its last
    typed, kept = {}, {}
    for name, i in columns.items():
        parts = [chunk[i] for chunk in chunks]
        cells = _cells_of(parts)
        if cells is None and _needs_cells(parts):
            cells = _reread(path, i)
        typed[name] = _combine(parts, cells)
        if cells is not None:
            kept[i] = cells
    return ColumnTable(typed), _Cells(path, columns, kept)


class _TooWide(Exception):
    """A row wider than the header (`_raise_first_error` says which)."""


@dataclass(frozen=True, slots=True)
class _Part:
    """One chunk of one column: its counts, and its cells typed the ways they can be."""

    size: int
    present: int             # cells that are not ""
    is_int: bool             # every present cell an int (no "_")
    is_bool: bool            # every present cell a word of _TRUE or _FALSE
    is_float: bool           # every cell a number or "" (``nan`` is a word)
    ints: np.ndarray | None = None     # all ints, none missing, within int64
    floats: np.ndarray | None = None   # NaN where missing (not kept for `ints`)
    negative_zeros: tuple[int, ...] = ()   # where an int cell is "-0": -0.0 as a float
    cells: list[str] | None = None     # kept when not numbers (or ints beyond int64)

    def as_floats(self) -> np.ndarray:
        if self.floats is not None:
            return self.floats
        if self.ints is None:
            return np.array([float(c) for c in self.cells])
        floats = self.ints.astype(float)
        floats[list(self.negative_zeros)] = -0.0
        return floats


def _read_chunks(reader: Iterator[list[str]]) -> tuple[list[str], list[list[_Part]]]:
    """The header, and each chunk of `CHUNK_ROWS` rows typed column by column."""
    rows = filter(None, reader)  # not the blank lines
    header = next(rows, None)
    if header is None:
        raise EmptyCsvError("no columns to parse from file")
    width = len(header)
    words: list[dict[str, str]] = [{} for _ in range(width)]
    chunks: list[list[_Part]] = []
    while (chunk := list(itertools.islice(rows, CHUNK_ROWS))) or not chunks:
        lengths = set(map(len, chunk))
        if lengths and max(lengths) > width:
            raise _TooWide
        short = bool(lengths) and min(lengths) < width
        chunks.append([_part([row[i] if i < len(row) else "" for row in chunk] if short
                             else [row[i] for row in chunk], words[i])
                       for i in range(width)])
    return header, chunks


def _part(cells: list[str], words: dict[str, str]) -> _Part:
    """One chunk of a column, typed by each test of the whole-column rule (`_combine`)."""
    present = [c for c in cells if c != ""]
    size, count = len(cells), len(present)
    try:
        ints = [int(c) for c in present]
    except ValueError:
        ints = None
    if ints is not None and "_" not in "".join(present):
        if count < size:
            floats = np.array([float(c) if c else np.nan for c in cells])
            return _Part(size, count, True, not present, True, floats=floats)
        try:
            array = np.array(ints, dtype=np.int64)
        except OverflowError:  # raised, as before, only if the whole column is ints
            return _Part(size, count, True, False, True, cells=cells)
        zeros = tuple(k for k in np.flatnonzero(array == 0).tolist() if "-" in cells[k])
        return _Part(size, count, True, False, True, ints=array, negative_zeros=zeros)
    is_bool = all(c in _BOOL_WORDS for c in present)
    floats = None if is_bool else _floats(cells)
    if floats is not None:
        return _Part(size, count, False, False, True, floats=floats)
    if len(words) < _WORD_CACHE:
        cells = [words.setdefault(c, c) for c in cells]
    else:
        cells = [words.get(c, c) for c in cells]
    return _Part(size, count, False, is_bool, False, cells=cells)


def _cells_of(parts: list[_Part]) -> list[str] | None:
    """The column's cells as its chunks kept them, or None when one kept only numbers."""
    if any(p.cells is None and p.present for p in parts):
        return None
    if len(parts) == 1 and parts[0].cells is not None:
        return parts[0].cells
    return [c for p in parts for c in (p.cells if p.cells is not None else [""] * p.size)]


def _needs_cells(parts: list[_Part]) -> bool:
    """Whether `_combine` types the column from its cells: words, or ints beyond int64."""
    if all(p.is_int for p in parts):
        return all(p.present == p.size for p in parts) and any(p.ints is None for p in parts)
    return not all(p.is_float for p in parts)


def _combine(parts: list[_Part], cells: list[str] | None) -> np.ndarray:
    """The column typed as pandas types it whole, from its chunks (and its cells when
    `_needs_cells`): the same dtype and values as typing it whole."""
    size = sum(p.size for p in parts)
    present = sum(p.present for p in parts)
    if not size:
        return np.array([], dtype=object)
    if not present:
        return np.full(size, np.nan)
    missing = present < size
    if all(p.is_int for p in parts):
        if missing:
            return np.concatenate([p.as_floats() for p in parts])
        if any(p.ints is None for p in parts):
            return np.array([int(c) for c in cells], dtype=np.int64)
        return np.concatenate([p.ints for p in parts])
    if all(p.is_bool for p in parts):
        if not missing:
            return np.array([c in _TRUE for c in cells], dtype=bool)
        return np.array([(c in _TRUE) if c else np.nan for c in cells], dtype=object)
    if all(p.is_float for p in parts):
        return np.concatenate([p.as_floats() for p in parts])
    return np.array([c if c else np.nan for c in cells], dtype=object)


class _Cells(Mapping[str, list[str]]):
    """Each column's cells as written: kept for words, read again for numbers."""

    def __init__(self, path: Path, columns: dict[str, int], kept: dict[int, list[str]]):
        self._path, self._columns, self._kept = path, columns, kept

    def __getitem__(self, name: str) -> list[str]:
        i = self._columns[name]
        if i not in self._kept:
            self._kept[i] = _reread(self._path, i)
        return self._kept[i]

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)


def _reread(path: Path, i: int) -> list[str]:
    """Column `i`'s cells read again from `path` ("" for a short row)."""
    with path.open(encoding="utf-8") as handle:
        rows = (row for row in csv.reader(handle, strict=True) if row)
        next(rows)
        return [row[i] if i < len(row) else "" for row in rows]


def _raise_first_error(path: Path) -> None:
    """Raise the error of reading the whole file at once, as the reader did before it
    read in chunks: a decoding error, else a CSV error, else the first row wider than
    the header."""
    text = path.read_text(encoding="utf-8")
    wide = None
    try:
        rows = (row for row in csv.reader(io.StringIO(text, newline=""), strict=True)
                if row)
        width = len(next(rows, []))
        for number, row in enumerate(rows, start=2):
            if wide is None and len(row) > width:
                wide = CsvError(f"expected {width} fields in line {number}, saw {len(row)}")
    except csv.Error as exc:
        raise CsvError(str(exc)) from None
    if wide is not None:
        raise wide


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
