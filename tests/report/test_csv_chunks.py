"""report/_csv.py reads in chunks of rows: the same table, cells and errors as reading the
whole file at once (the reader of 342b251, kept here as the oracle), wherever the chunk
boundaries fall."""

import csv
import io
import math
import random
import tracemalloc

import numpy as np
import pytest

from vag.report import _csv
from vag.report._csv import CsvError, EmptyCsvError, read_csv_table

# --- the oracle: read_csv_table as it was at 342b251, reading the whole file at once ---

def _old_read(path):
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
    return {name: _old_typed(values) for name, values in cells.items()}, cells


def _old_typed(cells):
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
    if all(c in _csv._TRUE or c in _csv._FALSE for c in present):
        if not missing:
            return np.array([c in _csv._TRUE for c in cells], dtype=bool)
        return np.array([(c in _csv._TRUE) if c else np.nan for c in cells], dtype=object)
    floats = _old_floats(cells)
    if floats is not None:
        return floats
    return np.array([c if c else np.nan for c in cells], dtype=object)


def _old_floats(cells):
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


def _outcome(read, path):
    """(table, cells) or the (type, message) of the error."""
    try:
        table, cells = read(path)
    except Exception as exc:
        return type(exc), str(exc)
    return ({name: table[name] for name in table.columns} if hasattr(table, "columns")
            else table), {name: list(cells[name]) for name in cells}


def _same_value(got, expected):
    if type(got) is not type(expected):
        return False
    if isinstance(got, float):
        if math.isnan(got) or math.isnan(expected):
            return math.isnan(got) and math.isnan(expected)
        return got == expected and math.copysign(1, got) == math.copysign(1, expected)
    return got == expected


def _assert_same(path):
    new, old = _outcome(read_csv_table, path), _outcome(_old_read, path)
    if isinstance(old[0], type):
        assert new == old
        return
    (table, cells), (old_table, old_cells) = new, old
    assert list(table) == list(old_table)
    assert cells == old_cells and list(cells) == list(old_cells)
    for name, expected in old_table.items():
        got = table[name]
        assert got.dtype == expected.dtype, name
        assert got.shape == expected.shape, name
        assert all(_same_value(g, e) for g, e in zip(got.tolist(), expected.tolist(),
                                                     strict=True)), name


# --- random tables whose columns change kind from one block of rows to the next ---

KINDS = {
    "int": ["1", "-3", "+7", " 2", "007", "0", "-0", "9007199254740993",
            "-9223372036854775808", "9223372036854775807"],
    "big": ["99999999999999999999", "-18446744073709551617"],
    "float": ["2.5", "-0.0", "inf", "-inf", "1e3", "5e-324", "0.1", "1e400"],
    "bool": ["True", "false", "TRUE", "False", "true", "FALSE"],
    "word": ["x", "nan", "NaN", "a b", "1_000", "line\nbreak", 'say "hi"', "a,b", "-",
             "True ", "\r"],
    "empty": [""],
}


def _random_table(rng, *, rows, width, block):
    header = [f"c{i}" for i in range(width)]
    # each column draws a kind per block of rows, with empty cells now and then
    plans = [[rng.choice(list(KINDS)) for _ in range(rows // block + 1)] for _ in header]
    lines = [header]
    for r in range(rows):
        row = []
        for plan in plans:
            kind = plan[r // block]
            row.append("" if rng.random() < 0.1 else rng.choice(KINDS[kind]))
        if rng.random() < 0.08:
            row = row[:rng.randrange(1, width + 1)]   # shorter than the header
        lines.append(row)
        if rng.random() < 0.05:
            lines.append([])                          # a blank line
    if rng.random() < 0.3:   # a word only in the last row
        lines[-1] = ["last word"] * len(lines[-1])
    out = io.StringIO(newline="")
    writer = csv.writer(out, lineterminator=rng.choice(["\n", "\r\n"]))
    for row in lines:
        writer.writerow(row)
    return out.getvalue()


@pytest.mark.parametrize("chunk_rows", [1, 2, 3, 5, 8192])
@pytest.mark.parametrize("seed", range(40))
def test_random_tables_read_as_at_once(tmp_path, monkeypatch, chunk_rows, seed):
    monkeypatch.setattr(_csv, "CHUNK_ROWS", chunk_rows)
    rng = random.Random(seed)
    path = tmp_path / "t.csv"
    text = _random_table(rng, rows=rng.randrange(0, 30), width=rng.randrange(1, 6),
                         block=rng.randrange(1, 8))
    path.write_text(text, encoding="utf-8", newline="")
    _assert_same(path)


CASES = {
    # chunk of 2 rows: the boundary falls after row 2 (line 3)
    "int then float": "a\n1\n2\n3.5\n",
    "int then word": "a\n1\n2\nx\n",
    "int then empty": "a\n1\n2\n\"\"\n3\n",
    "negative zero then float": "a\n-0\n1\n2.5\n",
    "negative zero, a missing cell": "a,b\n-0,1\n1,1\n,1\n",
    "bools then a missing cell": "a,b\nTrue,1\nfalse,1\n,1\n",
    "missing then bools": "a,b\n,1\n,1\nTRUE,1\n",
    "bools then int": "a\nTrue\nFalse\n1\n",
    "floats then a word in the last chunk": "a\n1.5\n2\ninf\nnan\n",
    "short rows in one chunk": "a,b,c\n1\n2\n3,x,4\n5,,\n",
    "all empty then int": "a,b\n,1\n,1\n,1\n7,1\n",
    "quoted newline across a boundary": 'a,b\n1,x\n2,"y\n\nz"\n3,w\n',
    "big ints in one chunk": "a\n1\n2\n99999999999999999999\n",
    "big ints with a float": "a\n99999999999999999999\n2\n2.5\n",
    "big ints with a missing cell": "a,b\n99999999999999999999,1\n2,1\n,1\n",
    "big ints, all": "a\n1\n2\n18446744073709551616\n1\n",
    "underscore int in the last chunk": "a\n1\n2\n1_0\n",
    "repeated name": "a,b,a\n1,x,True\n2,y,False\n3,z,\n",
    "header only": "a,b\n",
    "blank lines only after the header": "a,b\n\n\r\n\n",
    "wide row, then an unterminated quote": 'a,b\n1,2\n1,2,3\n4,5\n"6,7\n',
    "wide row in a later chunk": "a,b\n1,2\n3,4\n5,6\n7,8,9\n",
    "two wide rows": "a\n1\n2,3\n4\n5,6,7\n",
    "unterminated quote": 'a,b\n1,2\n3,4\n"5\n',
    "bad quote": 'a,b\n1,2\n3,4\n"5"x,6\n',
    "empty": "",
    "blank lines": "\n\n",
}


@pytest.mark.parametrize("chunk_rows", [1, 2, 3])
@pytest.mark.parametrize("name", list(CASES))
def test_chunk_boundaries_inside_mixed_columns(tmp_path, monkeypatch, chunk_rows, name):
    monkeypatch.setattr(_csv, "CHUNK_ROWS", chunk_rows)
    path = tmp_path / "t.csv"
    path.write_text(CASES[name], encoding="utf-8", newline="")
    _assert_same(path)


@pytest.mark.parametrize("where", ["before", "after"])
def test_undecodable_bytes_give_the_same_error(tmp_path, monkeypatch, where):
    """A bad byte far into the file: the position in the message counts from the start
    of the file, and it wins over a wide row or a bad quote before or after it."""
    monkeypatch.setattr(_csv, "CHUNK_ROWS", 3)
    rows = b"".join(b"%d,%d.5\n" % (i, i) for i in range(5000))
    wide = b"1,2,3\n"
    body = rows + b"\xff\xfe,1\n" + wide if where == "before" else rows + wide + b"\xff,1\n"
    path = tmp_path / "t.csv"
    path.write_bytes(b"a,b\n" + body + b'"unterminated\n')
    _assert_same(path)
    with pytest.raises(UnicodeDecodeError, match="position"):
        read_csv_table(path)


def test_missing_file(tmp_path):
    _assert_same(tmp_path / "absent.csv")
    with pytest.raises(FileNotFoundError):
        read_csv_table(tmp_path / "absent.csv")


def test_numeric_cells_are_not_held_as_strings(tmp_path, monkeypatch):
    """A table of numbers, bools and a flags column: the reader's peak allocation is a
    fraction of reading all its cells as strings (it grows with the chunk, not the
    table); the numeric columns' cells are read again when asked for."""
    monkeypatch.setattr(_csv, "CHUNK_ROWS", 2048)
    rng = np.random.default_rng(3)
    n = 20000
    path = tmp_path / "events.csv"
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["motion", "t_s", "amplitude", "width_ms", "counted", "flags"])
        for i in range(n):
            writer.writerow([i // 100, f"{i * 0.0125:.6f}", repr(float(rng.random())),
                             int(rng.integers(1, 40)), bool(i % 3), "" if i % 7 else "clip"])
    tracemalloc.start()
    try:
        table, cells = read_csv_table(path)
        new_peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        old_table, old_cells = _old_read(path)
        old_peak = tracemalloc.get_traced_memory()[1]
        del old_table, old_cells
    finally:
        tracemalloc.stop()
    assert new_peak < 0.25 * old_peak, (new_peak, old_peak)
    assert table["counted"].dtype == bool and table["amplitude"].dtype == float
    assert cells["flags"][:7] == ["clip", "", "", "", "", "", ""]
    with path.open(newline="") as handle:
        assert cells["amplitude"][5] == list(csv.reader(handle))[6][2]
    _assert_same(path)
