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
