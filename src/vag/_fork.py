"""Work side by side in forked copies of the process: a report's figures, and a standby
that gets the report ready while the pipeline runs.

Drawing is single-threaded and holds the interpreter lock (matplotlib's text layout and
artists are Python), so a thread gains nothing; a forked child starts with every module
and every array of its parent already there (copy-on-write), does its share and sends
back the result (PNG bytes) through a pipe. On a two-core machine the subject report's
four tasks (three figures and the audio players) take about half their sum; the CPU time
is more (the children's page faults), see docs/reports.md.

The results are the same bytes as in turn: a child runs the same code on the same state.
Whatever goes wrong in a child (an exception, a signal, a result that does not arrive
whole) is not reported from there: the parent runs the work itself, in turn, so an error
surfaces exactly as without children (same exception, same message), and a child that
could not work costs only time.

Only on Linux (`FORK_OK`) and with more than one CPU: macOS has ``os.fork`` too, but its
system libraries (Accelerate, which numpy's BLAS may be, and the Objective-C runtime) are
not safe to use in a forked child, which is why Python's own multiprocessing stopped
forking there. Elsewhere, and for one task or one worker, the tasks run in turn. `vag
batch` does not use this: its sessions are already spread over worker processes.
"""

from __future__ import annotations

import contextlib
import functools
import os
import pickle
import signal
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import TypeVar

T = TypeVar("T")

#: Whether children are forked at all (see the module's docstring).
FORK_OK = hasattr(os, "fork") and sys.platform.startswith("linux")


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def run_tasks(tasks: Sequence[Callable[[], T]], *, workers: int = 1) -> list[T]:
    """The results of `tasks`, in order; with ``workers > 1`` in that many processes at
    once: this one and forked children, the tasks dealt to them in turn (task i to
    process i mod workers).

    Parameters
    ----------
    tasks : sequence of callables
        Each takes no argument and returns a picklable result.
    workers : int
        1: in turn, here. More: this process and ``workers - 1`` children (at most one
        process per task); the caller orders the tasks so that dealing them in turn
        balances the processes' work.

    Returns
    -------
    list
        ``[task() for task in tasks]``, the same values.

    Raises
    ------
    Exception
        What running the tasks in turn raises, from this process: when anything fails (a
        task here or in a child, a child's death, a damaged result), the children are
        stopped and all the tasks run again here, in turn. The tasks must be free of side
        effects that running twice would repeat.
    """
    n = min(workers, len(tasks))
    if n <= 1 or not FORK_OK:
        return _run_all(tasks)
    groups = [list(tasks[i::n]) for i in range(n)]
    children: list[tuple[int, int] | None] = []
    results: list[list[T]] | None = None
    try:
        for group in groups[1:]:
            children.append(_start(functools.partial(_run_all, group)))
        with contextlib.suppress(Exception):  # raised again below, in turn
            results = [_run_all(groups[0])]
        for child in children:
            ok, values = _collect(child)
            if results is None or not ok:
                results = None
                break
            results.append(values)  # type: ignore[arg-type]
    finally:
        for child in children:
            _stop(child)
    if results is None:  # something failed: all of it in turn, as without children
        return _run_all(tasks)
    ordered: list[T] = [None] * len(tasks)  # type: ignore[list-item]
    for i, values in enumerate(results):
        ordered[i::n] = values
    return ordered


def _run_all(tasks: Sequence[Callable[[], T]]) -> list[T]:
    return [task() for task in tasks]


def _start(task: Callable[[], object]) -> tuple[int, int] | None:
    """Fork a child that runs `task` and writes its pickled result to a pipe.

    Returns (pid, read end of the pipe), or None when no child could be made (the task
    then runs here, in turn)."""
    for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
        with contextlib.suppress(Exception):
            stream.flush()
    try:
        read_fd, write_fd = os.pipe()
    except OSError:
        return None
    try:
        with _quiet_fork_warning():
            pid = os.fork()
    except OSError:
        os.close(read_fd)
        os.close(write_fd)
        return None
    if pid == 0:  # the child: never returns into the parent's stack
        code = 1
        try:
            os.close(read_fd)
            _send(write_fd, task())
            code = 0
        except BaseException:
            pass
        finally:
            os._exit(code)
    os.close(write_fd)
    return pid, read_fd


def _collect(child: tuple[int, int] | None) -> tuple[bool, object]:
    """(True, result) of a child that ran its task; (False, None) otherwise."""
    if child is None:
        return False, None
    return _receive(child[1])


def _send(fd: int, value: object) -> None:
    """Write `value` pickled, with its length first; `fd` is closed whatever happens (a
    value that cannot be pickled leaves the reader an empty, so failed, message)."""
    with os.fdopen(fd, "wb") as pipe:
        data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        pipe.write(len(data).to_bytes(8, "little"))
        pipe.write(data)


def _receive(fd: int) -> tuple[bool, object]:
    """(True, value) sent by `_send` on the other end of `fd` (read to its end, not
    closed); (False, None) when it did not arrive whole."""
    with os.fdopen(fd, "rb", closefd=False) as pipe:
        data = pipe.read()
    if len(data) < 8 or int.from_bytes(data[:8], "little") != len(data) - 8:
        return False, None
    try:
        return True, pickle.loads(data[8:])
    except Exception:
        return False, None


class Standby:
    """A forked copy of this process that gets ready (`prepare`, e.g. imports) while this
    one goes on working, then runs one call sent to it with `run`.

    `vag process` makes one before its pipeline, to import matplotlib and the report on the
    second CPU while the first detects slips; the report is then drawn there from the
    written files. Use it as a context manager, or call `close`. Where children are not
    forked (`FORK_OK`), or the fork fails, nothing is made and `run` calls here.
    """

    def __init__(self, prepare: Callable[[], object]) -> None:
        self._child: tuple[int, int] | None = None
        self._request_fd: int | None = None
        if not FORK_OK:
            return
        request_r, request_w = os.pipe()

        def serve() -> object:
            os.close(request_w)  # this end is the parent's
            prepare()
            ok, call = _receive(request_r)
            os.close(request_r)
            if not ok:  # no request (the parent stopped, or ended without a report)
                raise EOFError
            function, args, kwargs = call
            return function(*args, **kwargs)

        self._child = _start(serve)
        if self._child is None:
            os.close(request_w)
        else:
            self._request_fd = request_w
        os.close(request_r)

    def run(self, function: Callable[..., T], *args: object, **kwargs: object) -> T:
        """``function(*args, **kwargs)``, in the child when it is ready and works; here
        otherwise (so an error is raised from here, as without a child)."""
        child, fd = self._child, self._request_fd
        self._request_fd = None  # `_send` closes it
        if child is not None and fd is not None:
            try:
                _send(fd, (function, args, kwargs))
            except (OSError, pickle.PicklingError, TypeError, AttributeError):
                pass  # not sent (the child then stops): run it here
            else:
                ok, value = _receive(child[1])
                if ok:
                    return value  # type: ignore[return-value]
        return function(*args, **kwargs)

    def close(self) -> None:
        """Stop the child (if it still runs) and reap it."""
        if self._request_fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._request_fd)
            self._request_fd = None
        _stop(self._child)
        self._child = None

    def __enter__(self) -> Standby:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _stop(child: tuple[int, int] | None) -> None:
    """Close the pipe and reap the child (killed first if it is still running)."""
    if child is None:
        return
    pid, read_fd = child
    with contextlib.suppress(OSError):
        os.close(read_fd)
    with contextlib.suppress(OSError):
        done, _ = os.waitpid(pid, os.WNOHANG)
        if done == 0:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)


@contextlib.contextmanager
def _quiet_fork_warning() -> Iterator[None]:
    """Python 3.12+ warns on fork() in a process with threads (numpy's BLAS pool counts);
    the child only draws and exits, with nothing of those threads' work."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        yield
