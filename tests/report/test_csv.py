"""report/_csv.py reads a table as pandas.read_csv typed it, so the report prints the same."""

import io

import numpy as np
import pandas as pd
import pytest

from vag.report._csv import CsvError, EmptyCsvError, read_csv_table

TABLES = [
    "a,b,c\n1,2.5,x\n-3,inf,y\n",
    "n,f\n1,\n,2\n",                        # ints with an empty cell: float
    "t,u,v\ntrue,True,FALSE\nfalse,TRUE,true\n",
    "t,w\ntrue,\n,x\n",                     # booleans with an empty cell: object
    "e,w\n,\n,\n",                          # all empty: float NaN
    "w,x\nnan,1e3\n-,-inf\n",               # "nan" is a word
    "a,b\n+1,1.0\n 2,0.000000001\n",
    'q,r\n"a,b","say ""hi"""\n"line\nbreak",\n',
    "a,b\n1\n\n2,3\n",                      # a short row, a blank line
    "a,b\n",                                # no rows: object columns
    "x\n123456789.123\n5e-324\n1e22\n-0\n",
]


def _pandas(text: str) -> pd.DataFrame:
    return pd.read_csv(io.StringIO(text), keep_default_na=False, na_values=[""])


@pytest.mark.parametrize("text", TABLES)
def test_columns_typed_as_pandas_read_them(tmp_path, text):
    path = tmp_path / "t.csv"
    path.write_text(text, newline="")
    table, cells = read_csv_table(path)
    frame = _pandas(text)
    assert table.columns == tuple(frame.columns) == tuple(cells)
    assert len(table) == len(frame)
    for name in frame.columns:
        ours, theirs = np.asarray(table[name]), frame[name]
        assert ours.dtype.kind == theirs.dtype.kind, name
        expected = theirs.tolist()
        got = ours.tolist()
        assert [type(v) for v in got] == [type(v) for v in expected], name
        assert all(g == e or (g != g and e != e) for g, e in zip(got, expected, strict=True))


def test_what_is_not_a_table(tmp_path):
    path = tmp_path / "t.csv"
    for text, error, message in [("", EmptyCsvError, "no columns"),
                                 ("\n\n", EmptyCsvError, "no columns"),
                                 ('a,b\n"1,2\n', CsvError, "unexpected end of data"),
                                 ("a,b\n1,2,3\n", CsvError, "expected 2 fields in line 2, saw 3")]:
        path.write_text(text)
        with pytest.raises(error, match=message):
            read_csv_table(path)
