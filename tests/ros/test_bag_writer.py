"""The atomic bag writer: a failed write never leaves a bag that looks complete."""

from pathlib import Path

import pytest
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

from viscompass.errors import BagError
from viscompass.ros.bag_writer import new_bag


def test_a_write_failing_among_the_last_queued_ones_leaves_no_bag(tmp_path: Path, monkeypatch) -> None:
    original = Writer.write
    calls = {"n": 0}

    def flaky(self, connection, timestamp, data):  # the disk fills up at the 4th message
        calls["n"] += 1
        if calls["n"] == 4:
            raise OSError(28, "No space left on device")
        return original(self, connection, timestamp, data)

    monkeypatch.setattr(Writer, "write", flaky)
    store = get_typestore(Stores.ROS2_HUMBLE)
    msg = store.types["std_msgs/msg/Float32"]
    out = tmp_path / "out_bag"
    with pytest.raises(BagError, match="No space left"):
        with new_bag(out) as writer:
            connection = writer.add_connection("/x", "std_msgs/msg/Float32", typestore=store)
            for i in range(6):  # queued: the failure happens while close() waits
                writer.write(connection, i, store.serialize_cdr(msg(data=float(i)), "std_msgs/msg/Float32"))
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_stale_temporary_folders_of_killed_runs_are_removed(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()  # a process that is gone, like a killed run
    dead, alive = child.pid, os.getpid()
    stale = tmp_path / f".out_bag.{dead}.abcd1234.tmp"
    (stale / "out_bag").mkdir(parents=True)
    (stale / "out_bag" / "out_bag.db3").write_bytes(b"x" * 1000)
    live = tmp_path / f".out_bag.{alive}.efgh5678.tmp"  # a run still writing
    other = tmp_path / f".other_bag.{dead}.abcd1234.tmp"  # another output's
    live.mkdir()
    other.mkdir()
    infos: list[str] = []
    store = get_typestore(Stores.ROS2_HUMBLE)
    with new_bag(tmp_path / "out_bag", info=infos.append) as writer:
        writer.add_connection("/x", "std_msgs/msg/Float32", typestore=store)
    assert not stale.exists() and live.is_dir() and other.is_dir()
    assert infos == [f"removed {stale}, left by an interrupted run (process {dead} is gone)"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, other.name, "out_bag"])
