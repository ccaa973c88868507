"""Recorded bags: ROS 1 ``.bag`` files and rosbag2 folders (sqlite3 or mcap), via ``rosbags``.

Reading: the topic table (``bag info``), image frames, the camera from ``camera_info``, and
the robot's heading per frame from tf, an odometry/pose topic or a CSV (``bag map``). Writing:
a new rosbag2 folder with the input's messages plus the compass's, built in a temporary folder
and renamed into place, so a failure never leaves a half-written bag.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import queue
import shutil
import struct
import tempfile
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar

import numpy as np

from ..camera import CameraModel, CameraMount
from ..errors import BagError, ViscompassError
from ..geometry import wrap_2pi
from ..ros.tf import TfBuffer
from .rosmsg import camera_from_info_msg, image_from_msg, stamp_to_ns, yaw_from_quaternion

T = TypeVar("T")
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
TF_TYPE = "tf2_msgs/msg/TFMessage"
#: Message types with an orientation, and how to reach it.
POSE_TYPES = {
    "nav_msgs/msg/Odometry": lambda m: m.pose.pose.orientation,
    "geometry_msgs/msg/PoseStamped": lambda m: m.pose.orientation,
    "geometry_msgs/msg/PoseWithCovarianceStamped": lambda m: m.pose.pose.orientation,
    "geometry_msgs/msg/TransformStamped": lambda m: m.transform.rotation,
}


def _rosbags() -> Any:
    try:
        import rosbags.highlevel as highlevel
    except ImportError as exc:  # pragma: no cover - part of the ros extra
        raise ViscompassError("bag support needs rosbags: pip install 'viscompass[ros]'") from exc
    return highlevel


def bag_path(path: str | Path) -> Path:
    """The path ``rosbags`` opens: a ``.bag`` file or a rosbag2 folder (a storage file inside one
    is taken as its folder). Raises :class:`BagError` with the fix when it is neither."""
    p = Path(path)
    if not p.exists():
        raise BagError(f"bag {p} does not exist; give a ROS 1 .bag file or a rosbag2 folder (with metadata.yaml)")
    if p.is_file() and p.suffix == ".bag":
        return p
    if p.is_file() and p.suffix in (".db3", ".mcap") and (p.parent / "metadata.yaml").is_file():
        return p.parent
    if p.is_dir() and (p / "metadata.yaml").is_file():
        return p
    if p.is_dir():
        raise BagError(f"{p} is a folder without metadata.yaml; give a rosbag2 folder as 'ros2 bag record' writes it")
    raise BagError(f"{p} is not a bag; give a ROS 1 .bag file or a rosbag2 folder (sqlite3 or mcap with metadata.yaml)")


@contextlib.contextmanager
def open_bag(path: str | Path) -> Iterator[Any]:
    """An open ``rosbags.highlevel.AnyReader``; reading problems become :class:`BagError`."""
    highlevel = _rosbags()
    p = bag_path(path)
    try:
        reader = highlevel.AnyReader([p])
        reader.open()
    except (highlevel.AnyReaderError, OSError, ValueError, KeyError) as exc:
        raise BagError(f"cannot read bag {path}: {exc}; check that it is a complete ROS 1 or rosbag2 recording") from exc
    try:
        yield reader
    finally:
        reader.close()


@dataclass(frozen=True)
class TopicRow:
    """One line of ``bag info``."""

    topic: str
    msgtype: str
    count: int
    image_size: tuple[int, int] | None = None  # width, height of the first frame
    encoding: str = ""


def topic_table(reader: Any) -> list[TopicRow]:
    """Topics, types, message counts and, for image topics, the first frame's size and encoding."""
    rows = []
    for name, info in sorted(reader.topics.items()):
        size, encoding = None, ""
        if info.msgtype in IMAGE_TYPES and info.msgcount:
            for _conn, _t, raw in reader.messages(connections=info.connections):
                try:
                    msg = reader.deserialize(raw, info.msgtype)
                    if hasattr(msg, "encoding"):
                        size, encoding = (int(msg.width), int(msg.height)), str(msg.encoding)
                    else:
                        image = image_from_msg(msg)
                        size, encoding = (image.shape[1], image.shape[0]), f"compressed {msg.format}".strip()
                except Exception:  # noqa: BLE001 - a bad first frame only leaves the size empty
                    pass
                break
        rows.append(TopicRow(name, str(info.msgtype), int(info.msgcount), size, encoding))
    return rows


def _available(reader: Any, types: tuple[str, ...] | None = None) -> str:
    names = [f"{n} ({i.msgtype})" for n, i in sorted(reader.topics.items()) if types is None or i.msgtype in types]
    return ", ".join(names) or "none"


def require_topic(reader: Any, topic: str, types: tuple[str, ...], what: str) -> Any:
    """The topic's info; :class:`BagError` listing the fitting topics when it is missing or of another type."""
    topics = reader.topics
    info = topics.get(topic) or topics.get("/" + topic.lstrip("/"))
    if info is None:
        raise BagError(f"the bag has no topic {topic}; {what} topics in it: {_available(reader, types)}")
    if info.msgtype not in types:
        raise BagError(f"topic {topic} is {info.msgtype}, not {' or '.join(types)}; {what} topics: {_available(reader, types)}")
    return info


@dataclass
class BagFrame:
    """An image message of a bag: its index on the topic, log time, header stamp (ns) and pixels
    (or the reason it cannot be used)."""

    index: int
    log_ns: int
    stamp_ns: int
    image: np.ndarray | None
    error: str = ""

    @property
    def t(self) -> float:
        """Header stamp (s), or the log time when the stamp is zero."""
        return (self.stamp_ns or self.log_ns) * 1e-9


@dataclass(frozen=True)
class _CdrImage:
    header: Any
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


def parse_image_cdr(raw: bytes | memoryview) -> _CdrImage:
    """A CDR ``sensor_msgs/msg/Image`` with its pixels as a view into ``raw`` (no copy).

    The general deserialiser copies the pixel array; this reads the fixed layout directly
    (XCDR1, either byte order, alignment counted after the 4-byte encapsulation header).
    Raises ``ValueError`` for data that does not fit the layout.
    """
    buf = memoryview(raw).cast("B")
    if len(buf) < 8 or buf[0] != 0 or buf[1] not in (0, 1):
        raise ValueError("not a CDR message")
    fmt = "<" if buf[1] == 1 else ">"
    body = buf[4:]
    pos = 0

    def take(code: str, size: int) -> int:
        nonlocal pos
        pos = (pos + size - 1) // size * size
        (value,) = struct.unpack_from(fmt + code, body, pos)
        pos += size
        return int(value)

    def string() -> str:
        nonlocal pos
        n = take("I", 4)
        if n == 0 or pos + n > len(body):
            raise ValueError("string runs past the message")
        text = bytes(body[pos : pos + n - 1]).decode("utf-8", "replace")
        pos += n
        return text

    sec, nanosec = take("i", 4), take("I", 4)
    frame_id = string()
    height, width = take("I", 4), take("I", 4)
    encoding = string()
    is_bigendian = take("B", 1)
    step = take("I", 4)
    n = take("I", 4)
    if pos + n > len(body):
        raise ValueError(f"image data of {n} bytes runs past the message")
    stamp = _Stamp(sec, nanosec)
    return _CdrImage(_Header(stamp, frame_id), height, width, encoding, is_bigendian, step, body[pos : pos + n])


@dataclass(frozen=True)
class _Stamp:
    sec: int
    nanosec: int


@dataclass(frozen=True)
class _Header:
    stamp: _Stamp
    frame_id: str


def decode_frame(reader: Any, msgtype: str, index: int, log_ns: int, raw: bytes) -> BagFrame:
    """One image message as a :class:`BagFrame` (with the error when it cannot be used)."""
    stamp = 0
    try:
        fast = reader.is2 and msgtype == "sensor_msgs/msg/Image"
        msg = parse_image_cdr(raw) if fast else reader.deserialize(raw, msgtype)
        stamp = stamp_to_ns(msg.header.stamp)
        return BagFrame(index, int(log_ns), stamp, image_from_msg(msg, f"frame {index}"))
    except ViscompassError as exc:
        return BagFrame(index, int(log_ns), stamp, None, str(exc))
    except Exception as exc:  # noqa: BLE001 - a message that does not deserialise
        return BagFrame(index, int(log_ns), stamp, None, f"frame {index} cannot be deserialised ({type(exc).__name__}: {exc})")


def iter_frames(reader: Any, topic: str) -> Iterator[BagFrame]:
    """Decoded frames of an image topic in log order; a bad message is yielded with its error."""
    info = require_topic(reader, topic, IMAGE_TYPES, "image")
    for i, (_conn, log_ns, raw) in enumerate(reader.messages(connections=info.connections)):
        yield decode_frame(reader, info.msgtype, i, log_ns, raw)


def camera_info_topic_for(reader: Any, image_topic: str) -> str | None:
    """The ``camera_info`` topic beside an image topic (``/cam/image_raw`` -> ``/cam/camera_info``),
    else the bag's only ``CameraInfo`` topic."""
    infos = [n for n, i in reader.topics.items() if i.msgtype == CAMERA_INFO_TYPE]
    sibling = image_topic.rstrip("/").rsplit("/", 1)[0] + "/camera_info"
    if sibling in infos:
        return sibling
    for suffix in ("/compressed", "/image_raw/compressed"):
        if image_topic.endswith(suffix):
            alt = image_topic[: -len(suffix)].rsplit("/", 1)[0] + "/camera_info"
            if alt in infos:
                return alt
    return infos[0] if len(infos) == 1 else None


def camera_from_bag(reader: Any, topic: str, mount: CameraMount | None = None) -> CameraModel:
    """The camera of the first ``CameraInfo`` message of ``topic``."""
    info = require_topic(reader, topic, (CAMERA_INFO_TYPE,), "camera_info")
    for _conn, _t, raw in reader.messages(connections=info.connections):
        msg = reader.deserialize(raw, CAMERA_INFO_TYPE)
        return camera_from_info_msg(msg, mount, origin=f"camera_info topic {topic}")
    raise BagError(f"camera_info topic {topic} has no messages; give --camera YAML or --hfov DEG")


def prefetch(items: Iterable[T], depth: int = 8) -> Iterator[T]:
    """Iterate ``items`` in a background thread, ``depth`` ahead (reading and decoding a bag
    overlaps with the compass, which releases the GIL in OpenCV and faiss). Exceptions are
    re-raised here; leaving the loop early stops the thread."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    done = object()
    stop = threading.Event()

    def produce() -> None:
        try:
            for item in items:
                while not stop.is_set():
                    try:
                        q.put((item, None), timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            q.put((done, None))
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer
            q.put((done, exc))

    thread = threading.Thread(target=produce, name="bag-prefetch", daemon=True)
    thread.start()
    try:
        while True:
            item, exc = q.get()
            if item is done:
                if exc is not None:
                    raise exc
                return
            yield item
    finally:
        stop.set()
        thread.join(timeout=5.0)


# --------------------------------------------------------------------------- headings per frame
class HeadingTrack(Protocol):
    """The robot's heading (rad) at a time (s), ``None`` when it is not known then."""

    description: str

    def heading_at(self, t: float) -> float | None: ...


class SampledTrack:
    """Headings sampled over time, interpolated on the circle between neighbours ``max_gap`` apart."""

    def __init__(self, times: list[float], headings: list[float], max_gap: float, description: str):
        order = np.argsort(times, kind="stable")
        self.times = np.asarray(times, dtype=np.float64)[order]
        self.headings = np.asarray(headings, dtype=np.float64)[order]
        self.max_gap = max_gap
        self.description = description

    def heading_at(self, t: float) -> float | None:
        n = len(self.times)
        if n == 0:
            return None
        i = int(np.searchsorted(self.times, t))
        if i < n and abs(self.times[i] - t) < 1e-9:
            return float(wrap_2pi(self.headings[i]))
        if i == 0 or i == n:
            j = 0 if i == 0 else n - 1
            return float(wrap_2pi(self.headings[j])) if abs(self.times[j] - t) <= self.max_gap else None
        t0, t1 = self.times[i - 1], self.times[i]
        if min(t - t0, t1 - t) > self.max_gap:
            return None
        h0, h1 = self.headings[i - 1], self.headings[i]
        dh = math.remainder(h1 - h0, 2.0 * math.pi)
        return float(wrap_2pi(h0 + dh * (t - t0) / (t1 - t0)))


class TfTrack:
    """Heading of ``child`` in ``parent`` from the bag's ``/tf`` and ``/tf_static``."""

    def __init__(self, tf: TfBuffer, parent: str, child: str):
        self.tf, self.parent, self.child = tf, parent, child
        self.description = f"tf {parent} -> {child}"

    def heading_at(self, t: float) -> float | None:
        yaw = self.tf.yaw(self.parent, self.child, t)
        return None if yaw is None else float(wrap_2pi(yaw))


def read_heading_csv(path: Path, max_gap: float) -> SampledTrack:
    """A CSV with header ``t,heading_deg`` (seconds on the image header clock, degrees CCW)."""
    if not path.is_file():
        raise ViscompassError(f"heading CSV {path} does not exist; give a file with columns t,heading_deg")
    times, headings = [], []
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        fields = reader.fieldnames or []
        if "t" not in fields or "heading_deg" not in fields:
            raise ViscompassError(f"{path}: needs the columns t,heading_deg, found {','.join(fields) or 'none'}")
        for line, row in enumerate(reader, start=2):
            try:
                t, h = float(row["t"]), float(row["heading_deg"])
            except (TypeError, ValueError):
                raise ViscompassError(f"{path} line {line}: t and heading_deg must be numbers") from None
            if not (math.isfinite(t) and math.isfinite(h)):
                raise ViscompassError(f"{path} line {line}: t and heading_deg must be finite")
            times.append(t)
            headings.append(math.radians(h))
    if not times:
        raise ViscompassError(f"{path} has no rows; add t,heading_deg lines")
    return SampledTrack(times, headings, max_gap, f"CSV {path}")


def _tf_buffer(reader: Any, max_gap: float) -> TfBuffer:
    tf = TfBuffer(max_gap)
    conns = [c for c in reader.connections if c.msgtype == TF_TYPE]
    for conn, _t, raw in reader.messages(connections=conns):
        tf.add_message(reader.deserialize(raw, TF_TYPE), static=conn.topic.endswith("tf_static"))
    return tf


def heading_track(reader: Any, spec: str, max_gap: float = 0.25) -> HeadingTrack:
    """The heading source ``--heading-from`` names.

    ``tf`` (``map`` or else ``odom`` -> ``base_link`` or else ``base_footprint``),
    ``tf:PARENT:CHILD``, a topic of ``nav_msgs/Odometry``, ``geometry_msgs/PoseStamped``,
    ``PoseWithCovarianceStamped`` or ``TransformStamped``, or a ``.csv`` file (``t,heading_deg``).
    """
    if spec.lower().endswith(".csv") or (Path(spec).is_file() and not spec.startswith("/")):
        return read_heading_csv(Path(spec), max_gap)
    if spec == "tf" or spec.startswith("tf:"):
        if not any(c.msgtype == TF_TYPE for c in reader.connections):
            raise BagError(f"the bag has no /tf topic for --heading-from {spec}; use an odometry topic or a CSV")
        tf = _tf_buffer(reader, max_gap)
        parts = spec.split(":")
        if len(parts) == 3 and all(parts[1:]):
            parent, child = parts[1], parts[2]
        elif len(parts) == 1:
            parent = next((f for f in ("map", "odom") if tf.has_frame(f)), "map")
            child = next((f for f in ("base_link", "base_footprint") if tf.has_frame(f)), "base_link")
        else:
            raise ViscompassError(f"--heading-from {spec!r}: write tf or tf:PARENT:CHILD, e.g. tf:odom:base_link")
        tf.yaw(parent, child, 0.0)  # raises when the frames are not connected
        return TfTrack(tf, parent, child)
    info = require_topic(reader, spec, tuple(POSE_TYPES), "odometry or pose")
    orientation = POSE_TYPES[info.msgtype]
    times, headings = [], []
    for _conn, log_ns, raw in reader.messages(connections=info.connections):
        msg = reader.deserialize(raw, info.msgtype)
        q = orientation(msg)
        stamp = stamp_to_ns(msg.header.stamp) or int(log_ns)
        times.append(stamp * 1e-9)
        headings.append(yaw_from_quaternion(q.x, q.y, q.z, q.w))
    return SampledTrack(times, headings, max_gap, f"topic {spec}")


# --------------------------------------------------------------------------- writing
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
def new_bag(path: str | Path, storage: str | None = None) -> Iterator[BagWriterThread]:
    """A writer for a new rosbag2 folder ``path``, written atomically.

    The bag is written in a temporary folder beside ``path`` and renamed to ``path`` when the
    block ends without an exception; on an exception nothing is left behind.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    target = Path(path)
    if target.exists():
        raise BagError(f"output bag {target} exists already; give a new name or remove it")
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage or storage_for(target)]
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp_root = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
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
        self.writer.write(self._conns[(conn.id, conn.owner)], log_ns, self._convert[conn.msgtype](raw))


POSE_TOPIC = "/visual_compass/pose"
CONFIDENCE_TOPIC = "/visual_compass/confidence"
FIELD_SIDE_TOPIC = "/visual_compass/field_side"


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

    def write(self, log_ns: int, pose: Any | None, confidence: float, p_opponent_half: float | None) -> None:
        """Write one frame's messages; ``pose`` is a :class:`viscompass.ros.pose.PoseFields` or ``None``."""
        t = self.store.types
        float32 = t["std_msgs/msg/Float32"]
        if pose is not None:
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
            self.writer.write(self._pose, log_ns, self.store.serialize_cdr(msg, "geometry_msgs/msg/PoseWithCovarianceStamped"))
        self.writer.write(
            self._confidence, log_ns, self.store.serialize_cdr(float32(data=float(confidence)), "std_msgs/msg/Float32")
        )
        if self._side is not None and p_opponent_half is not None:
            self.writer.write(
                self._side, log_ns, self.store.serialize_cdr(float32(data=float(p_opponent_half)), "std_msgs/msg/Float32")
            )
