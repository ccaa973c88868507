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


def test_a_killed_writer_keeps_the_old_file_and_the_next_write_removes_its_temporary(tmp_path):
    """``kill -9`` between the temporary file's write and its rename."""
    import os
    import signal
    import subprocess
    import sys

    from viscompass.atomic import remove_stale_temporaries, write_bytes_atomic

    target = tmp_path / "out.csv"
    target.write_bytes(b"old\n")
    writer = (
        "import sys, time\n"
        "from viscompass.atomic import atomic_writer\n"
        "with atomic_writer(sys.argv[1]) as f:\n"
        "    f.write(b'new, half written'); f.flush(); print('written', flush=True); time.sleep(60)\n"
    )
    child = subprocess.Popen([sys.executable, "-c", writer, str(target)], stdout=subprocess.PIPE)
    assert child.stdout is not None and child.stdout.readline() == b"written\n"
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=10)
    left = [p for p in tmp_path.iterdir() if p != target]
    assert target.read_bytes() == b"old\n" and [p.name.split(".")[3] for p in left] == [str(child.pid)]
    other = tmp_path / f".other.csv.{child.pid}.x.tmp"  # another target's temporary is not touched
    other.write_bytes(b"")
    mine = tmp_path / f".out.csv.{os.getpid()}.y.tmp"  # nor one of a live process
    mine.write_bytes(b"")
    write_bytes_atomic(target, b"new\n")
    assert target.read_bytes() == b"new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out.csv", other.name, mine.name])
    assert remove_stale_temporaries(target) == []
