"""A camera driver and a compass listener over DDS: for tests, benchmarks and trying the node
without a robot. The driver publishes what a ROS 2 camera driver publishes (``image_raw`` with
the sensor-data QoS, ``camera_info``); the listener receives the node's outputs.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..camera import CameraModel
from . import messages as m
from .dds import DEFAULT_QOS, SENSOR_DATA_QOS, DdsTransport
from .params import NodeParams
from .rclpy_camera import SOCKET_BUFFER_BYTES
from .rosmsg import image_fields, ns_to_stamp, stamp_to_ns, yaw_from_quaternion


def loopback_config(path: str | Path) -> Path:
    """Write a Cyclone DDS configuration that stays on the loopback interface (unicast
    discovery on 127.0.0.1, no multicast; :data:`SOCKET_BUFFER_BYTES` of receive buffer where the
    kernel allows it); point ``CYCLONEDDS_URI`` at it."""
    path = Path(path)
    path.write_text(
        "<CycloneDDS><Domain id='any'><General><Interfaces><NetworkInterface name='lo'/></Interfaces>"
        "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
        "<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex><Peers><Peer address='127.0.0.1'/></Peers></Discovery>"
        f"<Internal><SocketReceiveBufferSize max='{SOCKET_BUFFER_BYTES}B'/></Internal>"
        "</Domain></CycloneDDS>\n",
        encoding="utf-8",
    )
    return path


def image_message(
    image: np.ndarray, stamp_ns: int, encoding: str | None = None, frame_id: str = "camera_optical_frame"
) -> m.Image:
    f = image_fields(image, encoding)
    sec, nanosec = ns_to_stamp(stamp_ns)
    return m.Image(
        m.Header(m.Time(sec, nanosec), frame_id), f.height, f.width, f.encoding, f.is_bigendian, f.step, f.data.tobytes()
    )


def camera_info_message(camera: CameraModel, stamp_ns: int = 0) -> m.CameraInfo:
    k = [float(v) for v in camera.matrix]
    p = [k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0]
    sec, nanosec = ns_to_stamp(stamp_ns)
    return m.CameraInfo(
        m.Header(m.Time(sec, nanosec), "camera_optical_frame"),
        camera.height,
        camera.width,
        "plumb_bob",
        list(camera.distortion) or [0.0] * 5,
        k,
        [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p,
    )


class CameraDriver:
    """Publishes ``image_raw`` and ``camera_info`` (and the node's second-half flag)."""

    def __init__(self, dds: DdsTransport, params: NodeParams | None = None):
        params = params or NodeParams()
        self.image = dds.writer(params.image_topic, m.Image, SENSOR_DATA_QOS)
        self.info = dds.writer(params.camera_info_topic, m.CameraInfo, SENSOR_DATA_QOS)
        self.second_half = dds.writer(params.second_half_topic, m.Bool, DEFAULT_QOS)

    def publish(self, image: np.ndarray, camera: CameraModel | None = None, encoding: str | None = None) -> int:
        """Publish a frame stamped now (wall clock); returns the stamp (ns)."""
        stamp = time.time_ns()
        if camera is not None:
            self.info.write(camera_info_message(camera, stamp))
        self.image.write(image_message(image, stamp, encoding))
        return stamp

    def matched(self) -> bool:
        return bool(self.image.get_matched_subscriptions())


@dataclass
class Received:
    stamp_ns: int
    yaw: float
    covariance: list[float]
    frame_id: str
    received_ns: int


class CompassListener:
    """Collects the node's poses, confidences and field sides as they arrive."""

    def __init__(self, dds: DdsTransport, params: NodeParams | None = None):
        params = params or NodeParams()
        self.poses: list[Received] = []
        self.confidences: list[float] = []
        self.field_sides: list[float] = []
        self.fused: list[Received] = []
        self.flips: list[float] = []
        self._cond = threading.Condition()
        dds.subs.add(params.pose_topic, m.PoseWithCovarianceStamped, DEFAULT_QOS, self._on_pose)
        dds.subs.add(params.confidence_topic, m.Float32, DEFAULT_QOS, lambda msg, _r: self._append(self.confidences, msg.data))
        dds.subs.add(params.field_side_topic, m.Float32, DEFAULT_QOS, lambda msg, _r: self._append(self.field_sides, msg.data))
        if params.fusing:
            dds.subs.add(
                params.fused_pose_topic,
                m.PoseWithCovarianceStamped,
                DEFAULT_QOS,
                lambda msg, _r: self._on_pose(msg, _r, self.fused),
            )
            dds.subs.add(params.flip_topic, m.Float32, DEFAULT_QOS, lambda msg, _r: self._append(self.flips, msg.data))

    def _append(self, items: list, value: object) -> None:
        with self._cond:
            items.append(value)
            self._cond.notify_all()

    def _on_pose(self, msg: m.PoseWithCovarianceStamped, _received: float, into: list | None = None) -> None:

        q = msg.pose.pose.orientation
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        self._append(
            self.poses if into is None else into,
            Received(stamp_to_ns(msg.header.stamp), yaw, list(msg.pose.covariance), msg.header.frame_id, time.time_ns()),
        )

    def wait_for(self, count: int, timeout: float, what: str = "poses") -> bool:
        """Wait until ``count`` items of ``what`` (poses, confidences) arrived."""
        items = getattr(self, what)
        with self._cond:
            return self._cond.wait_for(lambda: len(items) >= count, timeout)
