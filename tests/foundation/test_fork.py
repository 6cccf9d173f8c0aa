"""`vag._fork`: tasks side by side in forked children, with the same results as in turn."""

from __future__ import annotations

import os
import signal

import pytest

from vag._fork import FORK_OK, Standby, available_cpus, run_tasks

pytestmark = pytest.mark.skipif(not FORK_OK, reason="forks on Linux only")

PARENT = os.getpid()
#: Set by `_prepare` in the process that ran it.
PREPARED: list[int] = []


def _pid() -> int:
    return os.getpid()


def _big() -> bytes:
    return bytes(range(256)) * 8192  # 2 MiB: many times a pipe's buffer


def _fails_in_child() -> str:
    if os.getpid() != PARENT:
        raise RuntimeError("child only")
    return "here"


def _killed_in_child() -> str:
    if os.getpid() != PARENT:
        os.kill(os.getpid(), signal.SIGKILL)
    return "here"


def _always_fails() -> None:
    raise ValueError("bad input file x.h5")


def _prepare() -> None:
    PREPARED.append(os.getpid())


def _prepare_fails() -> None:
    raise RuntimeError("cannot import")


def _where(tag: str, *, times: int = 1) -> tuple[str, int, list[int]]:
    return tag * times, os.getpid(), list(PREPARED)


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_results_in_order_and_equal_to_running_in_turn():
    tasks = [_big, _pid, lambda: [1.5, None, "x"], _big, lambda: {"a": b"\x00" * 70_000}]
    serial = run_tasks(tasks, workers=1)
    parallel = run_tasks(tasks, workers=3)
    assert serial[0] == parallel[0] == parallel[3] == _big()
    assert parallel[2] == [1.5, None, "x"] and parallel[4] == {"a": b"\x00" * 70_000}
    assert serial[1] == PARENT


def test_tasks_are_dealt_in_turn_to_this_process_and_children():
    pids = run_tasks([_pid] * 5, workers=2)
    assert pids[0] == pids[2] == pids[4] == PARENT  # tasks 0, 2, 4 here
    assert pids[1] == pids[3] != PARENT  # 1 and 3 in one child
    assert _gone(pids[1])  # reaped, not a zombie


def test_a_task_that_fails_in_its_child_is_run_here():
    assert run_tasks([_pid, _fails_in_child], workers=2) == [PARENT, "here"]


def test_a_child_killed_by_a_signal_costs_only_time():
    assert run_tasks([_pid, _killed_in_child], workers=2) == [PARENT, "here"]


def test_an_error_is_raised_from_here_as_in_turn():
    for workers in (1, 2):
        with pytest.raises(ValueError, match=r"bad input file x\.h5"):
            run_tasks([_pid, _always_fails], workers=workers)


def test_one_worker_or_one_task_makes_no_child():
    assert run_tasks([_pid, _pid], workers=1) == [PARENT, PARENT]
    assert run_tasks([_pid], workers=4) == [PARENT]
    assert run_tasks([], workers=4) == []


def test_standby_prepares_and_runs_the_call_in_the_child():
    with Standby(_prepare) as standby:
        text, pid, prepared = standby.run(_where, "ab", times=2)
    assert text == "abab"
    assert pid != PARENT and prepared == [pid]  # prepared there, not here
    assert PREPARED == []
    assert _gone(pid)


def test_standby_that_failed_to_prepare_runs_the_call_here():
    with Standby(_prepare_fails) as standby:
        assert standby.run(_where, "x") == ("x", PARENT, [])


def test_standby_raises_a_calls_error_from_here():
    with Standby(_prepare) as standby, pytest.raises(ValueError, match=r"x\.h5"):
        standby.run(_always_fails)


def test_a_call_that_cannot_be_pickled_runs_here():
    with Standby(_prepare) as standby:
        assert standby.run(lambda: os.getpid()) == PARENT


def test_standby_closed_unused_leaves_no_child():
    standby = Standby(_prepare)
    pid = standby._child[0]
    standby.close()
    assert _gone(pid)
    assert standby.run(_where, "y") == ("y", PARENT, [])  # after close: here


def test_available_cpus_is_positive():
    assert available_cpus() >= 1


def test_where_children_are_not_forked_everything_runs_here(monkeypatch):
    monkeypatch.setattr("vag._fork.FORK_OK", False)
    assert run_tasks([_pid] * 3, workers=3) == [PARENT] * 3
    with Standby(_prepare) as standby:
        assert standby.run(_where, "z") == ("z", PARENT, [])
    assert PREPARED == []


def test_any_failure_runs_everything_again_in_turn_with_its_first_error():
    """In turn task 1 fails first; dealt to two processes, task 2 fails first (here)."""
    def second() -> None:
        raise KeyError("second")

    def first() -> None:
        raise OSError("first")

    with pytest.raises(OSError, match="first"):
        run_tasks([_pid, first, second], workers=2)
