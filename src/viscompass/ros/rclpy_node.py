"""The compass node as an ``rclpy`` node (where ROS 2 is installed): a thin layer over
:class:`viscompass.ros.node.CompassNode`, with the same topics, QoS and parameters as the DDS
transport: the fused heading (``fuse``/``imu_topic``: ``sensor_msgs/Imu`` and the fall topic in,
the fused pose and flip probability out) and the moving head (``mount_from_tf``: ``/tf`` and the
latched ``/tf_static`` into the node's tf buffer) included; the per-frame work is the node's
(:mod:`viscompass.ros.frame_step`). The live page and the debug image (``web_port``,
``debug_image``) are served as over DDS (:mod:`viscompass.ros.live_feed`). The node's
parameters are declared, so ``--ros-args --params-file`` works too.

``/tf`` needs ``tf2_msgs``, which every ROS 2 installation has but the PyPI wheels of Kilted do
not; without it the two tf topics are read over Cyclone DDS directly (the ``ros`` extra, on the
same domain; Cyclone matches Fast DDS writers by type name, :mod:`viscompass.ros.dds`), and
the ROS graph does not list those two subscriptions.

rclpy installs no signal handlers here: the caller's SIGINT/SIGTERM handling (``ros-node``
sets ``stop``) shuts the node down cleanly, where rclpy's own handlers would raise
``ExternalShutdownException`` out of the executor. The domain id is passed to ``rclpy.init``,
so ``--domain-id`` wins over ``ROS_DOMAIN_ID``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import fields
from typing import Any

import numpy as np

from ..errors import ViscompassError
from .live_feed import DEBUG_IMAGE_FORMAT, DebugImage, start_live_feed
from .node import CompassNode, NodeOutput
from .params import NodeParams, with_overrides
from .pose import PoseFields
from .tf import TfBuffer


def run_rclpy_node(
    node: CompassNode,
    params: NodeParams,
    name: str,
    stop: threading.Event,
    max_frames: int | None = None,
    *,
    domain_id: int | None = None,
    ros_args: Sequence[str] = (),
    info: Callable[[str], None] | None = None,
    warn: Callable[[str], None] | None = None,
) -> None:
    """Spin an rclpy node around ``node`` until ``stop`` is set (or rclpy shuts down).

    Parameters
    ----------
    node, params, name
        The node logic, its parameters and the ROS node name.
    stop
        Set it to stop; it is set when rclpy shuts down.
    max_frames
        Stop after this many frames (processed or bad).
    domain_id
        The ROS domain id (``None``: ``ROS_DOMAIN_ID``, else 0).
    ros_args
        ROS arguments, as after ``--ros-args`` (``-p name:=value``, ``--params-file F``, ``-r __node:=N``).
    info, warn
        Where the live page's address and the debug image's failures go (default: the node's logger).

    Where an rclpy context is already running (an application that embeds the node), it is
    used as it is, and ``domain_id`` and ``ros_args`` are refused.
    """
    try:
        import rclpy
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, qos_profile_sensor_data
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu
        from std_msgs.msg import Bool, Empty, Float32
    except ImportError as exc:
        raise ViscompassError(f"--transport rclpy needs a sourced ROS 2 installation ({exc}); use --transport dds") from None

    owns_context = not rclpy.ok()  # an application that already runs rclpy keeps its context
    if owns_context:
        args = ["viscompass", "--ros-args", *ros_args] if ros_args else None
        try:
            rclpy.init(args=args, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # noqa: BLE001 - rcl refuses malformed --ros-args with its own exception types
            raise ViscompassError(f"rclpy refused to start ({type(exc).__name__}: {exc}); check --ros-args") from None
    elif domain_id is not None or ros_args:
        raise ViscompassError("rclpy is already initialised in this process: give the domain id and ROS arguments there")
    ros = rclpy.create_node(name)
    declared = {f.name: getattr(params, f.name) for f in fields(params)}
    for key, value in declared.items():
        ros.declare_parameter(key, value)
    values = {k: ros.get_parameter(k).value for k in declared}
    tf_over_dds: Any | None = None

    def release() -> None:  # what the node holds: its tf reader, the node, the context if ours
        if tf_over_dds is not None:
            tf_over_dds.close()
        ros.destroy_node()
        if owns_context:
            rclpy.try_shutdown()

    try:
        params = with_overrides(params, {k: v for k, v in values.items() if v != declared[k]}, "ROS parameters").validate()
    except ViscompassError:
        release()
        raise
    node.configure(params)
    logger = ros.get_logger()

    def log_info(message: str) -> None:
        logger.info(message)

    def log_warning(message: str) -> None:
        logger.warning(message)

    default = QoSProfile(depth=10)
    image_type, topic = (
        (CompressedImage, params.image_topic.rstrip("/") + "/compressed") if params.compressed else (Image, params.image_topic)
    )
    subs: list[Any] = [ros.create_subscription(image_type, topic, node.offer, qos_profile_sensor_data)]
    side = None
    if not node.source.relative:
        subs.append(ros.create_subscription(CameraInfo, params.camera_info_topic, node.set_camera_info, qos_profile_sensor_data))
        subs.append(ros.create_subscription(Bool, params.second_half_topic, lambda m: node.set_second_half(m.data), default))
        if params.position_prior_topic:
            prior_type = PoseWithCovarianceStamped
            subs.append(ros.create_subscription(prior_type, params.position_prior_topic, node.position_prior, default))
        side = ros.create_publisher(Float32, params.field_side_topic, default)
    fused_pub = flip_pub = None
    if node.fusion is not None:
        if params.imu_topic:
            # raw: the CDR bytes, of which the node reads the stamp and the z rate (no Imu object per sample)
            subs.append(ros.create_subscription(Imu, params.imu_topic, node.imu_cdr, qos_profile_sensor_data, raw=True))
        subs.append(ros.create_subscription(Empty, params.fall_topic, lambda _m: node.fall(), default))
        fused_pub = ros.create_publisher(PoseWithCovarianceStamped, params.fused_pose_topic, default)
        flip_pub = ros.create_publisher(Float32, params.flip_topic, default)
    try:
        tf_over_dds = None if node.tf is None else subscribe_tf(ros, node.tf, subs, info or log_info, warn or log_warning)
    except ViscompassError:
        release()
        raise
    pose_pub = ros.create_publisher(PoseWithCovarianceStamped, params.pose_topic, default)
    debug_pub = ros.create_publisher(CompressedImage, params.debug_image_topic, default) if params.debug_image else None

    def publish_debug(image: DebugImage) -> None:
        assert debug_pub is not None
        msg = CompressedImage(format=DEBUG_IMAGE_FORMAT, data=image.jpeg)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(image.stamp_ns, 1_000_000_000)
        msg.header.frame_id = image.frame_id
        debug_pub.publish(msg)

    confidence_pub = ros.create_publisher(Float32, params.confidence_topic, default)
    # one message per topic, refilled every frame: publish() serialises it before it returns, and
    # pose_message sets every field a pose carries (making the nested messages anew costs more)
    pose_msg, fused_msg, number = PoseWithCovarianceStamped(), PoseWithCovarianceStamped(), Float32()

    def publish(output: NodeOutput) -> None:
        if output.pose is not None:
            pose_pub.publish(pose_message(pose_msg, output.pose))
        number.data = float(output.confidence)
        confidence_pub.publish(number)
        if side is not None and output.p_opponent_half is not None:
            number.data = float(output.p_opponent_half)
            side.publish(number)
        if fused_pub is not None and flip_pub is not None and output.fused is not None and output.fused_pose is not None:
            fused_pub.publish(pose_message(fused_msg, output.fused_pose))
            number.data = float(output.fused.flip_probability)
            flip_pub.publish(number)

    try:
        feed = start_live_feed(node, params, publish_debug, info or log_info, warn or log_warning)
    except ViscompassError:
        release()
        raise
    worker = threading.Thread(target=node.spin, args=(publish, stop, max_frames), name="compass-worker", daemon=True)
    worker.start()
    executor = preferred_executor(ros.context, SingleThreadedExecutor)
    executor.add_node(ros)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        stop.set()
        node.wake()
        worker.join(timeout=5.0)
        if feed is not None:
            feed.close()
        release()
        if tf_over_dds is not None:
            node.stats.bad += tf_over_dds.errors


def preferred_executor(context: Any, fallback: Callable[..., Any]) -> Any:
    """rclpy's events executor where it has one (``rclpy.experimental``, from Kilted): its C++
    loop costs the Python side about a third of the single-threaded executor's CPU per message
    (0.36-0.46 ms instead of 1.1-1.15 ms per ``sensor_msgs/Imu``, measured), which at an IMU's
    200 Hz leaves the compass's worker thread the GIL; else ``fallback`` (a single-threaded one)."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return fallback(context=context)
    return EventsExecutor(context=context)


def pose_message(msg: Any, p: PoseFields) -> Any:
    """Fill an rclpy ``geometry_msgs/PoseWithCovarianceStamped`` ``msg`` with ``p`` (every field
    but ``position.z``, which stays 0); returns it. The covariance goes in as a float64 array,
    which the message takes as it is (a list is checked value by value, then converted)."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(p.stamp_ns, 1_000_000_000)
    msg.header.frame_id = p.frame_id
    msg.pose.pose.position.x, msg.pose.pose.position.y = p.x, p.y
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = p.quaternion
    msg.pose.covariance = np.array(p.covariance, dtype=np.float64)
    return msg


def subscribe_tf(ros: Any, tf: TfBuffer, subs: list[Any], info: Callable[[str], None], warn: Callable[[str], None]) -> Any | None:
    """Feed ``/tf`` and the latched ``/tf_static`` into ``tf``: rclpy subscriptions (appended to
    ``subs``, QoS as tf2_ros's listener) with ``tf2_msgs``; without it (the PyPI wheels) a Cyclone
    DDS transport on the rclpy node's domain, returned for the caller to close (said to ``info``;
    messages it cannot read are warned about once, then counted in its ``errors``)."""
    try:
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from tf2_msgs.msg import TFMessage
    except ImportError:
        pass
    else:
        static = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        subs.append(ros.create_subscription(TFMessage, "/tf", tf.add_message, QoSProfile(depth=100)))
        subs.append(ros.create_subscription(TFMessage, "/tf_static", lambda msg: tf.add_message(msg, static=True), static))
        return None
    try:
        from . import dds
    except ImportError as exc:
        raise ViscompassError(
            f"mount_from_tf over --transport rclpy needs tf2_msgs (ros-<distro>-tf2-msgs) or cyclonedds ({exc}): "
            "install either, e.g. pip install 'viscompass[ros]'"
        ) from None
    domain = ros.context.get_domain_id()
    transport = dds.DdsTransport(domain, warn)
    transport.subscribe_tf(tf)
    info(f"tf2_msgs is not installed: /tf and /tf_static are read over Cyclone DDS (domain {domain}), outside the ROS graph")
    return transport
