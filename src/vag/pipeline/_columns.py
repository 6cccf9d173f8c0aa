"""`ColumnTable`: the result tables of `process_session` (motions, events) without pandas.

``vag process --no-report`` writes motions.csv and events.csv straight from these:
pandas, with the pyarrow it imports, takes ~0.3 s to import, more than everything else
the pipeline does besides detection. `ColumnTable.csv_text` writes the bytes pandas'
``to_csv`` wrote for the same columns (``float_format="%.9g"``, ``na_rep=""``, booleans
as ``true``/``false``; tests/pipeline/test_columns.py compares the two), and
`ColumnTable.to_frame` gives the pandas DataFrame of the Python API (`ProcessResult`),
with the dtypes it always had, only when someone asks for it.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

#: Float format of the CSV files (nine significant digits round-trip to ~1e-9).
FLOAT_FORMAT = "%.9g"
#: A field the csv writer quotes (the default dialect, minimal quoting); an empty field is
#: quoted only when it is a row's only one.
_QUOTED = re.compile(r'[,"\r\n]')
#: Rows of a table turned into CSV text at a time (`ColumnTable.csv_chunks`).
CSV_CHUNK_ROWS = 16_384


class ColumnTable:
    """Named columns of equal length, in order.

    Parameters
    ----------
    columns : mapping of str to np.ndarray or list
        Each column: a numpy array of float (NaN is an empty cell), integers, booleans
        (written ``true``/``false``) or strings, or a list of strings.
    missing : mapping of str to np.ndarray of bool, optional
        For integer columns with empty cells (pandas' nullable ``Int64``): True where
        the cell is empty (its value in `columns` is then ignored).
    """

    def __init__(self, columns: Mapping[str, Any],
                 missing: Mapping[str, np.ndarray] | None = None) -> None:
        self._columns = dict(columns)
        self._missing = {k: np.asarray(v, dtype=bool) for k, v in (missing or {}).items()}
        sizes = {len(v) for v in self._columns.values()}
        if len(sizes) > 1:
            raise ValueError(f"columns of unequal lengths {sorted(sizes)}")
        self._n = sizes.pop() if sizes else 0

    @property
    def columns(self) -> tuple[str, ...]:
        """The column names, in order."""
        return tuple(self._columns)

    def __len__(self) -> int:
        return self._n

    def __contains__(self, name: object) -> bool:
        return name in self._columns

    def __getitem__(self, name: str) -> Any:
        """The values of column `name` (see `missing` for its empty cells)."""
        return self._columns[name]

    def missing(self, name: str) -> np.ndarray | None:
        """Where the integer column `name` is empty; None for a column without a mask."""
        return self._missing.get(name)

    def select(self, names: Sequence[str]) -> ColumnTable:
        """The columns `names`, in that order."""
        return ColumnTable({k: self._columns[k] for k in names},
                           {k: v for k, v in self._missing.items() if k in names})

    def with_columns(self, columns: Mapping[str, Any],
                     missing: Mapping[str, np.ndarray] | None = None) -> ColumnTable:
        """Columns replaced or (after the others, in order) added; a replaced column
        loses its mask unless `missing` gives one."""
        kept = {k: v for k, v in self._missing.items() if k not in columns}
        return ColumnTable({**self._columns, **columns}, {**kept, **(missing or {})})

    def rows(self, keep: np.ndarray) -> ColumnTable:
        """The rows where the boolean mask `keep` is True."""
        keep = np.asarray(keep, dtype=bool)
        return ColumnTable(
            {k: (v[keep] if isinstance(v, np.ndarray)
                 else [x for x, kept in zip(v, keep.tolist(), strict=True) if kept])
             for k, v in self._columns.items()},
            {k: v[keep] for k, v in self._missing.items()})

    def row(self, i: int) -> dict[str, Any]:
        """Row `i` as {column: value}, the values as Python scalars (None where a
        masked integer cell is empty)."""
        out = {}
        for name, values in self._columns.items():
            mask = self._missing.get(name)
            value = values[i]
            out[name] = None if mask is not None and mask[i] else (
                value.item() if isinstance(value, np.generic) else value)
        return out

    def to_frame(self) -> pd.DataFrame:
        """The table as a pandas DataFrame (masked integer columns as ``Int64``)."""
        import pandas as pd

        data = {}
        for name, values in self._columns.items():
            mask = self._missing.get(name)
            if mask is not None:
                values = pd.arrays.IntegerArray(np.asarray(values, dtype=np.int64), mask.copy())
            data[name] = values
        return pd.DataFrame(data)

    def csv_text(self) -> str:
        """The table as CSV text: a header line, then one line per row, each ending in
        a newline; fields quoted only where they must be (Python's `csv` module)."""
        return "".join(self.csv_chunks())

    def csv_chunks(self, rows: int | None = None) -> Iterator[str]:
        """`csv_text` in pieces: the header line, then the lines of `rows` rows at a time
        (`CSV_CHUNK_ROWS`), so that a long session's fields never exist all at once."""
        rows = rows or CSV_CHUNK_ROWS
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(self.columns)
        yield buf.getvalue()
        for start in range(0, self._n, rows):
            part = slice(start, start + rows)
            yield _csv_lines([_cells(values[part], None if (m := self._missing.get(name))
                                     is None else m[part])
                              for name, values in self._columns.items()])


def _csv_lines(cells: list[Any]) -> str:
    """The CSV lines of columns of fields."""
    lines = zip(*cells, strict=True)
    if len(cells) > 1 and not any(_QUOTED.search("".join(column)) for column in cells):
        # what the writer would write (no field to quote), four times faster
        return "".join(f"{','.join(line)}\n" for line in lines)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(lines)
    return buf.getvalue()


def _cells(values: Any, missing: np.ndarray | None) -> Iterator[str] | list[str]:
    """One column's CSV fields."""
    array = np.asarray(values) if isinstance(values, np.ndarray) else None
    kind = array.dtype.kind if array is not None else "O"
    if kind == "b":
        return ["true" if v else "false" for v in array.tolist()]
    if kind == "f":
        return ["" if math.isnan(v) else FLOAT_FORMAT % v for v in array.tolist()]
    if kind in "iu":
        text = [str(v) for v in array.tolist()]
        if missing is not None:
            text = ["" if m else t for t, m in zip(text, missing.tolist(), strict=True)]
        return text
    return [_text(v) for v in (array.tolist() if array is not None else values)]


def _text(value: Any) -> str:
    """A cell of a column of words: empty for None or NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return str(value)
