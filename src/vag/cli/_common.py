"""What every command shares: error handling, config options, output helpers.

Library code raises `VagError`; `handle_errors` turns it into one line on stderr and exit
code 1. Anything else is a bug: it is reported in one line too, with a hint to rerun with
``--debug`` (global option) to see the traceback.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import json
import logging
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn, TypeVar

import typer

from vag.errors import VagError

if TYPE_CHECKING:  # pydantic's models take ~0.2 s to build; `vag --help` needs none
    from vag.config import Config

F = TypeVar("F", bound=Callable[..., Any])

#: Set by the global ``--debug`` option.
STATE = {"debug": False}

log = logging.getLogger("vag")

ConfigOption = Annotated[
    Path | None,
    typer.Option("--config", help="TOML file overriding any of the defaults "
                 "(configs/default.toml).", dir_okay=False, show_default=False),
]
SetOption = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override one key, e.g. --set model.damping_ratio=0.34 "
                 "(repeatable).", metavar="SECTION.KEY=VALUE", show_default=False),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout.")]
# Who was recorded, for the commands that write sessions (`vag import`, `vag record`).
SubjectIdOption = Annotated[str | None, typer.Option(
    "--subject-id", help="Subject identifier (default: the file's stem).", show_default=False)]
AgeOption = Annotated[float | None, typer.Option("--age", help="Age in years at recording.",
                                                 show_default=False)]
SexOption = Annotated[str | None, typer.Option("--sex", help="F, M or U.", show_default=False)]
KneeOption = Annotated[str | None, typer.Option("--knee", help="left or right.",
                                                show_default=False)]
GroupOption = Annotated[str | None, typer.Option(
    "--group", help="Cohort or condition (free text).", show_default=False)]


def err(message: str) -> None:
    """One line on stderr, prefixed with the program name."""
    typer.echo(f"vag: error: {message}", err=True)


def handle_errors(func: F) -> F:
    """Decorate a command so a user's mistake gives one line and exit code 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except (typer.Exit, typer.Abort, SystemExit):
            raise
        except VagError as exc:
            _fail(str(exc))
        except BrokenPipeError as exc:
            if not _stdout_closed():  # another pipe broke (a worker process's): say so
                _fail(_os_error_text(exc))
            # The reader of our stdout went away (`vag ... | head`): stop quietly, as the
            # Python docs recommend, without a second error when stdout is flushed at exit.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            raise typer.Exit(1) from None
        except KeyboardInterrupt:
            err("interrupted")
            raise typer.Exit(130) from None
        except OSError as exc:
            # The system refused (no permission, disk full, not a folder): the user's to
            # fix, named by the path the user gave, not a temporary name beside it.
            _fail(_os_error_text(exc))
        except Exception as exc:
            _fail(f"internal error: {type(exc).__name__}: {' '.join(str(exc).split())} "
                  "(this is a bug in vag; rerun with --debug for the traceback)", code=3)

    return wrapper  # type: ignore[return-value]


def _fail(message: str, *, code: int = 1) -> NoReturn:
    """In an ``except`` clause: the error as one line and exit `code` (with --debug, the
    exception being handled, traceback and all)."""
    if STATE["debug"]:
        raise  # the exception the caller is handling
    err(message)
    raise typer.Exit(code) from None


def _stdout_closed() -> bool:
    """Whether the reader of our stdout has gone away (a pipe whose other end closed)."""
    import select

    try:
        poll = select.poll()
        poll.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & (select.POLLERR | select.POLLHUP) for _, events in poll.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll, or no real stdout
        return True


def _os_error_text(exc: OSError) -> str:
    from vag._atomic import target_of

    reason = exc.strerror or " ".join(str(exc).split()) or type(exc).__name__
    if not exc.filename:
        return reason
    return f"{target_of(exc.filename) or Path(exc.filename)}: {reason}"


@contextlib.contextmanager
def imports_frozen() -> Iterator[None]:
    """Keep the garbage collector's full passes off what is alive now, inside the block.

    Enter it after a command's imports: scipy, pydantic and typing leave ~90 000
    long-lived objects, and the pipeline's many small tuples (the slips of its bursts)
    trigger full collections that walked all of them again (~0.04 s of a two-minute
    session's `vag process`). They are moved to the collector's permanent generation
    (`gc.freeze`) and given back on leaving (`gc.unfreeze`), so a process that runs
    commands in turn (tests, `CliRunner`) keeps nothing uncollectable.
    """
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def get_config(config: Path | None, overrides: list[str] | None) -> Config:
    """The effective config of a command's ``--config`` and ``--set`` options."""
    from vag.config import load_config

    return load_config(config, overrides or ())


def json_text(data: Any, *, sort_keys: bool = False) -> str:
    """`data` as indented JSON text (numpy values and paths allowed), ending in a newline.

    Infinite and NaN numbers become null: JSON has no such values (Python would write
    ``Infinity``, which other JSON readers refuse). The conversion is `vag._json.jsonable`.
    """
    from vag._json import jsonable

    return json.dumps(jsonable(data), indent=2, sort_keys=sort_keys, allow_nan=False) + "\n"


def print_json(data: Any) -> None:
    """Write `data` as indented JSON on stdout."""
    sys.stdout.write(json_text(data))
