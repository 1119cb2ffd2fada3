"""Atomic writes: complete files with normal permissions, nothing left behind on failure."""
from __future__ import annotations

import os
import stat

import pytest

from motionzoo._io import atomic_open, atomic_path


def test_atomic_open_writes_a_file_with_umask_permissions(tmp_path):
    target = tmp_path / "table.md"
    with atomic_open(target, "w") as handle:
        handle.write("| a |")
    assert target.read_text() == "| a |"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    assert os.listdir(tmp_path) == ["table.md"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "model.keras"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target, suffix=".keras") as tmp:
            assert tmp.suffix == ".keras" and tmp.parent == tmp_path
            tmp.write_text("half")
            raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["model.keras"]
