"""Atomic writes: a write that fails midway leaves the old file and no temporary file."""

from __future__ import annotations

import shutil

import pytest

import viscompass.absolute.mapfile as mapfile
from tests.support.cli import listing
from viscompass.errors import ViscompassError


def test_write_failure_midway_leaves_no_temp_and_keeps_old_map(capsys, tmp_path, orb_map_file, small_map_dataset, monkeypatch):
    """A write that fails after the temporary file was opened (disk full at fsync)."""
    import viscompass.atomic as atomic

    target = tmp_path / "m.vcmap"
    shutil.copyfile(orb_map_file, target)
    before = target.read_bytes()

    def disk_full(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", disk_full)
    with pytest.raises(ViscompassError, match="cannot write .*m.vcmap: No space left"):
        mapfile.save_map(mapfile.load_map(orb_map_file), target)
    assert target.read_bytes() == before
    assert listing(tmp_path) == ["m.vcmap"]
