"""The ``vag`` application: one sub-module per command group, registered here."""

from __future__ import annotations

import contextlib
import importlib
import logging
import sys
from typing import Annotated

import typer

from vag import __version__
from vag.cli._common import STATE

#: Options of the application itself that take no value (given before a command).
_ROOT_FLAGS = ("--debug", "--verbose", "-v")


def _application(modules: tuple[str, ...]) -> typer.Typer:
    """The application with the commands of `modules` (names of `COMMAND_MODULES`)."""
    application = typer.Typer(
        name="vag",
        help="Knee vibroarthrography: count stick-slip crepitus cycles and compare them "
        "with the physical model.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        context_settings={"help_option_names": ["-h", "--help"]},
    )
    application.callback()(_root)
    for name in modules:
        importlib.import_module(f"vag.cli.{name}").register(application)
    return application


def _version(value: bool) -> None:
    if value:
        typer.echo(f"vag {__version__}")
        raise typer.Exit()


def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks of errors.")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Log progress.")] = False,
) -> None:
    STATE["debug"] = debug
    logging.basicConfig(level=logging.DEBUG if debug else logging.INFO if verbose
                        else logging.WARNING, format="vag: %(levelname)s: %(message)s")


# Command groups: one module of vag.cli each, defining `register(app)`. Modules import
# their heavy dependencies inside the commands, so `vag --help` stays fast.
COMMAND_MODULES = ("info", "model", "import_", "simulate", "process", "report", "batch",
                   "cohort", "annotate", "record", "listen")
#: Command name -> its module (``import`` is a keyword).
_MODULE_OF = {name.rstrip("_"): name for name in COMMAND_MODULES}


def __getattr__(name: str) -> typer.Typer:
    """``app``, the application with every command (what tests and `vag --help` see),
    built on first use (`_full_application`)."""
    if name != "app":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return _full_application()


def _full_application() -> typer.Typer:
    """The application with every command, built once: a named command (`main`) builds
    only its own and imports no other command module."""
    application = globals().get("app")
    if application is None:
        application = globals()["app"] = _application(COMMAND_MODULES)
    return application


def _modules_for(args: list[str]) -> tuple[str, ...]:
    """The command module that `args` (the command line after ``vag``) runs, alone; all of
    them when it names none (``vag --help``, a mistyped command: the full list to show).

    Typer turns every registered command's signature into options whenever it runs, so
    naming one spares the others' (~0.04 s of each ``vag process``).
    """
    for arg in args:
        if arg in _ROOT_FLAGS:
            continue
        module = _MODULE_OF.get(arg)
        return COMMAND_MODULES if module is None else (module,)
    return COMMAND_MODULES


def main() -> None:
    """Console entry point."""
    modules = _modules_for(sys.argv[1:])
    application = _full_application() if modules == COMMAND_MODULES else _application(modules)
    try:
        application(prog_name="vag")
    except SystemExit as end:
        _exit(end.code)
    _exit(0)


def _exit(code: object) -> None:
    """End the process with `code` without the interpreter's teardown.

    Once a command is done, tearing down the interpreter (freeing every module, array and
    object one by one, ~0.07-0.1 s of CPU after `vag process` with scipy, h5py and
    matplotlib loaded) does nothing for the user. As in Instagram's services
    (`atexit.register(os._exit, 0)`), the process ends at once, after what an exit must
    still do: the `atexit` functions (logging's flush, multiprocessing's children,
    `weakref.finalize` callbacks) and flushing stdout and stderr. vag's outputs are
    closed and renamed before a command returns, so nothing waits for a finalizer. With
    threads still running, or an exit code that is not a number (a message), the usual
    `sys.exit`.
    """
    import atexit
    import os
    import threading

    code = 0 if code is None else code
    if not isinstance(code, int) or threading.active_count() > 1:
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe (`vag ... | head`)
            stream.flush()
    os._exit(code)
