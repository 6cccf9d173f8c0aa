"""``vag process SESSION``: counted stick-slip cycles per motion, compared with the model."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from vag.cli._common import (
    ConfigOption,
    JsonOption,
    SetOption,
    get_config,
    handle_errors,
    imports_frozen,
    print_json,
)


def default_out_dir(session: Path) -> Path:
    """``<session stem>_vag/`` beside the session file."""
    return session.with_name(f"{session.stem}_vag")


@handle_errors
def process(
    session: Annotated[Path, typer.Argument(help="A vag session file (.h5).",
                                            show_default=False)],
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Output folder (replaced as a whole); default SESSION_vag/ "
        "beside the session.", file_okay=False, show_default=False)] = None,
    pipeline: Annotated[str, typer.Option(
        "--pipeline", help="A shipped pipeline name (default, counts) or a pipeline "
        ".toml file.")] = "default",
    as_json: JsonOption = False,
    config: ConfigOption = None,
    set_: SetOption = None,
    no_report: Annotated[bool, typer.Option(
        "--no-report", help="Skip report.html and figures/.")] = False,
) -> None:
    """Find the knee motions, count stick-slip cycles and compare them with the model.

    Writes motions.csv, events.csv, summary.json, trace.npz and (unless --no-report) report.html into the output folder, replacing it as a whole; the input file is never modified. Warnings go to stderr.

    Examples:

      vag process S01.h5 --out results/S01 --json

      vag process S01.h5 --pipeline counts --no-report --set count.crepitus_min_cycles=10
    """  # noqa: E501
    from vag.pipeline import process_session, write_outputs
    from vag.pipeline.outputs import check_replaceable

    cfg = get_config(config, set_)
    target = out or default_out_dir(session)
    check_replaceable(target, keep=[session])  # before the work, not after it
    with contextlib.ExitStack() as stack:
        also = None if no_report else _report_writer(stack, session)
        with imports_frozen():
            result = process_session(session, config=cfg, pipeline=pipeline)
            out_dir = write_outputs(result, target, also=also)
    for warning in result.summary.warnings:
        typer.echo(f"vag: warning: {warning}", err=True)
    if as_json:
        print_json(result.summary.to_dict())
        return
    s = result.summary
    line = (f"{s.subject_id}: {s.n_upward_motions} upward motions, "
            f"{s.n_upward_with_crepitus} with crepitus; {s.n_downward_motions} downward, "
            f"{s.n_downward_with_crepitus} with crepitus; {s.n_events} slips in "
            f"{s.n_bursts} bursts; model critical velocity "
            f"{s.critical_angular_velocity_deg_s:.2f} deg/s")
    if s.estimated_bifurcation_deg_s is not None:
        line += f", data's estimate {s.estimated_bifurcation_deg_s:.2f} deg/s"
    typer.echo(line)
    typer.echo(f"wrote {out_dir}")


def _report_writer(stack: contextlib.ExitStack, session: Path) -> Callable[..., Path]:
    """The report writer for `write_outputs`' ``also``, drawn on the other CPUs.

    With more than one CPU (on Linux: `vag._fork.FORK_OK`), a standby copy of this
    process is made now, before matplotlib is imported: it imports the report while this
    one runs the pipeline, then draws the report from the written files, its figures side
    by side (`vag._fork`). The report is the same bytes; only the waiting is shorter.
    Otherwise, or if the standby fails, it is drawn here, in turn; and so for a long
    session (`_short`), where the standby and its child, while this process holds the
    pipeline's results, would add ~100 MB at 1 h to the memory of the whole.
    """
    from vag._fork import Standby, available_cpus

    workers = available_cpus()
    if workers <= 1 or not _short(session):
        return _write_report
    standby = stack.enter_context(Standby(_preload_report))

    def write(folder: Path, **kwargs: object) -> Path:
        return standby.run(_write_report, folder, workers=workers, **kwargs)
    return write


def _short(session: Path) -> bool:
    """Whether the session's mic is shorter than `LONG_SESSION_SAMPLES` (10 min at 20 kHz);
    False for a file that does not open (the pipeline then says why)."""
    from vag.errors import VagError
    from vag.io import read_session
    from vag.pipeline.process import LONG_SESSION_SAMPLES

    try:
        with read_session(session) as opened:
            return opened.mic.n_samples < LONG_SESSION_SAMPLES
    except (VagError, OSError, ValueError):
        return False


def _preload_report() -> None:
    from vag.report.subject import preload

    preload()


def _write_report(folder: Path, **kwargs: Any) -> Path:
    from vag.report import write_subject_report

    return write_subject_report(folder, **kwargs)


def register(app: typer.Typer) -> None:
    """Add the command to the application."""
    app.command("process")(process)
