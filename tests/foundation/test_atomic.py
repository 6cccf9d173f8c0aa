"""Atomic outputs: complete or absent, never half-written, with ordinary permissions."""

from __future__ import annotations

import os
import stat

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
