"""Atomic output: write to a temporary name beside the target, then rename.

A reader never sees a half-written file under the final name, and an interrupted
write leaves the previous output (if any) untouched.

Temporary names are hidden and say which process made them:
``.NAME.HOST~PID.RANDOM.tmp`` (``.old`` for the previous version of a folder being
replaced). A process killed outright (SIGKILL, power cut, the OOM killer) cannot remove
its own; the next write of the same target does (`remove_stale_temporaries`).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

#: The part of a temporary name after ``.NAME.``: its owner and kind.
_OWNED = re.compile(r"(?P<host>[A-Za-z0-9-]+)~(?P<pid>[0-9]+)\.[^.]+\.(?P<kind>tmp|old)"
                    r"(?:\.[A-Za-z0-9]+)?")


def _parse(name: str) -> tuple[str, re.Match[str]] | None:
    """(NAME, owner match) of a temporary's name ``.NAME.HOST~PID.RANDOM.tmp``, or None."""
    parts = name.split(".")
    for i in range(2, len(parts)):
        match = _OWNED.fullmatch(".".join(parts[i:]))
        if match:
            return ".".join(parts[1:i]), match
    return None


def target_of(path: str | os.PathLike[str]) -> Path | None:
    """The target that temporary `path` (``.NAME.HOST~PID.RANDOM.tmp``) stands for."""
    path = Path(path)
    parsed = _parse(path.name)
    return None if parsed is None else path.with_name(parsed[0])


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname()) or "host"


def _prefix(path: Path) -> str:
    return f".{path.name}.{_host()}~{os.getpid()}."


def _alive(pid: int) -> bool:
    """Whether process `pid` of this machine is running (a zombie is not).

    On Windows every process counts as alive (signal 0 is CTRL_C_EVENT there, not a
    check), so nothing is ever removed as stale.
    """
    if pid == os.getpid() or os.name == "nt":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process, or one we may not signal: alive
        return True
    try:  # killed, but not yet reaped by its parent (or never, by a container's init)
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rpartition(b")")[2].split()[0] not in (b"Z", b"X")
    except (OSError, IndexError):
        return True


def remove_stale_temporaries(path: str | os.PathLike[str]) -> list[Path]:
    """Remove what dead processes of this host left beside `path`; return what went.

    Only temporaries of `path` itself (``.NAME.HOST~PID.*``) whose HOST is this machine
    and whose PID is no longer running are touched: a live writer's (here or on another
    machine sharing the folder) are left alone. A ``.old`` folder whose target is missing
    (the writer was killed between the two renames of `atomic_dir`) is first put back,
    so the last complete output is never lost.
    """
    path = Path(path)
    prefix, host = f".{path.name}.", _host()
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return []
    removed = []
    for entry in entries:
        parsed = _parse(entry.name) if entry.name.startswith(prefix) else None
        if parsed is None or parsed[0] != path.name:
            continue
        match = parsed[1]
        if match["host"] != host or _alive(int(match["pid"])):
            continue
        stale = Path(entry.path)
        with contextlib.suppress(OSError):
            if match["kind"] == "old" and not os.path.lexists(path) \
                    and (stale / path.name).exists():
                os.replace(stale / path.name, path)
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(stale)
            else:
                stale.unlink()
            removed.append(stale)
    return removed


def _umask() -> int:
    """The process's umask, read without changing it where the system allows.

    ``os.umask`` can only be read by setting it; between the two calls another thread
    (a Dask worker runs sessions in threads) would create files with mode 0666. Linux
    shows it in /proc/self/status.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o077)  # elsewhere: set and restore, briefly the strictest mask
    os.umask(mask)
    return mask


def _tmp_name(path: Path, suffix: str = "") -> Path:
    """A new empty file beside `path`, with the permissions a plain ``open`` would give.

    ``mkstemp`` creates files readable by the owner only; outputs are meant to be shared
    (reports for a lab), so the usual umask-based mode is restored.
    """
    fd, name = tempfile.mkstemp(prefix=_prefix(path), suffix=f".tmp{suffix}", dir=path.parent)
    os.fchmod(fd, 0o666 & ~_umask())
    os.close(fd)
    return Path(name)


def _tmp_dir(path: Path, suffix: str) -> Path:
    name = tempfile.mkdtemp(prefix=_prefix(path), suffix=suffix, dir=path.parent)
    os.chmod(name, 0o777 & ~_umask())
    return Path(name)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to `path`; rename it onto `path` on success.

    On any exception the temporary file is removed and `path` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    tmp = _tmp_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write `data` to `path` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary directory; on success it replaces `path` as a whole.

    Used for output folders whose files belong together (a processed session): either
    the complete new set is in place or the old one is.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    tmp = _tmp_dir(path, ".tmp")
    old = None
    try:
        yield tmp
        if path.exists():
            old = _tmp_dir(path, ".old")
            os.replace(path, old / path.name)
        os.replace(tmp, path)
    except BaseException:  # an error or an interrupt, at any point of the swap
        if old is not None:
            kept = old / path.name
            if os.path.lexists(kept) and not os.path.lexists(path):
                os.replace(kept, path)  # the new one did not land: the old one goes back
            if not os.path.lexists(kept) or os.path.lexists(path):
                shutil.rmtree(old, ignore_errors=True)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
