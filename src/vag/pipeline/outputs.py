"""`write_outputs`: the result folder of `vag process`, replaced atomically as a whole.

Files (docs/pipeline.md): ``motions.csv``, ``events.csv``, ``summary.json``, ``trace.npz``
and whatever the caller's ``also`` adds in the same temporary folder (the CLI and the batch:
``report.html`` + ``figures/``, by `vag.report`). Numbers are
written with a fixed format and JSON with sorted keys, so two runs on the same input give
byte-identical files except the ``created_utc`` field.
"""

from __future__ import annotations

import io
import os
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vag._atomic import atomic_dir, target_of
from vag._summary import SessionSummary, read_summary
from vag.errors import VagError
from vag.pipeline._columns import ColumnTable
from vag.pipeline.process import ProcessResult

#: A fixed time stamp for the members of trace.npz, so the file is reproducible.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def summary_json(summary: SessionSummary | dict[str, Any]) -> str:
    """The summary as summary.json text (sorted keys, two-space indent, final newline)."""
    if not isinstance(summary, SessionSummary):
        summary = SessionSummary.from_dict(summary)
    return summary.to_json()


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """An uncompressed-format-compatible, deflated .npz with fixed member time stamps."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arrays[name]),
                                      allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buf.getvalue())


#: What an output folder holds (`write_outputs`); anything else in it is not ours.
OUTPUT_NAMES = frozenset({"summary.json", "motions.csv", "events.csv", "trace.npz",
                          "report.html", "figures"})


def check_replaceable(out_dir: Path, *, keep: Sequence[Path] = ()) -> None:
    """Raise `VagError` unless `out_dir` may be replaced as a whole by new outputs.

    It may when it does not exist, is empty, or is an earlier vag output folder: its
    summary.json is a vag summary (it has ``vag_version`` and ``input_sha256``) and it
    holds nothing but `OUTPUT_NAMES`, none of them in `keep` (the session being
    processed). Anything else would be deleted with it: a folder of recordings given as
    ``--out`` by mistake, a file of the user's put beside the outputs, the current
    folder, the input.
    """
    if not os.path.lexists(out_dir):
        return
    if not out_dir.is_dir():
        raise VagError("is a file, not an output folder", path=out_dir)
    here = out_dir.resolve()
    cwd = Path.cwd().resolve()
    if here == cwd or here in cwd.parents:
        raise VagError("is the current folder (or holds it): the outputs replace their "
                       "folder as a whole; give a folder of its own, e.g. --out OUT",
                       path=out_dir)
    for path in keep:
        if here in path.resolve().parents:
            raise VagError(f"holds the session being processed ({path.name}); the outputs "
                           "replace their folder as a whole: give another folder",
                           path=out_dir)
    entries = sorted(p.name for p in out_dir.iterdir())
    if not entries:
        return
    if not _is_vag_summary(out_dir / "summary.json"):
        raise VagError("exists and is not a vag output folder (no vag summary.json); the "
                       "outputs would replace everything in it: give a new or empty folder",
                       path=out_dir)
    foreign = [name for name in entries if name not in OUTPUT_NAMES
               and target_of(out_dir / name) is None]  # ours: a killed `vag report`'s
    if foreign:
        listed = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more"
                                           if len(foreign) > 3 else "")
        raise VagError(f"holds files that are not vag outputs ({listed}), which replacing "
                       "the folder would delete: move them, or give another folder",
                       path=out_dir)


def _is_vag_summary(path: Path) -> bool:
    summary = read_summary(path.parent)
    return summary is not None and {"vag_version", "input_sha256"} <= summary.keys()


def _write_csv(path: Path, table: ColumnTable) -> None:
    """`table` as CSV at `path`, written a chunk of rows at a time (bounded memory)."""
    with path.open("w", encoding="utf-8") as f:
        for text in table.csv_chunks():
            f.write(text)


def write_outputs(result: ProcessResult, out_dir: str | Path, *,
                  also: Callable[..., object] | None = None) -> Path:
    """Write a processed session's files into `out_dir`, replacing it atomically.

    Parameters
    ----------
    result : ProcessResult
        From `process_session`.
    out_dir : str or Path
        The folder to create or replace (its previous contents go as a whole).
    also : callable, optional
        ``also(folder, config=result.config)``, run on the temporary folder once the
        data files are in it and before it replaces `out_dir`, for files made from
        them: the CLI and the batch pass `vag.report.write_subject_report` (report.html
        and figures/), which the pipeline layer does not import.

    Returns
    -------
    Path
        `out_dir`.

    Raises
    ------
    VagError
        When `out_dir` may not be replaced (`check_replaceable`: it holds other files or
        the session itself), or cannot be written (no permission, disk full); the
        previous contents of `out_dir`, if any, are then left as they were.
    """
    out_dir = Path(out_dir)
    check_replaceable(out_dir, keep=[Path(result.summary.input)] if result.summary.input else [])
    try:
        with atomic_dir(out_dir) as tmp:
            _write_csv(tmp / "motions.csv", result.motions_table)
            _write_csv(tmp / "events.csv", result.events_table)
            (tmp / "summary.json").write_text(result.summary.to_json(), encoding="utf-8")
            write_npz(tmp / "trace.npz", result.trace)
            if also is not None:
                also(tmp, config=result.config)
    except OSError as exc:
        # A full disk, a read-only folder: the user's to fix, and nothing half-written
        # is left under the final name (atomic_dir removed its temporary folder).
        raise VagError(f"cannot write the outputs: {exc.strerror or exc}",
                       path=out_dir) from None
    return out_dir
