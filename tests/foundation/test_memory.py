"""vag._memory: the freed heap handed back after a long session's detection."""

import platform

import numpy as np
import pytest

from vag import _memory


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="malloc_trim is glibc's")
def test_glibc_trim_is_found_and_returns_freed_pages():
    assert _memory._malloc_trim() is not None
    # many small blocks freed (what the burst tracking leaves): their pages go back
    blocks = [np.ones(64) for _ in range(200_000)]
    del blocks
    assert _memory.release_free_heap() is True


def test_without_the_c_library_function_nothing_happens(monkeypatch):
    monkeypatch.setattr(_memory, "_malloc_trim", lambda: None)
    assert _memory.release_free_heap() is False
