"""Atomic output: write to a temporary name beside the target, then rename.

A reader never sees a half-written file under the final name, and an interrupted
write leaves the previous output (if any) untouched.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path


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
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=path.parent)
    os.fchmod(fd, 0o666 & ~_umask())
    os.close(fd)
    return Path(name)


def _tmp_dir(path: Path, suffix: str) -> Path:
    name = tempfile.mkdtemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.chmod(name, 0o777 & ~_umask())
    return Path(name)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to `path`; rename it onto `path` on success.

    On any exception the temporary file is removed and `path` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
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
    tmp = _tmp_dir(path, ".tmp")
    try:
        yield tmp
        old = None
        if path.exists():
            old = _tmp_dir(path, ".old")
            os.replace(path, old / path.name)
        os.replace(tmp, path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
