"""A small tf buffer: the rotation of one frame in another, from ``tf2_msgs/TFMessage`` transforms.

Each edge ``parent -> child`` keeps its history of rotations (static edges, from ``/tf_static``,
keep one). A lookup walks from the source frame up to the target frame (e.g. ``base_footprint
<- head_pan <- head_tilt <- camera_optical``), composes the rotations at time ``t`` -- each edge
interpolated between its two nearest samples by spherical linear interpolation (slerp) -- and
returns the rotation (:meth:`TfBuffer.rotation`), its yaw (:meth:`TfBuffer.yaw`, rad, CCW,
REP 103) or the camera mount of an optical frame (:meth:`TfBuffer.mount`). A lookup more than
``max_gap`` from every sample of a moving edge (a stale or missing transform) answers ``None``:
the caller skips the frame rather than use a wrong rotation. A live buffer keeps a bounded
``history``; adding and looking up are thread-safe (a DDS listener adds while another thread
looks up). Translations are not kept: the compass needs directions only.
"""

from __future__ import annotations

import bisect
import math
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..camera import CameraMount
from ..errors import ViscompassError
from .rosmsg import stamp_to_ns, yaw_from_quaternion


@dataclass
class _Edge:
    parent: str
    static: bool = False
    times: list[float] = field(default_factory=list)
    quats: list[NDArray[np.float64]] = field(default_factory=list)  # x, y, z, w

    def add(self, t: float, q: NDArray[np.float64], history: float | None = None) -> None:
        if self.static:
            self.times, self.quats = [t], [q]
            return
        i = bisect.bisect_right(self.times, t)
        self.times.insert(i, t)
        self.quats.insert(i, q)
        if history is not None:  # forget samples older than the newest by more than ``history``
            cut = bisect.bisect_left(self.times, self.times[-1] - history)
            if cut > 0:
                del self.times[:cut], self.quats[:cut]

    def at(self, t: float, max_gap: float) -> NDArray[np.float64] | None:
        if self.static:
            return self.quats[0]
        i = bisect.bisect_left(self.times, t)
        if i < len(self.times) and abs(self.times[i] - t) < 1e-9:
            return self.quats[i]
        if i == 0 or i == len(self.times):  # outside the recorded span: nearest within the gap
            j = 0 if i == 0 else len(self.times) - 1
            return self.quats[j] if abs(self.times[j] - t) <= max_gap else None
        t0, t1 = self.times[i - 1], self.times[i]
        if min(t - t0, t1 - t) > max_gap:
            return None
        return slerp(self.quats[i - 1], self.quats[i], (t - t0) / (t1 - t0))


def slerp(q0: NDArray[np.float64], q1: NDArray[np.float64], w: float) -> NDArray[np.float64]:
    """Spherical linear interpolation of unit ``(x, y, z, w)`` quaternions, ``w`` in ``[0, 1]``.

    ``q(w) = [sin((1 - w) theta) q0 + sin(w theta) q1] / sin(theta)``, ``cos(theta) = q0 . q1``
    after turning ``q1`` into ``q0``'s hemisphere (the shorter way round): the rotation angle
    grows uniformly with ``w`` (Shoemake 1985), which normalised linear interpolation does not.

    Examples
    --------
    >>> a, b = np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, math.sin(0.75), math.cos(0.75)])  # 0 and 1.5 rad
    >>> round(2 * math.atan2(slerp(a, b, 0.25)[2], slerp(a, b, 0.25)[3]), 12)  # a quarter of the way
    0.375
    """
    d = float(np.dot(q0, q1))
    if d < 0.0:
        q1, d = -q1, -d
    if d > 1.0 - 1e-10:  # nearly equal: the linear form is exact to rounding
        q = (1.0 - w) * q0 + w * q1
        return q / np.linalg.norm(q)
    theta = math.acos(d)
    return (math.sin((1.0 - w) * theta) * q0 + math.sin(w * theta) * q1) / math.sin(theta)


def quat_to_matrix(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotation matrix of a unit ``(x, y, z, w)`` quaternion (``R @ v`` rotates ``v``).

    Examples
    --------
    >>> (quat_to_matrix(np.array([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])).round(12) + 0.0).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    x, y, z, w = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_multiply(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hamilton product of ``(x, y, z, w)`` quaternions: rotation ``a`` then, inside it, ``b``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


class TfBuffer:
    """Rotations of the tf tree over time; :meth:`yaw` looks one up."""

    def __init__(self, max_gap: float = 0.5, history: float | None = None):
        """``max_gap``: the longest time (s) a lookup may be from a recorded sample of each edge;
        ``history``: how long (s) each edge keeps its samples (``None``: all, e.g. for a bag)."""
        self.max_gap = max_gap
        self.history = history
        self._edges: dict[str, _Edge] = {}
        self._lock = threading.RLock()  # _rotation names the frames (self.frames) in its error

    def add(self, parent: str, child: str, t: float, quaternion: tuple[float, float, float, float], static: bool = False) -> None:
        """Record the rotation of ``child`` in ``parent`` at ``t`` seconds (``x, y, z, w``)."""
        parent, child = parent.lstrip("/"), child.lstrip("/")
        q = np.asarray(quaternion, dtype=np.float64)
        n = float(np.linalg.norm(q))
        if not math.isfinite(n) or n < 1e-9:
            return
        with self._lock:
            edge = self._edges.get(child)
            if edge is None or edge.parent != parent:
                edge = self._edges[child] = _Edge(parent, static)
            edge.add(t, q / n, self.history)

    def add_message(self, msg: Any, static: bool = False) -> None:
        """Record every transform of a ``tf2_msgs/TFMessage`` (bag, DDS or rclpy message)."""
        for tr in msg.transforms:
            r = tr.transform.rotation
            self.add(tr.header.frame_id, tr.child_frame_id, stamp_to_ns(tr.header.stamp) * 1e-9, (r.x, r.y, r.z, r.w), static)

    @property
    def frames(self) -> set[str]:
        with self._lock:
            return set(self._edges) | {e.parent for e in self._edges.values()}

    def has_frame(self, frame: str) -> bool:
        return frame.lstrip("/") in self.frames

    def yaw(self, target: str, source: str, t: float, max_gap: float | None = None) -> float | None:
        """Yaw (rad) of frame ``source`` in frame ``target`` at ``t``; ``None`` when no transform
        is recorded near ``t``. Raises :class:`ViscompassError` when the frames are not connected."""
        q = self.rotation(target, source, t, max_gap)
        return None if q is None else yaw_from_quaternion(*q)

    def rotation(self, target: str, source: str, t: float, max_gap: float | None = None) -> NDArray[np.float64] | None:
        """The rotation ``(x, y, z, w)`` of frame ``source`` in frame ``target`` at ``t`` (it takes
        ``source`` vectors to ``target`` ones), composed along the chain; ``None`` when an edge of
        it has no sample within ``max_gap`` (default: the buffer's) of ``t``. Raises
        :class:`ViscompassError` when the frames are not connected."""
        target, source = target.lstrip("/"), source.lstrip("/")
        with self._lock:
            return self._rotation(target, source, t, self.max_gap if max_gap is None else max_gap)

    def mount(self, base: str, optical_frame: str, t: float, max_gap: float | None = None) -> CameraMount | None:
        """The camera mount at ``t`` of an image whose ``frame_id`` is ``optical_frame`` (REP 103:
        x right, y down, z forward), in frame ``base``: :meth:`rotation` as a
        :class:`~viscompass.camera.CameraMount` (:meth:`~viscompass.camera.CameraMount.from_optical_rotation`).
        ``None`` when the transform is missing or stale at ``t``; raises :class:`ViscompassError`
        when the frames are not connected."""
        q = self.rotation(base, optical_frame, t, max_gap)
        return None if q is None else CameraMount.from_optical_rotation(quat_to_matrix(q))

    def _rotation(self, target: str, source: str, t: float, max_gap: float) -> NDArray[np.float64] | None:
        q = np.array([0.0, 0.0, 0.0, 1.0])
        frame, seen = source, set()
        while frame != target:
            edge = self._edges.get(frame)
            if edge is None or frame in seen:
                raise ViscompassError(
                    f"tf has no chain from {target!r} to {source!r}; frames are {', '.join(sorted(self.frames)) or 'none'}"
                )
            seen.add(frame)
            qe = edge.at(t, max_gap)
            if qe is None:
                return None
            q = quat_multiply(qe, q)
            frame = edge.parent
        return q / np.linalg.norm(q)
