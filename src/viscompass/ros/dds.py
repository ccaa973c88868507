"""The compass node on ROS 2's own wire protocol (DDS/RTPS) through ``cyclonedds``.

Topics and types are named as ROS 2 names them (``rt/image_raw``,
``sensor_msgs::msg::dds_::Image_``), so ROS 2 nodes on the same domain see and use them with
no ROS installation on this side. QoS follows ROS 2's profiles: images and ``camera_info``
with the *sensor data* profile (best effort, keep last 5, volatile; matches reliable and
best-effort publishers), outputs and commands with the *default* profile (reliable, keep last
10, volatile), the debug image too (written by the live feed's thread, never the compass's).

**Configuration.** Every participant's Cyclone DDS configuration is :data:`FASTDDS_COMPATIBILITY`
followed by ``$CYCLONEDDS_URI`` (files or XML fragments; the later ones win). The fragment makes
Cyclone DDS ignore the XTypes type information of Fast DDS participants (vendor id 1.15): Fast
DDS 3 (ROS 2 Kilted) announces type objects for types with a header or a sequence that
Cyclone's assignability check refuses, so without it no ``Image``, ``CameraInfo`` or
``PoseWithCovarianceStamped`` is exchanged with ``rmw_fastrtps_cpp`` nodes, silently. Matching
then relies on the type names, as in ROS 2 before XTypes. The option needs cyclonedds 11.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from cyclonedds.core import DDSException, Listener, Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ..errors import ViscompassError
from . import messages as m
from .live_feed import DEBUG_IMAGE_FORMAT, DebugImage, start_live_feed
from .node import CompassNode, NodeOutput, Recorder
from .params import NODE_NAME, NodeParams
from .pose import PoseFields
from .rosmsg import ns_to_stamp
from .tf import TfBuffer

SENSOR_DATA_QOS = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5), Policy.Durability.Volatile)
DEFAULT_QOS = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.History.KeepLast(10),
    Policy.Durability.Volatile,
)
#: ``/tf_static`` is latched: a transient-local reader receives the transforms sent before it started.
STATIC_QOS = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.History.KeepLast(100),
    Policy.Durability.TransientLocal,
)
#: The IMU with fusion: the sensor data profile, but a history deep enough for every sample between
#: two frames (10 s at 200 Hz), as the samples wait in the reader for the compass's worker to take them.
IMU_QUEUE = 2000
IMU_QOS = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(IMU_QUEUE), Policy.Durability.Volatile)
#: ``ros_discovery_info``: as rmw_dds_common's graph cache publishes it (reliable, transient local, keep last 1).
GRAPH_QOS = Qos(
    Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
    Policy.History.KeepLast(1),
    Policy.Durability.TransientLocal,
)


#: Cyclone DDS configuration put before the user's: ignore Fast DDS's XTypes type information.
FASTDDS_COMPATIBILITY = (
    "<CycloneDDS><Domain Id='any'><Compatibility><IgnoreTypeInformation>1.15</IgnoreTypeInformation>"
    "</Compatibility></Domain></CycloneDDS>"
)

_domains: dict[int, Domain] = {}  # kept alive: a domain lives as long as its handle
_DOMAIN_EXISTS = -4  # DDS_RETCODE_PRECONDITION_NOT_MET: the process has that domain already
_domains_lock = threading.Lock()


def cyclone_config(environ: Mapping[str, str] = os.environ) -> str:
    """The Cyclone DDS configuration of the node's participants: :data:`FASTDDS_COMPATIBILITY`,
    then ``CYCLONEDDS_URI`` (a comma-separated list of files and XML fragments), which overrides it."""
    user = environ.get("CYCLONEDDS_URI", "").strip()
    return f"{FASTDDS_COMPATIBILITY},{user}" if user else FASTDDS_COMPATIBILITY


def participant(domain_id: int, environ: Mapping[str, str] = os.environ) -> DomainParticipant:
    """A participant on ``domain_id`` with :func:`cyclone_config`. The domain is configured once
    per process, by its first participant (one that the application created before keeps its
    configuration); a configuration Cyclone DDS refuses is a user error."""
    with _domains_lock:
        if domain_id not in _domains:
            config = cyclone_config(environ)
            try:
                _domains[domain_id] = Domain(domain_id, config)
            except DDSException as exc:
                if exc.code == _DOMAIN_EXISTS:
                    return DomainParticipant(domain_id)
                raise ViscompassError(
                    f"Cyclone DDS refused its configuration for domain {domain_id} ({exc}); check CYCLONEDDS_URI={config!r}"
                ) from None
        return DomainParticipant(domain_id)


def _header(stamp_ns: int, frame_id: str) -> m.Header:
    sec, nanosec = ns_to_stamp(stamp_ns)
    return m.Header(m.Time(sec, nanosec), frame_id)


def pose_message(output: NodeOutput) -> m.PoseWithCovarianceStamped | None:
    """The ``PoseWithCovarianceStamped`` of a node output (``None`` without a pose)."""
    return None if output.pose is None else pose_message_from_fields(output.pose)


def pose_message_from_fields(p: PoseFields) -> m.PoseWithCovarianceStamped:
    """``PoseWithCovarianceStamped`` of :class:`viscompass.ros.pose.PoseFields`."""
    qx, qy, qz, qw = p.quaternion
    pose = m.Pose(m.Point(p.x, p.y, 0.0), m.Quaternion(qx, qy, qz, qw))
    return m.PoseWithCovarianceStamped(_header(p.stamp_ns, p.frame_id), m.PoseWithCovariance(pose, list(p.covariance)))


class _Subscriptions:
    """Readers that call back with each received sample; failures to read are counted."""

    def __init__(self, participant: DomainParticipant, on_error: Callable[[Exception], None]):
        self.participant = participant
        self.on_error = on_error
        self.readers: list[DataReader] = []

    def add(self, topic: str, msgtype: type, qos: Qos, callback: Callable[[Any, float], None]) -> None:
        """Call ``callback(sample, received)`` for each sample of ``topic``.

        Latched samples (transient local, e.g. ``/tf_static``) can arrive while the reader is
        being made. Cyclone then calls the listener with no reader (``None``), so they are taken
        once the reader exists, as well as when the listener fires."""
        made: list[DataReader] = []

        def on_data(reader: DataReader | None) -> None:
            reader = reader if reader is not None else (made[0] if made else None)
            if reader is None:  # called back from inside the DataReader's construction: taken below
                return
            received = time.monotonic()
            try:
                samples = reader.take(N=32)
            except Exception as exc:  # noqa: BLE001 - a sample that does not deserialise
                self.on_error(exc)
                return
            for sample in samples:
                if isinstance(sample, InvalidSample):  # a writer left (dispose/unregister), no data
                    continue
                try:
                    callback(sample, received)
                except Exception as exc:  # noqa: BLE001 - never let a message kill the listener
                    self.on_error(exc)

        dds_topic: Topic[Any] = Topic(self.participant, m.dds_topic(topic), msgtype)
        reader = DataReader(self.participant, dds_topic, qos=qos, listener=Listener(on_data_available=on_data))
        made.append(reader)
        self.readers.append(reader)
        on_data(reader)  # what arrived while the reader was being made

    def queued(self, topic: str, msgtype: type, qos: Qos, depth: int) -> Callable[[], list[Any]]:
        """A reader without a callback: its samples wait in its history (``qos``, keeping the last
        ``depth``) until the returned function takes them, all there are, oldest first."""
        reader: DataReader = DataReader(self.participant, Topic(self.participant, m.dds_topic(topic), msgtype), qos=qos)
        self.readers.append(reader)

        def take() -> list[Any]:
            return [s for s in reader.take(N=depth) if not isinstance(s, InvalidSample)]

        return take


class DdsTransport:
    """One DDS participant holding the node's readers and writers."""

    def __init__(self, domain_id: int, warn: Callable[[str], None]):
        self.participant = participant(domain_id)
        self.warn = warn
        self.errors = 0
        self.subs = _Subscriptions(self.participant, self._on_error)
        self.writers: list[DataWriter] = []
        self._graph_writer: DataWriter | None = None

    def _on_error(self, exc: Exception) -> None:
        self.errors += 1
        if self.errors == 1:
            self.warn(f"a received message could not be read ({type(exc).__name__}: {exc}); skipped, further ones counted")

    def writer(self, topic: str, msgtype: type, qos: Qos = DEFAULT_QOS) -> DataWriter:
        writer: DataWriter = DataWriter(self.participant, Topic(self.participant, m.dds_topic(topic), msgtype), qos=qos)
        self.writers.append(writer)
        return writer

    def announce(self, node_name: str, namespace: str = "/") -> DataWriter:
        """Publish ROS 2's graph information (``ros_discovery_info``, as every rmw does): this
        participant holds the node ``namespace/node_name`` with all its readers and writers so far,
        so ``ros2 node list`` shows the node. Call it after the last endpoint is made; the sample is
        latched (transient local) for graph tools that start later. (rmw_fastrtps_cpp lists the
        node but does not tie the endpoints to it: ``ros2 topic info -v`` still shows them as a
        bare DDS application's.)"""

        def gid(guid: Any) -> m.Gid:
            return m.Gid(list(guid.bytes))

        info = m.ParticipantEntitiesInfo(
            gid(self.participant.guid),
            [
                m.NodeEntitiesInfo(
                    namespace,
                    node_name,
                    [gid(r.guid) for r in self.subs.readers],
                    [gid(w.guid) for w in self.writers],
                )
            ],
        )
        writer: DataWriter = DataWriter(
            self.participant, Topic(self.participant, "ros_discovery_info", m.ParticipantEntitiesInfo), qos=GRAPH_QOS
        )
        writer.write(info)
        self._graph_writer = writer
        return writer

    def close(self) -> None:
        """Detach every reader's listener, so that no sample calls into Python after this (a
        callback that runs while the interpreter shuts down can crash the process)."""
        for reader in self.subs.readers:
            reader.set_listener(None)

    def subscribe_tf(self, tf: TfBuffer) -> None:
        """Feed ``/tf`` and the latched ``/tf_static`` into ``tf``."""
        self.subs.add("/tf", m.TFMessage, DEFAULT_QOS, lambda msg, _r: tf.add_message(msg))
        self.subs.add("/tf_static", m.TFMessage, STATIC_QOS, lambda msg, _r: tf.add_message(msg, static=True))

    def image_topic(self, params: NodeParams) -> tuple[str, type]:
        if params.compressed:
            return params.image_topic.rstrip("/") + "/compressed", m.CompressedImage
        return params.image_topic, m.Image


def run_compass_node(
    node: CompassNode,
    params: NodeParams,
    domain_id: int,
    stop: threading.Event,
    warn: Callable[[str], None],
    max_frames: int | None = None,
    info: Callable[[str], None] | None = None,
    name: str = NODE_NAME,
) -> DdsTransport:
    """Run the compass node over DDS until ``stop`` is set; returns the transport (for its counts).

    With ``web_port`` or ``debug_image`` the live page and the debug image are served from a
    thread of their own (:mod:`viscompass.ros.live_feed`); the page's address goes to ``info``.
    The node is announced to ROS 2's graph as ``/name`` (:meth:`DdsTransport.announce`)."""
    dds = DdsTransport(domain_id, warn)
    topic, msgtype = dds.image_topic(params)

    def on_image(msg: Any, received: float) -> None:
        node.offer(msg, received)

    def on_second_half(msg: m.Bool, _received: float) -> None:
        node.set_second_half(msg.data)

    dds.subs.add(topic, msgtype, SENSOR_DATA_QOS, on_image)
    if not node.source.relative:
        dds.subs.add(params.camera_info_topic, m.CameraInfo, SENSOR_DATA_QOS, lambda msg, _r: node.set_camera_info(msg))
        dds.subs.add(params.second_half_topic, m.Bool, DEFAULT_QOS, on_second_half)
        if params.position_prior_topic:
            prior_type = m.PoseWithCovarianceStamped
            dds.subs.add(params.position_prior_topic, prior_type, DEFAULT_QOS, lambda msg, _r: node.position_prior(msg))
    fused_writer = flip_writer = None
    if node.fusion is not None:
        if params.imu_topic:
            node.imu_queued = dds.subs.queued(params.imu_topic, m.Imu, IMU_QOS, IMU_QUEUE)  # taken by the worker before each fix
        dds.subs.add(params.fall_topic, m.Empty, DEFAULT_QOS, lambda _msg, _r: node.fall())
        fused_writer = dds.writer(params.fused_pose_topic, m.PoseWithCovarianceStamped)
        flip_writer = dds.writer(params.flip_topic, m.Float32)
    if node.tf is not None:
        dds.subscribe_tf(node.tf)
    pose_writer = dds.writer(params.pose_topic, m.PoseWithCovarianceStamped)
    confidence_writer = dds.writer(params.confidence_topic, m.Float32)
    side_writer = None if node.source.relative else dds.writer(params.field_side_topic, m.Float32)

    def publish(output: NodeOutput) -> None:
        pose = pose_message(output)
        if pose is not None:
            pose_writer.write(pose)
        confidence_writer.write(m.Float32(float(output.confidence)))
        if side_writer is not None and output.p_opponent_half is not None:
            side_writer.write(m.Float32(float(output.p_opponent_half)))
        if fused_writer is not None and flip_writer is not None and output.fused is not None and output.fused_pose is not None:
            fused_writer.write(pose_message_from_fields(output.fused_pose))
            flip_writer.write(m.Float32(float(output.fused.flip_probability)))

    debug_writer = dds.writer(params.debug_image_topic, m.CompressedImage) if params.debug_image else None

    def publish_debug(image: DebugImage) -> None:
        assert debug_writer is not None
        debug_writer.write(m.CompressedImage(_header(image.stamp_ns, image.frame_id), DEBUG_IMAGE_FORMAT, image.jpeg))

    dds.announce(name)
    feed = start_live_feed(node, params, publish_debug, info or warn, warn)
    worker = threading.Thread(target=node.spin, args=(publish, stop, max_frames), name="compass-worker", daemon=True)
    worker.start()
    try:
        while not stop.is_set():
            stop.wait(0.2)
    finally:
        node.wake()
        worker.join(timeout=5.0)
        if feed is not None:
            feed.close()
        dds.close()
    node.stats.bad += dds.errors
    return dds


def run_recorder(
    recorder: Recorder, params: NodeParams, domain_id: int, stop: threading.Event, warn: Callable[[str], None]
) -> None:
    """Recording mode over DDS: images, camera_info, tf and the capture triggers, until ``stop``."""
    dds = DdsTransport(domain_id, warn)
    topic, msgtype = dds.image_topic(params)

    def capture(heading: float | None) -> None:
        if recorder.capture(heading):
            name, h, _ = recorder.captured[-1]
            warn(f"captured {name} at {math.degrees(h):.1f} deg ({len(recorder.captured)} frames)")

    dds.subs.add(topic, msgtype, SENSOR_DATA_QOS, lambda msg, received: recorder.offer(msg, received))
    dds.subs.add(params.camera_info_topic, m.CameraInfo, SENSOR_DATA_QOS, lambda msg, _r: recorder.set_camera_info(msg))
    dds.subscribe_tf(recorder.tf)
    dds.subs.add(params.capture_topic, m.Empty, DEFAULT_QOS, lambda _msg, _r: capture(None))
    dds.subs.add(params.capture_heading_topic, m.Float64, DEFAULT_QOS, lambda msg, _r: capture(float(msg.data)))
    try:
        while not stop.is_set():
            stop.wait(0.2)
    finally:
        dds.close()
