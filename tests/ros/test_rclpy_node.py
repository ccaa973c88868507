"""The rclpy layer: the same node logic as an rclpy node, where ROS 2 is installed."""

from __future__ import annotations

import math
import os
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not importable here (no ROS 2 installation); the DDS tests cover the node")


def test_rclpy_node_publishes_the_heading(loopback_network, panorama, small_camera) -> None:  # pragma: no cover - needs ROS 2
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import Image

    from tests.support.maps import make_map
    from viscompass.absolute import AbsoluteCompass
    from viscompass.ros import CompassNode, MapHeadingSource, NodeParams
    from viscompass.ros.rclpy_node import run_rclpy_node
    from viscompass.ros.rosmsg import image_fields, yaw_from_quaternion
    from viscompass.synthetic.panorama import render_view

    fmap = make_map(panorama, small_camera, [22.5 * i for i in range(16)])
    params = NodeParams(image_topic="/vc_rclpy_test/image_raw", pose_topic="/vc_rclpy_test/pose")
    node = CompassNode(MapHeadingSource(AbsoluteCompass(fmap)), params)
    # an application's own context: the node uses it as it is; no rclpy signal handlers in pytest
    rclpy.init(domain_id=150 + os.getpid() % 50, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    worker = threading.Thread(target=run_rclpy_node, args=(node, params, "visual_compass_test", stop), daemon=True)
    worker.start()
    time.sleep(1.0)
    client = rclpy.create_node("vc_rclpy_test_client")
    got: list[float] = []
    client.create_subscription(
        PoseWithCovarianceStamped,
        params.pose_topic,
        lambda m: got.append(
            yaw_from_quaternion(
                m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z, m.pose.pose.orientation.w
            )
        ),
        10,
    )
    pub = client.create_publisher(Image, params.image_topic, qos_profile_sensor_data)
    f = image_fields(render_view(panorama, small_camera, math.radians(60.0)))
    msg = Image(height=f.height, width=f.width, encoding=f.encoding, is_bigendian=0, step=f.step, data=f.data.tobytes())
    deadline = time.monotonic() + 20
    while not got and time.monotonic() < deadline:
        pub.publish(msg)
        rclpy.spin_once(client, timeout_sec=0.2)
    stop.set()
    worker.join(10)
    client.destroy_node()
    rclpy.shutdown()
    assert got and abs(math.degrees(math.remainder(got[0] - math.radians(60.0), 2 * math.pi))) < 1.5


def test_ros_arguments_rclpy_refuses_are_a_user_error(
    loopback_network, panorama, small_camera
) -> None:  # pragma: no cover - needs ROS 2
    from tests.support.maps import make_map
    from viscompass.absolute import AbsoluteCompass
    from viscompass.errors import ViscompassError
    from viscompass.ros import CompassNode, MapHeadingSource, NodeParams
    from viscompass.ros.rclpy_node import run_rclpy_node

    node = CompassNode(MapHeadingSource(AbsoluteCompass(make_map(panorama, small_camera, [0.0, 90.0]))), NodeParams())
    with pytest.raises(ViscompassError, match="rclpy refused to start.*--ros-args"):
        run_rclpy_node(node, NodeParams(), "visual_compass", threading.Event(), ros_args=["-p", "not a parameter"])
    assert not rclpy.ok()
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(domain_id=150 + os.getpid() % 50, signal_handler_options=SignalHandlerOptions.NO)
    try:  # an application's running context is used as it is: a domain id for it is refused, not ignored
        with pytest.raises(ViscompassError, match="already initialised"):
            run_rclpy_node(node, NodeParams(), "visual_compass", threading.Event(), domain_id=3)
    finally:
        rclpy.shutdown()


def test_rclpy_node_serves_the_live_page_and_the_debug_image(
    loopback_network, panorama, small_camera
) -> None:  # pragma: no cover - needs ROS 2
    """``web_port`` and ``debug_image`` on the rclpy transport: the page's state is the published
    pose's heading, and the debug images (JPEG, the input's size, stamp and frame_id) come at
    most ``debug_image_rate`` a second under a faster camera."""
    import json
    import re

    import cv2
    import numpy as np
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import CompressedImage, Image

    from tests.support.http import BoundedClient
    from tests.support.maps import make_map
    from viscompass.absolute import AbsoluteCompass
    from viscompass.ros import CompassNode, MapHeadingSource, NodeParams
    from viscompass.ros.rclpy_node import run_rclpy_node
    from viscompass.ros.rosmsg import image_fields, yaw_from_quaternion
    from viscompass.synthetic.panorama import render_view

    fmap = make_map(panorama, small_camera, [22.5 * i for i in range(16)])
    prefix = f"/vc_rclpy_web{os.getpid()}"
    params = NodeParams(
        image_topic=f"{prefix}/image_raw",
        pose_topic=f"{prefix}/pose",
        debug_image_topic=f"{prefix}/debug_image",
        web_port=0,
        debug_image=True,
        debug_image_rate=4.0,
    )
    node = CompassNode(MapHeadingSource(AbsoluteCompass(fmap)), params)
    said: list[str] = []
    rclpy.init(domain_id=150 + (os.getpid() + 7) % 50, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    worker = threading.Thread(
        target=run_rclpy_node, args=(node, params, "visual_compass_web_test", stop), kwargs={"info": said.append}, daemon=True
    )
    worker.start()
    client = rclpy.create_node("vc_rclpy_web_client")
    poses: dict[int, float] = {}
    debug: list[tuple[int, str, bytes, float]] = []

    def stamp_of(msg) -> int:
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def on_pose(msg) -> None:
        o = msg.pose.pose.orientation
        poses[stamp_of(msg)] = yaw_from_quaternion(o.x, o.y, o.z, o.w)

    client.create_subscription(PoseWithCovarianceStamped, params.pose_topic, on_pose, 10)
    client.create_subscription(
        CompressedImage,
        params.debug_image_topic,
        lambda m: debug.append((stamp_of(m), m.header.frame_id, bytes(m.data), time.monotonic())),
        QoSProfile(depth=10),
    )
    pub = client.create_publisher(Image, params.image_topic, qos_profile_sensor_data)
    view = render_view(panorama, small_camera, math.radians(60.0))
    f = image_fields(view)

    def send() -> int:
        stamp = time.time_ns()
        msg = Image(height=f.height, width=f.width, encoding=f.encoding, is_bigendian=0, step=f.step, data=f.data.tobytes())
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        msg.header.frame_id = "camera_optical_frame"
        pub.publish(msg)
        return stamp

    try:
        deadline = time.monotonic() + 30
        while not poses and time.monotonic() < deadline:
            send()
            rclpy.spin_once(client, timeout_sec=0.2)
        assert poses, "no pose from the rclpy node"
        (url,) = [m.group(1) for s in said if (m := re.search(r"live view: (http://127\.0\.0\.1:\d+/)", s))]
        http = BoundedClient(url)
        assert b'id="dial"' in http.get("")[1]
        for _ in range(20):  # the feed shows the answer within its poll period of the node's publishing it
            state = json.loads(http.get("state.json")[1])
            if state is not None:
                break
            time.sleep(0.1)
        stamp = state["stamp_ns"]
        deadline = time.monotonic() + 5
        while stamp not in poses and time.monotonic() < deadline:
            rclpy.spin_once(client, timeout_sec=0.1)
        assert state["heading_deg"] == pytest.approx(math.degrees(poses[stamp]) % 360.0, abs=1e-6)
        start, sent = time.monotonic(), set()
        while time.monotonic() - start < 3.0:  # a 20 Hz camera
            sent.add(send())
            rclpy.spin_once(client, timeout_sec=0.05)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            rclpy.spin_once(client, timeout_sec=0.05)
    finally:
        stop.set()
        worker.join(10)
        client.destroy_node()
        rclpy.shutdown()
    got = [d for d in debug if d[0] in sent]
    assert len(got) >= 3 and len(got) <= 4.0 * (got[-1][3] - got[0][3]) + 2, len(got)
    summary = node.stats.summary()  # the feed's counts, as --stats writes them
    assert summary["debug_image_published"] >= len(got) and summary["debug_image_skipped"] > 0
    for _, frame_id, jpeg, _ in got:
        assert frame_id == "camera_optical_frame"
        assert cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).shape == view.shape


def test_rclpy_node_takes_each_frames_mount_from_tf_and_skips_a_stale_one(
    loopback_network, panorama, small_camera
) -> None:  # pragma: no cover - needs ROS 2
    """A camera on a moving head, ``mount_from_tf`` on the rclpy transport (switched on by a ROS
    parameter override): each frame's mount is ``base_footprint`` <- its ``frame_id`` from ``/tf``
    at its stamp (pan and tilt per frame, the optical frame latched on ``/tf_static``), so the
    published heading is the base's; a frame stamped a second after the newest transform is
    counted (``no_tf``) and gets no pose. The transforms come from a Cyclone DDS writer of
    ``tf2_msgs/TFMessage`` (the Kilted wheels have no tf2_msgs; without it the node reads the tf
    topics over Cyclone DDS, with it over rclpy)."""
    import importlib.util

    from geometry_msgs.msg import PoseWithCovarianceStamped
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import Image

    from tests.support.maps import make_map
    from viscompass.absolute import AbsoluteCompass
    from viscompass.camera import CameraMount
    from viscompass.ros import CompassNode, MapHeadingSource, NodeParams
    from viscompass.ros import messages as m
    from viscompass.ros.dds import STATIC_QOS, DdsTransport
    from viscompass.ros.rclpy_node import run_rclpy_node
    from viscompass.ros.rosmsg import image_fields, ns_to_stamp, yaw_from_quaternion
    from viscompass.synthetic.panorama import render_view

    fmap = make_map(panorama, small_camera, [22.5 * i for i in range(16)])
    prefix = f"/vc_rclpy_head{os.getpid()}"
    params = NodeParams(image_topic=f"{prefix}/image_raw", pose_topic=f"{prefix}/pose", base_frame="base_footprint")
    node = CompassNode(MapHeadingSource(AbsoluteCompass(fmap)), params)
    assert node.tf is None
    domain = 150 + (os.getpid() + 13) % 50
    ros_args = ["vc", "--ros-args", "-p", "mount_from_tf:=true"]  # the application's context carries the override
    rclpy.init(args=ros_args, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    said: list[str] = []
    stop = threading.Event()
    worker = threading.Thread(
        target=run_rclpy_node, args=(node, params, "visual_compass_head_test", stop), kwargs={"info": said.append}, daemon=True
    )
    worker.start()
    dds = DdsTransport(domain, print)
    tf_writer, static_writer = dds.writer("/tf", m.TFMessage), dds.writer("/tf_static", m.TFMessage, STATIC_QOS)
    client = rclpy.create_node("vc_rclpy_head_client")
    poses: dict[int, float] = {}

    def on_pose(msg) -> None:
        o = msg.pose.pose.orientation
        poses[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = yaw_from_quaternion(o.x, o.y, o.z, o.w)

    client.create_subscription(PoseWithCovarianceStamped, params.pose_topic, on_pose, 10)
    pub = client.create_publisher(Image, params.image_topic, qos_profile_sensor_data)

    def transform(stamp_ns: int, parent: str, child: str, q: tuple[float, float, float, float]) -> m.TransformStamped:
        header = m.Header(m.Time(*ns_to_stamp(stamp_ns)), parent)
        return m.TransformStamped(header, child, m.Transform(m.Vector3(), m.Quaternion(*q)))

    def image(view, stamp_ns: int) -> Image:
        f = image_fields(view)
        msg = Image(height=f.height, width=f.width, encoding=f.encoding, is_bigendian=0, step=f.step, data=f.data.tobytes())
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.header.frame_id = "camera_optical_frame"
        return msg

    def until(predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            rclpy.spin_once(client, timeout_sec=0.05)

    base = [20.0, 110.0, 200.0, 290.0]
    head = [(40.0, 0.0), (-40.0, 15.0), (25.0, 10.0), (-25.0, 5.0)]
    try:
        until(lambda: node.tf is not None and pub.get_subscription_count() > 0, 30, "the node's subscriptions")
        assert node.tf is not None  # made by the ROS parameter
        until(lambda: tf_writer.get_matched_subscriptions() and static_writer.get_matched_subscriptions(), 30, "the tf readers")
        static_writer.write(m.TFMessage([transform(0, "head_tilt", "camera_optical_frame", (-0.5, 0.5, -0.5, 0.5))]))
        stamps = []
        for h, (pan, tilt) in zip(base, head):
            stamp = time.time_ns()
            p, t = math.radians(pan), math.radians(tilt)
            tf_writer.write(
                m.TFMessage(
                    [
                        transform(stamp, "base_footprint", "head_pan", (0.0, 0.0, math.sin(p / 2), math.cos(p / 2))),
                        transform(stamp, "head_pan", "head_tilt", (0.0, math.sin(t / 2), 0.0, math.cos(t / 2))),
                    ]
                )
            )

            def arrived(s=stamp) -> bool:
                try:
                    return node.tf is not None and node.tf.mount("base_footprint", "camera_optical_frame", s * 1e-9) is not None
                except Exception:  # noqa: BLE001 - not connected yet
                    return False

            until(arrived, 10, "the head's transforms")
            view = render_view(panorama, small_camera.with_mount(CameraMount(p, t)), math.radians(h))
            deadline = time.monotonic() + 20
            while stamp not in poses:  # best effort: again until answered
                assert time.monotonic() < deadline, "no pose for a frame with its transform"
                pub.publish(image(view, stamp))
                rclpy.spin_once(client, timeout_sec=0.3)
            stamps.append(stamp)
        stale = stamps[-1] + 1_000_000_000  # a second after the newest transform (tf_max_gap 0.1 s)
        view = render_view(panorama, small_camera.with_mount(CameraMount(0.0, 0.0)), math.radians(base[-1]))
        deadline = time.monotonic() + 20
        while node.stats.no_tf == 0:
            assert time.monotonic() < deadline, "the stale frame was not counted"
            pub.publish(image(view, stale))
            rclpy.spin_once(client, timeout_sec=0.3)
        for _ in range(5):
            rclpy.spin_once(client, timeout_sec=0.1)
    finally:
        stop.set()
        worker.join(10)
        dds.close()
        client.destroy_node()
        rclpy.shutdown()
    errors = [abs(math.degrees(math.remainder(poses[s] - math.radians(h), 2 * math.pi))) for s, h in zip(stamps, base)]
    assert max(errors) < 3.0, errors  # the base's heading: a static mount would be off by the pan (25-40 degrees)
    assert stale not in poses and node.stats.no_tf >= 1
    if importlib.util.find_spec("tf2_msgs") is None:
        assert any("tf2_msgs is not installed" in s and f"domain {domain}" in s for s in said), said


def test_a_refilled_pose_message_equals_a_new_one() -> None:  # pragma: no cover - needs ROS 2
    """The node refills one message per topic: every field a pose carries is overwritten."""
    import numpy as np
    from geometry_msgs.msg import PoseWithCovarianceStamped

    from viscompass.ros.pose import PoseFields, pose_covariance
    from viscompass.ros.rclpy_node import pose_message
    from viscompass.ros.rosmsg import quaternion_from_yaw

    first = PoseFields(1_500_000_001, "map", 1.0, -2.0, quaternion_from_yaw(0.3), pose_covariance(0.05, None))
    position_cov = np.array([[0.5, 0.1], [0.1, 0.4]])
    second = PoseFields(2_000_000_002, "field", 0.0, 0.0, quaternion_from_yaw(2.0), pose_covariance(0.1, position_cov))
    reused = pose_message(PoseWithCovarianceStamped(), first)
    assert pose_message(reused, second) == pose_message(PoseWithCovarianceStamped(), second)
    assert reused.pose.covariance.tolist() == list(second.covariance)
    assert (reused.header.stamp.sec, reused.header.stamp.nanosec, reused.header.frame_id) == (2, 2, "field")
