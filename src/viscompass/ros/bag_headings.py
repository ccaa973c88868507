"""The robot's heading at each frame of a bag, for ``bag map --heading-from``: tf, an
odometry or pose topic, or a CSV ``t,heading_deg``; and the camera's mount at each frame from
the bag's tf (:class:`BagMounts`, a camera on a moving head)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..camera import CameraMount
from ..errors import BagError, ViscompassError
from ..geometry import wrap_2pi
from ..io.csv_rows import read_csv_rows
from .bags import DamagedBagError, messages, require_topic
from .rosmsg import stamp_to_ns, yaw_from_quaternion
from .tf import TfBuffer

TF_TYPE = "tf2_msgs/msg/TFMessage"
#: Message types with an orientation, and how to reach it.
POSE_TYPES = {
    "nav_msgs/msg/Odometry": lambda m: m.pose.pose.orientation,
    "geometry_msgs/msg/PoseStamped": lambda m: m.pose.orientation,
    "geometry_msgs/msg/PoseWithCovarianceStamped": lambda m: m.pose.pose.orientation,
    "geometry_msgs/msg/TransformStamped": lambda m: m.transform.rotation,
}


class HeadingTrack(Protocol):
    """The robot's heading (rad) at a time (s), ``None`` when it is not known then."""

    description: str
    skipped: int  # messages of the source that could not be used

    def heading_at(self, t: float) -> float | None: ...


class SampledTrack:
    """Headings sampled over time, interpolated on the circle between neighbours ``max_gap`` apart."""

    def __init__(self, times: list[float], headings: list[float], max_gap: float, description: str, skipped: int = 0):
        self.skipped = skipped  # messages that could not be used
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

    def __init__(self, tf: TfBuffer, parent: str, child: str, skipped: int = 0):
        self.tf, self.parent, self.child = tf, parent, child
        self.description = f"tf {parent} -> {child}"
        self.skipped = skipped

    def heading_at(self, t: float) -> float | None:
        yaw = self.tf.yaw(self.parent, self.child, t)
        return None if yaw is None else float(wrap_2pi(yaw))


def read_heading_csv(path: Path, max_gap: float) -> SampledTrack:
    """A CSV with header ``t,heading_deg`` (seconds on the image header clock, degrees CCW)."""
    _, rows = read_csv_rows(path, "heading CSV", ("t", "heading_deg"), "give a file with columns t,heading_deg")
    times, headings = [], []
    for line, row in rows:
        try:
            t, h = float(row["t"]), float(row["heading_deg"])
        except (TypeError, ValueError):
            raise ViscompassError(f"{path} line {line}: t and heading_deg must be numbers") from None
        if not (math.isfinite(t) and math.isfinite(h)):
            raise ViscompassError(f"{path} line {line}: t and heading_deg must be finite")
        times.append(t)
        headings.append(math.radians(h))
    return SampledTrack(times, headings, max_gap, f"CSV {path}")


OnDamage = Callable[[DamagedBagError], None]


def tf_buffer(reader: Any, max_gap: float, on_damage: OnDamage | None = None) -> tuple[TfBuffer, int]:
    """The bag's tf tree and the number of tf messages that could not be read."""
    tf = TfBuffer(max_gap)
    skipped = 0
    conns = [c for c in reader.connections if c.msgtype == TF_TYPE]
    for conn, _t, raw in messages(reader, conns, on_damage):
        try:
            tf.add_message(reader.deserialize(raw, TF_TYPE), static=conn.topic.endswith("tf_static"))
        except Exception:  # noqa: BLE001 - a malformed message is skipped and counted
            skipped += 1
    return tf, skipped


def heading_track(reader: Any, spec: str, max_gap: float = 0.25, on_damage: OnDamage | None = None) -> HeadingTrack:
    """The heading source ``--heading-from`` names.

    ``tf`` (``map`` or else ``odom`` -> ``base_link`` or else ``base_footprint``),
    ``tf:PARENT:CHILD``, a topic of ``nav_msgs/Odometry``, ``geometry_msgs/PoseStamped``,
    ``PoseWithCovarianceStamped`` or ``TransformStamped``, or a ``.csv`` file (``t,heading_deg``).
    A damaged record of the bag ends the track there when ``on_damage`` is given (it gets the
    :class:`DamagedBagError`), else raises it.
    """
    if spec.lower().endswith(".csv") or (Path(spec).is_file() and not spec.startswith("/")):
        return read_heading_csv(Path(spec), max_gap)
    if spec == "tf" or spec.startswith("tf:"):
        if not any(c.msgtype == TF_TYPE for c in reader.connections):
            raise BagError(f"the bag has no /tf topic for --heading-from {spec}; use an odometry topic or a CSV")
        tf, skipped = tf_buffer(reader, max_gap, on_damage)
        parts = spec.split(":")
        if len(parts) == 3 and all(parts[1:]):
            parent, child = parts[1], parts[2]
        elif len(parts) == 1:
            parent = next((f for f in ("map", "odom") if tf.has_frame(f)), "map")
            child = next((f for f in ("base_link", "base_footprint") if tf.has_frame(f)), "base_link")
        else:
            raise ViscompassError(f"--heading-from {spec!r}: write tf or tf:PARENT:CHILD, e.g. tf:odom:base_link")
        tf.yaw(parent, child, 0.0)  # raises when the frames are not connected
        return TfTrack(tf, parent, child, skipped)
    info = require_topic(reader, spec, tuple(POSE_TYPES), "odometry or pose")
    orientation = POSE_TYPES[info.msgtype]
    times, headings = [], []
    unusable = 0
    for _conn, log_ns, raw in messages(reader, info.connections, on_damage):
        try:
            msg = reader.deserialize(raw, info.msgtype)
            q = orientation(msg)
            stamp = stamp_to_ns(msg.header.stamp) or int(log_ns)
        except Exception:  # noqa: BLE001 - a malformed message is one unusable sample, not the end
            unusable += 1
            continue
        if not math.hypot(q.x, q.y, q.z, q.w) > 1e-9:  # orientation not filled in
            unusable += 1
            continue
        times.append(stamp * 1e-9)
        headings.append(yaw_from_quaternion(q.x, q.y, q.z, q.w))
    if not times:
        raise BagError(f"topic {spec} holds no usable orientation ({unusable} messages malformed or with a zero quaternion)")
    return SampledTrack(times, headings, max_gap, f"topic {spec}", skipped=unusable)


class BagMounts:
    """The camera's mount at each frame of a bag: the tf rotation of the frame's ``frame_id``
    (an optical frame) in ``base_frame`` at the frame's stamp, each moving edge within
    ``max_gap`` of a sample (``/tf`` and ``/tf_static`` of the whole bag, read first).

    ``base_frame`` ``None`` picks ``base_footprint``, else ``base_link``. Raises
    :class:`BagError` for a bag without ``/tf``.
    """

    def __init__(self, reader: Any, base_frame: str | None, max_gap: float, on_damage: OnDamage | None = None):
        if not any(c.msgtype == TF_TYPE for c in reader.connections):
            raise BagError("the bag has no /tf topic for --mount-from-tf; record /tf and /tf_static with the images")
        self.tf, self.skipped = tf_buffer(reader, max_gap, on_damage)
        self.base = base_frame or next((f for f in ("base_footprint", "base_link") if self.tf.has_frame(f)), "base_footprint")
        self.max_gap = max_gap

    def at(self, frame_id: str, t: float) -> tuple[CameraMount | None, str]:
        """The mount of an image of ``frame_id`` at ``t`` (s), or ``None`` and why not."""
        if not frame_id:
            return None, "the image has no frame_id, so no camera transform"
        try:
            mount = self.tf.mount(self.base, frame_id, t)
        except ViscompassError as exc:
            return None, f"{exc}; give --base-frame"
        if mount is None:
            return (
                None,
                f"no tf {self.base} <- {frame_id} within {self.max_gap} s (stale or missing); raise --tf-max-gap or record /tf",
            )
        return mount, ""
