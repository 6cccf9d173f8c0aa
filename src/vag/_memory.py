"""Giving freed heap memory back to the system between the stages of a long session.

Detection of a long session frees most of what it allocated (the candidates' per-block
arrays, the burst tracking's Python objects), but glibc's malloc keeps the freed pages of
its heap and arenas: on the two-hour benchmark session (`benchmarks/bench_long.py`) about
a quarter of the resident memory after detection was free heap, still counted in the
peak the report then adds to. ``malloc_trim(0)`` returns it. Elsewhere (macOS, musl,
Windows) this does nothing.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    try:  # the symbols the interpreter is linked with (libc among them)
        trim = getattr(ctypes.CDLL(None), "malloc_trim", None)
    except (OSError, TypeError):
        return None
    if trim is None:  # not glibc
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


def release_free_heap() -> bool:
    """Return the heap's free pages to the system; True when the C library could."""
    trim = _malloc_trim()
    return bool(trim(0)) if trim is not None else False
