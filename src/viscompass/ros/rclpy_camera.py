"""A camera driver and a compass listener as ``rclpy`` nodes: the node's counterpart on a real
ROS 2 stack (e.g. the Kilted wheels of the ``kilted`` extra, ``rmw_fastrtps_cpp``), as
:mod:`viscompass.ros.dds_camera` is on Cyclone DDS. For the interoperability tests, benchmarks
and trying the node against ROS 2. Importing it imports no middleware (rclpy is imported
where it is used; no cyclonedds).

Run it as ``python -m viscompass.ros.rclpy_camera SPEC.json``: it publishes the frames the
:class:`PeerSpec` names (``sensor_msgs/Image`` bgr8 from any image file, or the file's bytes as
``sensor_msgs/CompressedImage``), with ``camera_info``, under the sensor-data or the reliable
QoS, optionally setting the second-half flag part way; it collects the node's poses,
confidences and field sides, and the ROS graph as ``rclpy`` sees it; and writes all of it to
``spec.out`` as JSON (atomically). It stops by itself: every wait is bounded.

- **Lockstep** (``rate_hz`` 0): each frame is sent once the previous one was answered (a
  confidence, which the node publishes for every processed frame), again after
  ``resend_s`` when not; so no frame is dropped by the node's newest-frame policy.
- **Free running** (``rate_hz`` > 0): frames at that rate, as a camera sends them, after a
  warm-up frame resent until answered (its answers are not in the result).
- **An IMU** (``imu_topic``): ``sensor_msgs/Imu`` at ``imu_rate_hz`` (stamped now, a small
  constant z rate) from the start, for a node that fuses; the node's fused poses are collected.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..atomic import write_bytes_atomic
from ..errors import ViscompassError
from .rclpy_node import preferred_executor

#: Socket buffers for large images (both vendors' loopback configurations): with the kernel's
#: default (about 200 KiB) a 640x480 stream loses frames over UDP. The kernel caps them at
#: ``net.core.rmem_max`` / ``wmem_max``.
SOCKET_BUFFER_BYTES = 4 << 20

#: Publisher QoS kinds of the images: ROS 2's sensor-data profile (best effort, keep last 5) or
#: its default profile (reliable, keep last 10).
QOS_KINDS = ("sensor_data", "reliable")


def fastdds_loopback_profile(path: str | Path, buffer_bytes: int = SOCKET_BUFFER_BYTES) -> Path:
    """Write a Fast DDS XML profile that binds and sends on 127.0.0.1 only; point
    ``FASTDDS_DEFAULT_PROFILES_FILE`` (Fast DDS 3, Kilted) and ``FASTRTPS_DEFAULT_PROFILES_FILE``
    (Fast DDS 2, Jazzy) at it.

    One UDPv4 transport whitelisting 127.0.0.1 with ``buffer_bytes`` socket buffers, the
    built-in transports off (no shared memory, no other interface), 127.0.0.1 as the only
    initial peer (so discovery sends no multicast) and as the only unicast locators.
    """
    local = "<locator><udpv4><address>127.0.0.1</address></udpv4></locator>"
    text = f"""<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_loopback</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>{buffer_bytes}</sendBufferSize>
        <receiveBufferSize>{buffer_bytes}</receiveBufferSize>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="loopback_only" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>udp_loopback</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>{local}</metatrafficUnicastLocatorList>
          <initialPeersList>{local}</initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>{local}</defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
"""
    path = Path(path)
    write_bytes_atomic(path, text.encode())
    return path


@dataclass
class PeerSpec:
    """What the rclpy peer sends and where it listens (topics are ROS 2 names)."""

    frames: list[str]  # image files; compressed: their bytes are sent as they are (JPEG or PNG)
    out: str  # the result JSON
    qos: list[str] = field(default_factory=list)  # per frame, one of QOS_KINDS (default sensor_data)
    compressed: bool = False
    image_topic: str = "image_raw"
    camera_info_topic: str = "camera_info"
    pose_topic: str = "/visual_compass/pose"
    confidence_topic: str = "/visual_compass/confidence"
    field_side_topic: str = "/visual_compass/field_side"
    second_half_topic: str = "/visual_compass/second_half"
    camera_info: dict[str, Any] | None = None  # width, height, k (9), d: published with every frame
    second_half_from: int | None = None  # set the flag before this frame (and wait settle_s)
    rate_hz: float = 0.0  # 0: lockstep; else a stream at this rate, after one warm-up frame is answered
    resend_s: float = 1.0
    settle_s: float = 0.5
    startup_s: float = 60.0  # for the node's subscriptions and publishers to match
    total_s: float = 120.0  # the whole run, at most
    drain_s: float = 3.0  # after the last frame, for the answers still on their way
    imu_topic: str = ""  # sensor_msgs/Imu published at imu_rate_hz; empty: none
    imu_rate_hz: float = 200.0
    fused_pose_topic: str = "/visual_compass/fused_pose"  # collected with an IMU

    @classmethod
    def load(cls, path: str | Path) -> PeerSpec:
        return cls(**json.loads(Path(path).read_text(encoding="utf-8")))

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        write_bytes_atomic(path, json.dumps(asdict(self), indent=1).encode())
        return path


def _graph(ros: Any, spec: PeerSpec) -> dict[str, Any]:
    """Topic names and types, node names, and the endpoints on the node's topics with their QoS."""

    def endpoints(infos: Any) -> list[dict[str, Any]]:
        return [
            {
                "node": i.node_name,
                "namespace": i.node_namespace,
                "type": i.topic_type,
                "reliability": i.qos_profile.reliability.name.lower(),
                "durability": i.qos_profile.durability.name.lower(),
            }
            for i in infos
        ]

    image_topic = spec.image_topic.rstrip("/") + "/compressed" if spec.compressed else spec.image_topic
    return {
        "topics": {name: types for name, types in ros.get_topic_names_and_types()},
        "nodes": [f"{ns.rstrip('/')}/{name}" for name, ns in ros.get_node_names_and_namespaces()],
        "publishers": {t: endpoints(ros.get_publishers_info_by_topic(t)) for t in _outputs(spec)},
        "subscriptions": {
            t: endpoints(ros.get_subscriptions_info_by_topic(t))
            for t in (image_topic, spec.camera_info_topic, spec.second_half_topic)
        },
    }


def _outputs(spec: PeerSpec) -> tuple[str, str, str]:
    return spec.pose_topic, spec.confidence_topic, spec.field_side_topic


class _Peer:
    """The talker (images, camera_info, the flag) and the listener (the node's outputs)."""

    def __init__(self, rclpy: Any, spec: PeerSpec):
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from rclpy.qos import QoSProfile, qos_profile_sensor_data
        from sensor_msgs.msg import CameraInfo, CompressedImage, Image
        from std_msgs.msg import Bool, Float32

        self.rclpy, self.spec = rclpy, spec
        self.talker = rclpy.create_node("vc_test_camera")
        self.listener = rclpy.create_node("vc_test_listener")
        self.image_type = CompressedImage if spec.compressed else Image
        topic = spec.image_topic.rstrip("/") + "/compressed" if spec.compressed else spec.image_topic
        self.image_pubs = {
            "sensor_data": self.talker.create_publisher(self.image_type, topic, qos_profile_sensor_data),
            "reliable": self.talker.create_publisher(self.image_type, topic, QoSProfile(depth=10)),
        }
        self.info_pub = self.talker.create_publisher(CameraInfo, spec.camera_info_topic, qos_profile_sensor_data)
        self.flag_pub = self.talker.create_publisher(Bool, spec.second_half_topic, QoSProfile(depth=10))
        self.CameraInfo, self.Bool = CameraInfo, Bool
        self.poses: list[dict[str, Any]] = []
        self.confidences: list[tuple[int, float]] = []
        self.field_sides: list[tuple[int, float]] = []
        default = QoSProfile(depth=10)
        self.listener.create_subscription(PoseWithCovarianceStamped, spec.pose_topic, self._on_pose, default)
        self.listener.create_subscription(
            Float32, spec.confidence_topic, lambda m: self.confidences.append((time.time_ns(), float(m.data))), default
        )
        self.listener.create_subscription(
            Float32, spec.field_side_topic, lambda m: self.field_sides.append((time.time_ns(), float(m.data))), default
        )
        self.fused: list[tuple[int, int]] = []  # (stamp_ns, received_ns) of the fused poses
        if spec.imu_topic:
            from sensor_msgs.msg import Imu

            self.imu_pub = self.talker.create_publisher(Imu, spec.imu_topic, qos_profile_sensor_data)
            self.Imu = Imu
            self.talker.create_timer(1.0 / spec.imu_rate_hz, self._publish_imu)
            self.listener.create_subscription(PoseWithCovarianceStamped, spec.fused_pose_topic, self._on_fused, default)
        from rclpy.executors import SingleThreadedExecutor

        # the node's executor choice: a Python loop per message would cost the peer about a
        # fifth of a core for the 200 Hz IMU alone, taken from the node it measures
        self.executor = preferred_executor(self.talker.context, SingleThreadedExecutor)
        self.executor.add_node(self.talker)
        self.executor.add_node(self.listener)

    def _publish_imu(self) -> None:
        msg = self.Imu()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
        msg.header.frame_id = "imu_link"
        msg.angular_velocity.z = 0.01
        self.imu_pub.publish(msg)

    def _on_fused(self, msg: Any) -> None:
        self.fused.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, time.time_ns()))

    def _on_pose(self, msg: Any) -> None:
        q = msg.pose.pose.orientation
        self.poses.append(
            {
                "stamp_ns": msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                "frame_id": msg.header.frame_id,
                "yaw": math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)),
                "quaternion": [q.x, q.y, q.z, q.w],
                "position": [msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z],
                "covariance": list(msg.pose.covariance),
                "received_ns": time.time_ns(),
            }
        )

    def spin_until(self, predicate: Any, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self.executor.spin_once(timeout_sec=min(left, 0.02))
        return True

    def matched(self) -> bool:
        pubs = (self.listener.count_publishers(t) > 0 for t in _outputs(self.spec)[:2])
        return all(p.get_subscription_count() > 0 for p in self.image_pubs.values()) and all(pubs)

    def image_message(self, data: bytes, image: Any, stamp_ns: int) -> Any:
        msg = self.image_type()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.header.frame_id = "camera_optical_frame"
        if self.spec.compressed:
            msg.format = "png" if data[:4] == b"\x89PNG" else "jpeg"
            msg.data = data
        else:
            msg.height, msg.width = int(image.shape[0]), int(image.shape[1])
            msg.encoding, msg.is_bigendian, msg.step = "bgr8", 0, int(image.shape[1] * 3)
            msg.data = image.tobytes()
        return msg

    def publish_frame(self, data: bytes, image: Any, kind: str) -> int:
        """Publish one frame (with its ``camera_info``) under the QoS ``kind``, stamped now; the stamp (ns)."""
        stamp = time.time_ns()
        info = self.info_message(stamp)
        if info is not None:
            self.info_pub.publish(info)
        self.image_pubs[kind].publish(self.image_message(data, image, stamp))
        return stamp

    def info_message(self, stamp_ns: int) -> Any | None:
        info = self.spec.camera_info
        if info is None:
            return None
        msg = self.CameraInfo()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.header.frame_id = "camera_optical_frame"
        msg.width, msg.height = int(info["width"]), int(info["height"])
        k = [float(v) for v in info["k"]]
        msg.distortion_model, msg.d, msg.k = "plumb_bob", [float(v) for v in info.get("d") or [0.0] * 5], k
        msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        msg.p = [k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0]
        return msg


def _load_frames(spec: PeerSpec) -> list[tuple[bytes, Any]]:
    import cv2
    import numpy as np

    loaded: dict[str, tuple[bytes, Any]] = {}  # a file named again (a stream that loops) is read once
    for name in spec.frames:
        if name not in loaded:
            data = Path(name).read_bytes()
            image = None if spec.compressed else cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            if not spec.compressed and image is None:
                raise ViscompassError(f"cannot decode {name}")
            loaded[name] = (data, image)
    return [loaded[name] for name in spec.frames]


def run_peer(spec: PeerSpec) -> dict[str, Any]:
    """Run the talker and listener of ``spec`` (in rclpy's default context, initialised and shut
    down here) and return the result (also written to ``spec.out``)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    frames = _load_frames(spec)
    qos = spec.qos or ["sensor_data"] * len(frames)
    if len(qos) != len(frames) or not set(qos) <= set(QOS_KINDS):
        raise ViscompassError(f"qos needs one of {', '.join(QOS_KINDS)} per frame")
    started = time.monotonic()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        peer = _Peer(rclpy, spec)
        result: dict[str, Any] = {"matched": peer.spin_until(peer.matched, spec.startup_s), "sent": []}
        if result["matched"] and spec.rate_hz > 0:
            result["warm_up_frames"] = _warm_up(peer, spec, frames[0], started)
        if result["matched"]:
            _send(peer, spec, frames, qos, result, started)
            peer.spin_until(lambda: len(peer.confidences) >= len(result["sent"]), spec.drain_s)
            peer.spin_until(lambda: False, min(spec.drain_s, 0.3))  # the poses of the last frames
        result.update(graph=_graph(peer.listener, spec), poses=peer.poses, confidences=peer.confidences)
        result["field_sides"] = peer.field_sides
        result["fused"] = peer.fused
        peer.talker.destroy_node()
        peer.listener.destroy_node()
    finally:
        rclpy.try_shutdown()
    write_bytes_atomic(Path(spec.out), json.dumps(result).encode())
    return result


def _warm_up(peer: _Peer, spec: PeerSpec, frame: tuple[bytes, Any], started: float) -> int:
    """Before a streamed run (``rate_hz`` > 0): the first frame, every ``resend_s``, until the
    node answers it (within ``startup_s``), then its answers forgotten; the frames it took.

    Seeing the node's subscription is not the node seeing ours: Fast DDS matches a Cyclone
    reader about a second before Cyclone matches the writer, and a stream started at once loses
    that second (measured: 270 of 300 frames at 30 Hz). Lockstep runs resend until answered."""
    data, image = frame
    sent = 0
    while not peer.confidences and time.monotonic() - started < spec.startup_s:
        peer.publish_frame(data, image, "sensor_data")
        sent += 1
        peer.spin_until(lambda: bool(peer.confidences), spec.resend_s)
    peer.spin_until(lambda: False, spec.settle_s)  # the warm-up's late answers, then forgotten
    peer.poses.clear()
    peer.confidences.clear()
    peer.field_sides.clear()
    peer.fused.clear()
    return sent


def _send(peer: _Peer, spec: PeerSpec, frames: list[tuple[bytes, Any]], qos: list[str], result: dict, started: float) -> None:
    """Publish every frame (lockstep or at ``rate_hz``), the flag before ``second_half_from``."""
    period = 1.0 / spec.rate_hz if spec.rate_hz > 0 else 0.0
    next_t = time.monotonic()
    for index, ((data, image), kind) in enumerate(zip(frames, qos)):
        if index == spec.second_half_from:  # every frame sent so far answered first (resent ones too), then the flag
            peer.spin_until(lambda: len(peer.confidences) >= len(result["sent"]), 3 * spec.resend_s)
            peer.flag_pub.publish(peer.Bool(data=True))
            peer.spin_until(lambda: False, spec.settle_s)
        while time.monotonic() - started < spec.total_s:
            if period:
                peer.spin_until(lambda t=next_t: time.monotonic() >= t, max(0.0, next_t - time.monotonic()))
                next_t += period
            before = len(peer.confidences)
            stamp = peer.publish_frame(data, image, kind)
            result["sent"].append({"index": index, "stamp_ns": stamp, "qos": kind})
            if period or peer.spin_until(lambda b=before: len(peer.confidences) > b, spec.resend_s):
                break


def main(argv: list[str] | None = None) -> int:
    """``python -m viscompass.ros.rclpy_camera SPEC.json``: exit 0 when the node's endpoints matched."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m viscompass.ros.rclpy_camera SPEC.json", file=sys.stderr)
        return 2
    result = run_peer(PeerSpec.load(argv[0]))
    return 0 if result["matched"] else 1


if __name__ == "__main__":
    sys.exit(main())
