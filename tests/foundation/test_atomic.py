"""Atomic outputs: complete or absent, never half-written, with ordinary permissions."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vag import _atomic
from vag._atomic import atomic_dir, atomic_path, write_text


def test_write_text_replaces_only_on_success(tmp_path):
    target = tmp_path / "a.txt"
    write_text(target, "one")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert target.read_text() == "one"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


@pytest.mark.parametrize(("mask", "file_mode", "dir_mode"),
                         [(0o022, 0o644, 0o755), (0o027, 0o640, 0o750)])
def test_outputs_get_umask_permissions(tmp_path, mask, file_mode, dir_mode):
    old = os.umask(mask)
    try:
        write_text(tmp_path / "r.txt", "x")
        with atomic_dir(tmp_path / "d") as d:
            (d / "f").write_text("y")
        assert _atomic._umask() == mask
        assert os.umask(mask) == mask  # reading it left it as it was
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "r.txt").stat().st_mode) == file_mode
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == dir_mode


def test_atomic_dir_swaps_whole_folder(tmp_path):
    out = tmp_path / "out"
    with atomic_dir(out) as d:
        (d / "summary.json").write_text("{}")
        (d / "old-only.csv").write_text("")
    with pytest.raises(KeyboardInterrupt), atomic_dir(out) as d:
        (d / "summary.json").write_text('{"new": 1}')
        raise KeyboardInterrupt
    assert sorted(p.name for p in out.iterdir()) == ["old-only.csv", "summary.json"]
    with atomic_dir(out) as d:
        (d / "summary.json").write_text('{"new": 2}')
    assert [p.name for p in out.iterdir()] == ["summary.json"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _stale(parent: Path, name: str, kind: str, *, host: str | None = None,
           pid: int | None = None, suffix: str = "") -> Path:
    host = host or _atomic._host()
    return parent / f".{name}.{host}~{pid or _dead_pid()}.k3j_9x2a.{kind}{suffix}"


def test_a_killed_writers_temporaries_go_with_the_next_write(tmp_path):
    """SIGKILL leaves hidden temporaries; the next write of that target removes them."""
    dead = _dead_pid()
    out = tmp_path / "S01"
    left = _stale(tmp_path, "S01", "tmp", pid=dead)
    (left / "figures").mkdir(parents=True)
    (left / "summary.json").write_text("{half")
    table = _stale(tmp_path, "cohort.csv", "tmp", pid=dead)
    table.write_text("subject_id\n")
    session = _stale(tmp_path, "S02.h5", "tmp", pid=dead, suffix=".h5")
    session.write_bytes(b"\x89HDF")
    # Not stale: a live process's (the test runner's parent), another machine's, another
    # target's, and anything not named like a temporary of vag's.
    live = _stale(tmp_path, "S01", "tmp", pid=os.getppid())
    live.mkdir()
    remote = _stale(tmp_path, "S01", "tmp", host="other-host", pid=dead)
    remote.mkdir()
    other = _stale(tmp_path, "S01b", "tmp", pid=dead)
    other.mkdir()
    (tmp_path / ".S01.notes").write_text("a user's file")

    with atomic_dir(out) as d:
        (d / "summary.json").write_text("{}")
    write_text(tmp_path / "cohort.csv", "subject_id\nS01\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["S01", "cohort.csv", session.name, live.name, remote.name, other.name, ".S01.notes"])
    assert _atomic.remove_stale_temporaries(tmp_path / "S02.h5") == [session]
    assert not session.exists()


def test_a_folder_replaced_when_the_writer_died_is_put_back(tmp_path):
    """Killed between atomic_dir's two renames: the old outputs are in a .old folder."""
    out = tmp_path / "S01"
    old = _stale(tmp_path, "S01", "old")
    (old / "S01").mkdir(parents=True)
    (old / "S01" / "summary.json").write_text('{"complete": true}')
    new = _stale(tmp_path, "S01", "tmp", pid=int(old.name.split("~")[1].split(".")[0]))
    new.mkdir()
    (new / "summary.json").write_text('{"complete": "maybe"}')
    assert sorted(_atomic.remove_stale_temporaries(out)) == sorted([old, new])
    assert (out / "summary.json").read_text() == '{"complete": true}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["S01"]


def test_a_killed_process_not_yet_reaped_counts_as_dead():
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        assert _atomic._alive(proc.pid)
        proc.kill()
        deadline = time.monotonic() + 10
        while _atomic._alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.01)  # a zombie until we reap it below
        assert not _atomic._alive(proc.pid)
        assert proc.poll() == -9  # it was a zombie, not gone: only now reaped
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.parametrize(("call", "renamed", "exc"), [
    # The new folder onto the target fails (EBUSY, EXDEV, ...): nothing renamed.
    (2, False, OSError(16, "Device or resource busy")),
    # Ctrl-C as the old folder's move aside returns (it happened).
    (1, True, KeyboardInterrupt()),
])
def test_a_swap_that_fails_or_is_interrupted_puts_the_old_folder_back(tmp_path, monkeypatch,
                                                                      call, renamed, exc):
    out = tmp_path / "out"
    with atomic_dir(out) as d:
        (d / "summary.json").write_text('{"old": 1}')
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) != call:
            return real(src, dst)
        if renamed:
            real(src, dst)
        raise exc

    monkeypatch.setattr(_atomic.os, "replace", replace)
    with pytest.raises(type(exc)), atomic_dir(out) as d:
        (d / "summary.json").write_text('{"new": 1}')
    monkeypatch.setattr(_atomic.os, "replace", real)
    assert (out / "summary.json").read_text() == '{"old": 1}'
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no .old or .tmp left
