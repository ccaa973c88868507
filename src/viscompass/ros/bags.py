"""Reading recorded bags: ROS 1 ``.bag`` files and rosbag2 folders (sqlite3 or mcap), via ``rosbags``.

The topic table (``bag info``), image frames (decoded, read ahead in a thread) and the camera
from ``camera_info``. The heading per frame is in :mod:`.bag_headings`, writing in
:mod:`.bag_writer`.
"""

from __future__ import annotations

import contextlib
import functools
import queue
import sqlite3
import struct
import threading
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ..camera import CameraModel, CameraMount
from ..errors import BagError, ViscompassError
from .rosmsg import camera_from_info_msg, image_from_msg, stamp_to_ns

T = TypeVar("T")
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
IMU_TYPE = "sensor_msgs/msg/Imu"
POSE_COV_TYPE = "geometry_msgs/msg/PoseWithCovarianceStamped"


def _rosbags() -> Any:
    try:
        import rosbags.highlevel as highlevel
    except ImportError as exc:  # pragma: no cover - part of the ros extra
        raise ViscompassError("bag support needs rosbags: pip install 'viscompass[ros]'") from exc
    return highlevel


@functools.cache
def reader_errors() -> tuple[type[BaseException], ...]:
    """What ``rosbags`` raises for a damaged bag: its own errors, sqlite/apsw errors of a damaged
    database, and the struct, value, index, overflow, assertion and memory errors of a record whose
    bytes or forged length it takes at face value."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    found: list[type[BaseException]] = [AnyReaderError, Reader1Error, Reader2Error, SerdeError, TypesysError]
    with contextlib.suppress(ImportError):  # rosbags reads sqlite3 bags with apsw when it is installed
        import apsw

        found.append(apsw.Error)
    found += [sqlite3.Error, struct.error, ValueError, KeyError, IndexError, EOFError, OverflowError]
    found += [AssertionError, MemoryError, OSError, LookupError]
    return tuple(found)


def _reason(exc: BaseException, limit: int = 200) -> str:
    """``exc`` as one line of at most ``limit`` characters, with its type."""
    text = " ".join(str(exc).split()) or "no details"
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return f"{type(exc).__name__}: {text}"


class DamagedBagError(BagError):
    """A bag that opened but whose record after ``after`` messages cannot be read."""

    def __init__(self, path: str | Path, after: int, exc: BaseException):
        self.path, self.after, self.reason = Path(path), after, _reason(exc)
        super().__init__(f"the bag {path} is damaged after {after} message{'' if after == 1 else 's'} ({self.reason})")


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
    except reader_errors() as exc:
        raise BagError(
            f"cannot read bag {path} ({_reason(exc)}); check that it is a complete ROS 1 or rosbag2 recording"
        ) from exc
    try:
        yield reader
    finally:
        with contextlib.suppress(*reader_errors()):  # closing a damaged bag: the error that matters is raised already
            reader.close()


def messages(
    reader: Any, connections: Iterable[Any] = (), on_damage: Callable[[DamagedBagError], None] | None = None
) -> Iterator[tuple[Any, int, bytes]]:
    """``reader.messages(connections=...)`` where a damaged record ends the iteration: with a
    :class:`DamagedBagError` (how many messages came before and why), or, given ``on_damage``,
    by handing it that error and stopping (the caller keeps what it read)."""
    count = 0
    it = iter(reader.messages(connections=tuple(connections)))
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except reader_errors() as exc:
            damage = DamagedBagError(_bag_name(reader), count, exc)
            if on_damage is None:
                raise damage from exc
            on_damage(damage)
            return
        count += 1
        yield item


def _bag_name(reader: Any) -> str:
    paths = getattr(reader, "paths", None) or ["?"]
    return str(paths[0])


def deserialize(reader: Any, raw: bytes, msgtype: str) -> Any:
    """``reader.deserialize``; a message that does not deserialise raises :class:`BagError`."""
    try:
        return reader.deserialize(raw, msgtype)
    except reader_errors() as exc:
        raise BagError(f"a {msgtype} message of bag {_bag_name(reader)} cannot be deserialised ({_reason(exc)})") from exc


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
            for _conn, _t, raw in messages(reader, info.connections):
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
    frame_id: str = ""  # the header's (the camera's optical frame)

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
        return BagFrame(index, int(log_ns), stamp, image_from_msg(msg, f"frame {index}"), frame_id=str(msg.header.frame_id))
    except ViscompassError as exc:
        return BagFrame(index, int(log_ns), stamp, None, str(exc))
    except Exception as exc:  # noqa: BLE001 - a message that does not deserialise
        return BagFrame(index, int(log_ns), stamp, None, f"frame {index} cannot be deserialised ({type(exc).__name__}: {exc})")


def iter_frames(reader: Any, topic: str, on_damage: Callable[[DamagedBagError], None] | None = None) -> Iterator[BagFrame]:
    """Decoded frames of an image topic in log order; a bad message is yielded with its error. A
    damaged record of the bag ends them (see :func:`messages`)."""
    info = require_topic(reader, topic, IMAGE_TYPES, "image")
    for i, (_conn, log_ns, raw) in enumerate(messages(reader, info.connections, on_damage)):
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
    for _conn, _t, raw in messages(reader, info.connections):
        msg = deserialize(reader, raw, CAMERA_INFO_TYPE)
        return camera_from_info_msg(msg, mount, origin=f"camera_info topic {topic}")
    raise BagError(f"camera_info topic {topic} has no messages; give --camera YAML or --hfov DEG")


def bag_camera(
    reader: Any, image_topic: str, topic: str | None = None, mount: CameraMount | None = None
) -> tuple[str, CameraModel] | None:
    """The camera of ``topic`` (default: the ``camera_info`` topic beside ``image_topic``) and
    that topic; ``None`` when the bag has no such topic."""
    topic = topic or camera_info_topic_for(reader, image_topic)
    if topic is None:
        return None
    return topic, camera_from_bag(reader, topic, mount)


def prefetch(items: Iterable[T], depth: int = 8) -> Iterator[T]:
    """Iterate ``items`` in a background thread, ``depth`` ahead (reading and decoding a bag
    overlaps with the compass, which releases the GIL in OpenCV and faiss). Exceptions are
    re-raised here; leaving the loop early stops the thread."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    done = object()
    stop = threading.Event()

    def put(entry: tuple[object, BaseException | None]) -> bool:
        """Queue ``entry`` unless the consumer has left (then ``False``)."""
        while not stop.is_set():
            try:
                q.put(entry, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for item in items:
                if not put((item, None)):
                    return
            put((done, None))
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer
            put((done, exc))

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
