"""Writing a new rosbag2 bag: the input's messages copied and the compass's topics added,
built in a temporary folder and renamed into place, so a failure never leaves a half-written bag.

The temporary folder ``.OUT.PID.XXXXXXXX.tmp`` names the process writing it: a killed run's
folder is removed by the next run to the same output once that process is gone."""

from __future__ import annotations

import contextlib
import os
import queue
import shutil
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import remove_stale_temporaries, temporary_prefix
from ..errors import BagError


def storage_for(path: Path) -> str:
    """``mcap`` for a ``.mcap`` output name, else ``sqlite3``."""
    return "mcap" if path.suffix == ".mcap" else "sqlite3"


class BagWriterThread:
    """A rosbag2 writer owned by one background thread (sqlite3 connections are bound to the
    thread that made them): ``add_connection`` and friends wait for the thread, ``write``
    queues, so storing the copied frames overlaps with the compass. A write's error is
    re-raised on the next call."""

    def __init__(self, writer: Any, depth: int = 16):
        self.writer = writer
        self._q: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="bag-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while (item := self._q.get()) is not None:
            fn, args, box = item
            try:
                result = fn(*args)
                if box is not None:
                    box.append((result, None))
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                if box is None:
                    self._error = self._error or exc
                else:
                    box.append((None, exc))
            finally:
                self._q.task_done()

    def call(self, fn: Any, *args: Any) -> Any:
        """Run ``fn(*args)`` in the writer's thread and return its result."""
        if self._error is not None:
            raise self._error
        box: list[tuple[Any, BaseException | None]] = []
        self._q.put((fn, args, box))
        self._q.join()
        if self._error is not None:  # a queued write failed while this call waited
            raise self._error
        result, exc = box[0]
        if exc is not None:
            raise exc
        return result

    def add_connection(self, *args: Any, **kwargs: Any) -> Any:
        return self.call(lambda: self.writer.add_connection(*args, **kwargs))

    def write(self, connection: Any, timestamp: int, data: bytes | memoryview) -> None:
        if self._error is not None:
            raise self._error
        self._q.put((self.writer.write, (connection, timestamp, data), None))

    def stop(self) -> None:
        self._q.put(None)
        self._thread.join()


@contextlib.contextmanager
def new_bag(
    path: str | Path, storage: str | None = None, info: Callable[[str], object] | None = None
) -> Iterator[BagWriterThread]:
    """A writer for a new rosbag2 folder ``path``, written atomically.

    The bag is written in a temporary folder beside ``path`` and renamed to ``path`` when the
    block ends without an exception; on an exception nothing is left behind. Temporary folders
    of ``path`` whose process is gone (a killed run) are removed first, each with an ``info`` line.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    target = Path(path)
    if target.exists():
        raise BagError(f"output bag {target} exists already; give a new name or remove it")
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage or storage_for(target)]
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(target, info)
        tmp_root = Path(tempfile.mkdtemp(prefix=temporary_prefix(target), suffix=".tmp", dir=target.parent))
    except OSError as exc:
        raise BagError(f"cannot write {target}: {exc.strerror or exc}; check the folder and permissions") from exc
    inner = tmp_root / target.name  # the bag's own name, so its storage file is named after it
    owner: BagWriterThread | None = None
    try:
        owner = BagWriterThread(Writer(inner, version=Writer.VERSION_LATEST, storage_plugin=plugin))
        owner.call(owner.writer.open)
        try:
            yield owner
        except BaseException:
            with contextlib.suppress(BaseException):
                owner.call(owner.writer.close)
            raise
        owner.call(owner.writer.close)
        if target.exists():
            raise BagError(f"output bag {target} appeared while writing; not replacing it")
        os.replace(inner, target)
    except WriterError as exc:
        raise BagError(f"cannot write bag {target}: {exc}") from exc
    except OSError as exc:
        raise BagError(f"cannot write bag {target}: {exc.strerror or exc}; check the path and free space") from exc
    finally:
        if owner is not None:
            owner.stop()
        shutil.rmtree(tmp_root, ignore_errors=True)


class BagCopier:
    """Copies a reader's connections into a new bag (ROS 1 messages converted to CDR)."""

    def __init__(self, reader: Any, writer: BagWriterThread):
        from rosbags.convert.converter import create_connections_converters

        self.writer = writer
        self._conns, self._convert = writer.call(create_connections_converters, reader.connections, None, reader, writer.writer)

    def write(self, conn: Any, log_ns: int, raw: bytes) -> None:
        """Copy one message; :class:`UnreadableMessage` when it cannot be converted (the bag's
        own writing errors pass through as they are)."""
        try:
            data = self._convert[conn.msgtype](raw)
        except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds for a malformed message
            raise UnreadableMessage(f"{conn.topic} message cannot be converted ({type(exc).__name__})") from exc
        self.writer.write(self._conns[(conn.id, conn.owner)], log_ns, data)


class UnreadableMessage(Exception):
    """A message of the input bag that cannot be read or converted (one bad item, not the end)."""


POSE_TOPIC = "/visual_compass/pose"
CONFIDENCE_TOPIC = "/visual_compass/confidence"
FIELD_SIDE_TOPIC = "/visual_compass/field_side"
FUSED_POSE_TOPIC = "/visual_compass/fused_pose"
FLIP_TOPIC = "/visual_compass/flip_probability"


class CompassTopics:
    """The compass's topics in an output bag: the pose (``PoseWithCovarianceStamped``), the
    confidence and, for the absolute compass, P(facing the opponent half) (``std_msgs/Float32``)."""

    def __init__(self, writer: Any, field_side: bool = True):
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.ROS2_HUMBLE)
        self.writer = writer
        pose_type, float_type = "geometry_msgs/msg/PoseWithCovarianceStamped", "std_msgs/msg/Float32"
        self._pose = writer.add_connection(POSE_TOPIC, pose_type, typestore=self.store)
        self._confidence = writer.add_connection(CONFIDENCE_TOPIC, float_type, typestore=self.store)
        self._side = writer.add_connection(FIELD_SIDE_TOPIC, float_type, typestore=self.store) if field_side else None

    def add_fused(self) -> None:
        """Also publish the fused heading (``bag run --fuse``) and its flip probability."""
        pose_type, float_type = "geometry_msgs/msg/PoseWithCovarianceStamped", "std_msgs/msg/Float32"
        self._fused = self.writer.add_connection(FUSED_POSE_TOPIC, pose_type, typestore=self.store)
        self._flip = self.writer.add_connection(FLIP_TOPIC, float_type, typestore=self.store)

    def write_fused(self, log_ns: int, pose: Any, flip_probability: float) -> None:
        self._write_pose(self._fused, log_ns, pose)
        float32 = self.store.types["std_msgs/msg/Float32"]
        self.writer.write(
            self._flip, log_ns, self.store.serialize_cdr(float32(data=float(flip_probability)), "std_msgs/msg/Float32")
        )

    def write(self, log_ns: int, pose: Any | None, confidence: float, p_opponent_half: float | None) -> None:
        """Write one frame's messages; ``pose`` is a :class:`viscompass.ros.pose.PoseFields` or ``None``."""
        float32 = self.store.types["std_msgs/msg/Float32"]
        if pose is not None:
            self._write_pose(self._pose, log_ns, pose)
        self.writer.write(
            self._confidence, log_ns, self.store.serialize_cdr(float32(data=float(confidence)), "std_msgs/msg/Float32")
        )
        if self._side is not None and p_opponent_half is not None:
            self.writer.write(
                self._side, log_ns, self.store.serialize_cdr(float32(data=float(p_opponent_half)), "std_msgs/msg/Float32")
            )

    def _write_pose(self, connection: Any, log_ns: int, pose: Any) -> None:
        """One ``PoseWithCovarianceStamped`` on ``connection``."""
        t = self.store.types
        sec, nanosec = divmod(int(pose.stamp_ns), 1_000_000_000)
        header = t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=pose.frame_id
        )
        qx, qy, qz, qw = pose.quaternion
        geometry = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=pose.x, y=pose.y, z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )
        msg = t["geometry_msgs/msg/PoseWithCovarianceStamped"](
            header=header,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=geometry, covariance=np.asarray(pose.covariance, np.float64)),
        )
        self.writer.write(connection, log_ns, self.store.serialize_cdr(msg, "geometry_msgs/msg/PoseWithCovarianceStamped"))
