"""Reading a `vag process` output folder: the report's only input.

Each file is checked against the output contract as it is read, so a missing or damaged
file gives one line naming it, not a traceback from deep inside a plot.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vag._summary import SessionSummary
from vag.errors import VagError
from vag.pipeline._columns import ColumnTable
from vag.report._csv import CsvError, EmptyCsvError, read_csv_table

if TYPE_CHECKING:
    import pandas as pd

SUMMARY_FILE = "summary.json"
MOTIONS_FILE = "motions.csv"
EVENTS_FILE = "events.csv"
TRACE_FILE = "trace.npz"

MOTION_COLUMNS = ("motion", "direction", "t_start_s", "t_end_s",
                  "mean_angular_velocity_deg_s", "n_cycles", "crepitus")
EVENT_COLUMNS = ("time_s", "burst")
SUMMARY_KEYS = ("subject_id", "has_goniometer")
#: Arrays that must have equal lengths, in groups.
TRACE_GROUPS = (("t_angle_s", "angle_deg"), ("t_mic_s", "mic_min", "mic_max"),
                ("zoom_t_s", "zoom_mic", "zoom_dmic"))
_BOOL_COLUMNS = ("crepitus", "predicted_stick_slip", "agreement")


@dataclass(frozen=True)
class ProcessOutputs:
    """The files of one processed session, parsed.

    The report reads the tables as `ColumnTable` columns (numpy arrays); `motions` and
    `events` give them as pandas DataFrames (made on each use: the report needs no pandas).

    Attributes
    ----------
    out_dir : Path
    summary : SessionSummary
        ``summary.json``.
    motions_table : ColumnTable
        ``motions.csv``, one row per motion (no rows without goniometer).
    events_table : ColumnTable
        ``events.csv``, one row per detected slip.
    trace : dict of str to np.ndarray
        ``trace.npz``.
    """

    out_dir: Path
    summary: SessionSummary
    motions_table: ColumnTable
    events_table: ColumnTable
    trace: dict[str, np.ndarray]

    @property
    def motions(self) -> pd.DataFrame:
        """``motions.csv`` as a pandas DataFrame."""
        return self.motions_table.to_frame()

    @property
    def events(self) -> pd.DataFrame:
        """``events.csv`` as a pandas DataFrame."""
        return self.events_table.to_frame()

    def _upward_rows(self) -> np.ndarray:
        """Mask of the upward (extension) motions that were counted (not excluded)."""
        m = self.motions_table
        if not len(m):
            return np.zeros(0, dtype=bool)
        return (np.asarray(m["direction"], dtype=object) == "up") & ~excluded(m)

    @property
    def upward_table(self) -> ColumnTable:
        """The upward (extension) motions that were counted (not excluded by a BAD span)."""
        m = self.motions_table
        return m.rows(self._upward_rows()) if len(m) else m

    @property
    def upward(self) -> pd.DataFrame:
        """`upward_table` as a pandas DataFrame (with the row labels of `motions`)."""
        return self.motions[self._upward_rows()]

    @property
    def annotations(self) -> list[dict[str, Any]]:
        """The annotations the processing applied (summary.json), [] when none."""
        record = self.summary.annotations
        applied = record.get("applied") if isinstance(record, dict) else None
        return [a for a in applied if isinstance(a, dict)] if isinstance(applied, list) else []

    @property
    def bad_spans_s(self) -> list[tuple[float, float]]:
        """``(start, end)`` of the BAD annotations of positive duration, s."""
        spans = []
        for a in self.annotations:
            try:
                onset, duration = float(a["onset_s"]), float(a["duration_s"])
            except (KeyError, TypeError, ValueError):
                continue
            if a.get("kind") == "bad" and duration > 0:
                spans.append((onset, onset + duration))
        return spans


def excluded(motions: ColumnTable | pd.DataFrame) -> np.ndarray:
    """Boolean mask of the motions a BAD annotation excluded (flag ``excluded``)."""
    if "flags" not in motions or not len(motions):
        return np.zeros(len(motions), dtype=bool)
    return np.array(["excluded" in str(f).split(";") for f in motions["flags"]], dtype=bool)


def read_process_outputs(out_dir: str | Path) -> ProcessOutputs:
    """Read and check the files that `vag process` wrote into `out_dir`.

    Parameters
    ----------
    out_dir : str or Path
        A `vag process` output folder.

    Returns
    -------
    ProcessOutputs

    Raises
    ------
    VagError
        When the folder or one of its files is missing or does not follow the output
        contract; the message names the file.
    """
    out_dir = Path(out_dir)
    if not out_dir.exists():
        raise VagError("no such folder (expected a `vag process` output folder)", path=out_dir)
    if not out_dir.is_dir():
        raise VagError("not a folder (expected a `vag process` output folder)", path=out_dir)
    if not (out_dir / SUMMARY_FILE).exists() and (out_dir / "cohort.csv").exists():
        raise VagError("this is a `vag batch` output folder; its cohort report is made by "
                       "`vag cohort`, and each session's report by `vag report` on its "
                       "sub-folder", path=out_dir)
    return ProcessOutputs(
        out_dir=out_dir,
        summary=_read_summary(out_dir / SUMMARY_FILE),
        motions_table=_read_table(out_dir / MOTIONS_FILE, MOTION_COLUMNS),
        events_table=_read_table(out_dir / EVENTS_FILE, EVENT_COLUMNS),
        trace=_read_trace(out_dir / TRACE_FILE),
    )


def _missing(path: Path) -> VagError:
    return VagError("missing (is this a `vag process` output folder?)", path=path)


def _read_summary(path: Path) -> SessionSummary:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise _missing(path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise VagError(f"cannot read: {exc}", path=path) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise VagError(f"not valid JSON: {exc}", path=path) from None
    if not isinstance(data, dict):
        raise VagError("not a JSON object", path=path)
    for key in SUMMARY_KEYS:
        if key not in data:
            raise VagError(f"missing key {key!r}", path=path)
    return SessionSummary.from_dict(data)


def _read_table(path: Path, required: tuple[str, ...]) -> ColumnTable:
    try:
        table, cells = read_csv_table(path)
    except FileNotFoundError:
        raise _missing(path) from None
    except EmptyCsvError:
        raise VagError("empty file (not even a header line)", path=path) from None
    except (CsvError, UnicodeDecodeError, OSError) as exc:
        raise VagError(f"not a readable CSV table: {' '.join(str(exc).split())}",
                       path=path) from None
    absent = [c for c in required if c not in table.columns]
    if absent:
        raise VagError(f"missing column{'s' if len(absent) > 1 else ''} "
                       f"{', '.join(absent)}", path=path)
    new: dict[str, np.ndarray] = {}
    if "flags" in table:  # words, "" for none
        new["flags"] = np.array(cells["flags"], dtype=object)
    gone = excluded(ColumnTable(new)) if new else np.zeros(len(table), dtype=bool)
    for column in _BOOL_COLUMNS:
        if column in table:
            # An excluded motion has no counts: its empty cells read as False.
            new[column] = _as_bool(table[column], cells[column], gone, column, path)
    for column in ("t_start_s", "t_end_s", "mean_angular_velocity_deg_s", "n_cycles",
                   "time_s"):
        if column in table and not len(table):
            new[column] = np.zeros(0)
        elif column in table and table[column].dtype.kind not in "biuf":
            raise VagError(f"column {column} is not numeric", path=path)
    return table.with_columns({k: new[k] for k in table.columns if k in new})


def _as_bool(values: np.ndarray, cells: list[str], gone: np.ndarray, column: str,
             path: Path) -> np.ndarray:
    if values.dtype.kind == "b":
        return values
    mapping = {"true": True, "false": False, "1": True, "0": False}
    as_float = values.dtype.kind == "f"
    words = [_bool_word(c, g, as_float) for c, g in zip(cells, gone.tolist(), strict=True)]
    bad = sorted(set(words) - set(mapping))
    if bad:
        raise VagError(f"column {column} holds {bad[0]!r}; expected true or false", path=path)
    return np.array([mapping[w] for w in words], dtype=bool)


def _bool_word(cell: str, excluded: bool, as_float: bool) -> str:
    """A cell of a boolean column, lowercased, as pandas' reader typed it and `str`
    wrote it: "nan" when empty (but "false" for an excluded motion), "1.0" for a float."""
    if not cell:
        return "false" if excluded else "nan"
    return (str(float(cell)) if as_float else cell).strip().lower()


def _read_trace(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as npz:
            trace = {name: np.asarray(npz[name]) for name in npz.files}
    except FileNotFoundError:
        raise _missing(path) from None
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise VagError(f"not a readable .npz archive: {' '.join(str(exc).split())}",
                       path=path) from None
    for group in TRACE_GROUPS:
        for name in group:
            if name not in trace:
                raise VagError(f"missing array {name!r}", path=path)
            if trace[name].ndim != 1 or not np.issubdtype(trace[name].dtype, np.number):
                raise VagError(f"array {name!r} is not a 1-D numeric array", path=path)
        sizes = {name: trace[name].size for name in group}
        if len(set(sizes.values())) > 1:
            listed = ", ".join(f"{n} {s}" for n, s in sizes.items())
            raise VagError(f"arrays of unequal length ({listed})", path=path)
    return trace
