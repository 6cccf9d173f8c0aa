"""ColumnTable: the pandas-free motions.csv / events.csv writer gives pandas' bytes."""

import importlib.util
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vag.config import load_config
from vag.pipeline import process_session
from vag.pipeline._columns import ColumnTable

_spec = importlib.util.spec_from_file_location("pipeline_sessions",
                                               Path(__file__).with_name("_sessions.py"))
sessions = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sessions)

FLOATS = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 0.1, 1 / 3, -2.5, 1e-300, 5e-324,
                   1e22, 123456789.123, 2.0**60, 14.0, 1e9, 999999999.5])
WORDS = ["", "a,b", 'say "hi"', "line\nbreak", "cr\rhere", "tab\there", "ω unicode",
         " leading", "trailing ", "'single'", "semi;colon", "x" * 300, "-", "1.5", "true",
         "nan"]


def pandas_csv(df: pd.DataFrame) -> str:
    """How motions.csv and events.csv were written before (pandas' to_csv)."""
    out = df.copy()
    for col in out.columns:
        if out[col].dtype == bool:
            out[col] = np.where(out[col], "true", "false")
    return out.to_csv(index=False, float_format="%.9g", na_rep="", lineterminator="\n")


def same_as_pandas(table: ColumnTable) -> str:
    text = table.csv_text()
    assert text == pandas_csv(table.to_frame())
    return text


def test_every_kind_of_column_is_written_as_pandas_writes_it():
    n = FLOATS.size
    rng = np.random.default_rng(16)
    text = same_as_pandas(ColumnTable({
        "float": FLOATS,
        "random": rng.standard_normal(n) * 10.0 ** rng.integers(-12, 12, n),
        "int": np.array([0, -5, 2**62, 7, *range(n - 4)], dtype=np.int64),
        "bool": np.arange(n) % 3 == 0,
        "words": np.array(WORDS, dtype=object),
        "list": list(WORDS[::-1]),
        "unicode": np.array(WORDS).astype(str),  # a numpy str array (motions' direction)
        "nullable": np.arange(n, dtype=np.int64) - 3,
        "with,comma": np.zeros(n),
    }, missing={"nullable": np.arange(n) % 4 == 1}))
    rows = text.split("\n")
    assert rows[0] == 'float,random,int,bool,words,list,unicode,nullable,"with,comma"'
    assert rows[1].startswith(",") and rows[2].startswith("inf,") and rows[3][:5] == "-inf,"
    assert rows[4].startswith("-0,")
    assert '"say ""hi"""' in text and '"a,b"' in text and '"line\nbreak"' in text


@pytest.mark.parametrize("bad", [None, ",", '"', "\n", "\r"])
def test_rows_without_a_field_to_quote_are_joined_as_the_writer_writes_them(bad, monkeypatch):
    """Fields needing no quotes are joined directly; one that needs them (`bad`) sends
    the table to the csv writer. Both equal pandas, and the writer on every table."""
    import re

    from vag.pipeline import _columns

    words = [w for w in WORDS if not any(c in w for c in ',"\r\n')]
    if bad is not None:
        words[3] = f"x{bad}y"
    n = len(words)
    table = ColumnTable({"words": np.array(words, dtype=object), "f": FLOATS[:n],
                         "b": np.arange(n) % 2 == 0, "empty": [""] * n,
                         "m": np.arange(n, dtype=np.int64)}, missing={"m": np.arange(n) % 3 == 0})
    text = same_as_pandas(table)
    monkeypatch.setattr(_columns, "_QUOTED", re.compile(""))  # every table to the writer
    assert table.csv_text() == text


@pytest.mark.parametrize("rows", [1, 2, 3, 7, 64])
def test_chunks_of_rows_join_to_pandas_text(rows, monkeypatch):
    """Written a few rows at a time (a long session's tables), the text is the same:
    quoted fields in some chunks only, nullable integers cut mid-mask, a lone-column
    table whose empty cells the writer quotes."""
    from vag.pipeline import _columns

    n = len(WORDS)
    table = ColumnTable({"words": np.array(WORDS, dtype=object), "f": FLOATS,
                         "b": np.arange(n) % 2 == 0, "m": np.arange(n, dtype=np.int64)},
                        missing={"m": np.arange(n) % 3 == 0})
    lone = ColumnTable({"flags": ["", "gap", "", "", "excluded"] * 3})
    whole = [t.csv_text() for t in (table, lone)]
    monkeypatch.setattr(_columns, "CSV_CHUNK_ROWS", rows)
    chunks = list(table.csv_chunks())
    assert len(chunks) == 1 + -(-n // rows)  # the header, then ceil(n / rows) pieces
    assert "".join(chunks) == table.csv_text() == whole[0] == pandas_csv(table.to_frame())
    assert lone.csv_text() == whole[1] == pandas_csv(lone.to_frame())


def test_empty_tables_write_their_header_only():
    columns = {"f": np.zeros(0), "i": np.zeros(0, dtype=np.int64), "b": np.zeros(0, bool),
               "s": [], "m": np.zeros(0, dtype=np.int64)}
    table = ColumnTable(columns, missing={"m": np.zeros(0, bool)})
    assert len(table) == 0
    assert same_as_pandas(table) == "f,i,b,s,m\n"


@pytest.mark.parametrize("values", [[""], ["", ""], [None], [np.nan]])
def test_a_lone_empty_cell_is_quoted_as_the_csv_module_quotes_it(values):
    table = ColumnTable({"flags": list(values)})
    assert table.csv_text() == pandas_csv(pd.DataFrame({"flags": list(values)}))


def test_all_missing_and_all_nan_columns():
    same_as_pandas(ColumnTable({"f": np.full(3, np.nan), "m": np.arange(3)},
                               missing={"m": np.ones(3, bool)}))


def test_rows_select_and_with_columns():
    table = ColumnTable({"a": np.arange(4), "b": ["w", "x", "y", "z"], "m": np.arange(4)},
                        missing={"m": np.array([True, False, True, False])})
    kept = table.rows(np.array([False, True, True, False]))
    assert list(kept["b"]) == ["x", "y"] and kept.missing("m").tolist() == [False, True]
    assert kept.select(["m", "a"]).csv_text() == "m,a\n1,1\n,2\n"
    replaced = table.with_columns({"m": np.ones(4, bool), "c": np.zeros(4)})
    assert replaced.columns == ("a", "b", "m", "c") and replaced.missing("m") is None
    with pytest.raises(ValueError, match="unequal lengths"):
        ColumnTable({"a": np.arange(3), "b": np.arange(2)})


def test_process_session_tables_equal_their_frames(tmp_path):
    path = tmp_path / "s.h5"
    sessions.make_session(path, speeds=(5.0, 20.0))
    for pipeline in ("default", "counts"):
        result = process_session(path, config=load_config(), pipeline=pipeline)
        assert len(result.events_table) > 0
        assert same_as_pandas(result.motions_table).startswith("motion,direction,")
        assert same_as_pandas(result.events_table).startswith("event,time_s,")
        assert result.motions.equals(result.motions_table.to_frame())
        assert str(result.events["motion"].dtype) == "Int64"


def test_the_pipeline_and_its_writer_import_no_pandas():
    # `vag process --no-report` needs no DataFrame: pandas (with pyarrow, ~0.3 s) stays
    # unloaded until a caller asks for ProcessResult.motions / .events.
    code = ("import sys, vag.cli.main, vag.pipeline.process, vag.pipeline.outputs; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('pandas', 'pyarrow')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


#: Run in a fresh interpreter: `vag ARGS...`, then print the vag modules that made pandas
#: or pyarrow load (the first frame of vag's code on the stack at their first import).
#: Runs ``vag ARGS``; every vag module that imports pandas or pyarrow is appended to the
#: file $WATCH_FILE at once, so the report's standby process and its children (forked,
#: with this hook) are watched too, and nothing waits for the command's end.
_WATCH_IMPORTS = """
import os, sys
from vag.cli.main import main
class Watch:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("pandas", "pyarrow"):
            frame = sys._getframe(1)
            while frame is not None and not frame.f_globals.get("__name__", "").startswith(
                    "vag."):
                frame = frame.f_back
            with open(os.environ["WATCH_FILE"], "a") as log:
                log.write((frame.f_globals["__name__"] if frame is not None else "?") + "\\n")
        return None
sys.meta_path.insert(0, Watch())
sys.argv = ["vag", *sys.argv[1:]]
main()
"""


def _pandas_importers(*args) -> list[str]:
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "importers.txt"
        log.touch()
        subprocess.run([sys.executable, "-c", _WATCH_IMPORTS, *map(str, args)],
                       capture_output=True, text=True, check=True,
                       env={**os.environ, "MPLBACKEND": "Agg", "WATCH_FILE": str(log)})
        return sorted(set(log.read_text().split()))


def test_processing_a_session_with_its_report_loads_no_pandas(tmp_path):
    # The subject report reads motions.csv / events.csv into ColumnTables (report/_csv.py).
    path = tmp_path / "s.h5"
    sessions.make_session(path, speeds=(5.0, 20.0))
    # The detector's running noise quantile and median are pandas-free too
    # (detectors/_running.py): nothing in `vag process` loads it.
    assert _pandas_importers("process", path, "--out", tmp_path / "out") == []
    assert (tmp_path / "out" / "report.html").exists()
    assert _pandas_importers("process", path, "--out", tmp_path / "bare", "--no-report") == []
    # The report alone, in a fresh process: none at all.
    assert _pandas_importers("report", tmp_path / "out") == []
