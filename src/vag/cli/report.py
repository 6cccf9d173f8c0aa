"""``vag report OUTDIR``: rebuild the HTML report of a `vag process` output folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from vag.cli._common import (
    ConfigOption,
    JsonOption,
    SetOption,
    get_config,
    handle_errors,
    print_json,
)


@handle_errors
def report(
    out_dir: Annotated[Path, typer.Argument(
        help="A `vag process` output folder (with summary.json, motions.csv, events.csv, "
        "trace.npz).", show_default=False)],
    config: ConfigOption = None,
    set_: SetOption = None,
    as_json: JsonOption = False,
) -> None:
    """Rebuild report.html and figures/*.png from a processed session's files.

    The model lines use the configuration recorded in summary.json (the one the session
    was processed with), changed by any --set; with --config, the defaults changed by that
    file and the --set options instead.
    """
    from vag._fork import available_cpus
    from vag.report import write_subject_report

    workers = available_cpus()  # the figures side by side
    if config is not None:
        path = write_subject_report(out_dir, config=get_config(config, set_),
                                    workers=workers)
    else:
        path = write_subject_report(out_dir, overrides=set_ or (), workers=workers)
    figures = sorted(p.name for p in (path.parent / "figures").glob("fig*.png"))
    if as_json:
        print_json({"report": str(path), "figures": [str(path.parent / "figures" / f)
                                                     for f in figures]})
        return
    typer.echo(f"wrote {path} ({len(figures)} figures in {path.parent / 'figures'})")


def register(app: typer.Typer) -> None:
    """Add the command to the application."""
    app.command("report")(report)
