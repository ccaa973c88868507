"""The live node over the real transport: DDS (cyclonedds) on loopback, node in a subprocess.

The test plays a camera driver: it publishes rendered frames on ``image_raw`` (sensor-data
QoS) with ``camera_info``, and receives the node's pose, confidence and field side. Each run
uses its own domain id and topic prefix, on the loopback network of ``loopback_network`` (a
network namespace of its own where allowed, loopback-only configurations always), so it never
talks to another run or the network.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.support.maps import make_map
from tests.support.node_process import stop_node, wait_for
from viscompass.absolute import load_map, save_map
from viscompass.ros import NodeParams
from viscompass.ros import messages as m
from viscompass.ros.dds import DdsTransport
from viscompass.ros.dds_camera import CameraDriver, CompassListener, image_message
from viscompass.ros.pose import UNKNOWN_VARIANCE
from viscompass.synthetic.panorama import render_view

RATE = 8.0
STARTUP_S = 60.0


def _domain() -> int:
    return 1 + (os.getpid() * 7 + int(time.time())) % 200


@pytest.fixture(scope="module")
def dds_env(tmp_path_factory, loopback_network):
    """A work folder, a domain and a topic prefix; the network is loopback only (tests/ros/conftest.py)."""
    yield tmp_path_factory.mktemp("dds"), _domain(), f"/vc{os.getpid()}"


def _write_params(path: Path, prefix: str, **extra: object) -> NodeParams:
    values = {
        "image_topic": f"{prefix}/image_raw",
        "camera_info_topic": f"{prefix}/camera_info",
        "pose_topic": f"{prefix}/pose",
        "confidence_topic": f"{prefix}/confidence",
        "field_side_topic": f"{prefix}/field_side",
        "second_half_topic": f"{prefix}/second_half",
        "capture_topic": f"{prefix}/capture",
        "capture_heading_topic": f"{prefix}/capture_heading",
        "imu_topic": f"{prefix}/imu",
        "fall_topic": f"{prefix}/fall",
        "fused_pose_topic": f"{prefix}/fused_pose",
        "flip_topic": f"{prefix}/flip_probability",
        "position_prior_topic": f"{prefix}/localization_pose",
        **extra,
    }
    lines = ["visual_compass:", "  ros__parameters:"] + [f"    {k}: {json.dumps(v)}" for k, v in values.items()]
    path.write_text("\n".join(lines) + "\n")
    return NodeParams(**values)


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "viscompass.cli", *args],
        stdin=subprocess.PIPE,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        env=os.environ.copy(),
    )


@pytest.fixture(scope="module")
def node(dds_env, panorama, small_camera):
    root, domain, prefix = dds_env
    map_path = root / "field.vcmap"
    save_map(make_map(panorama, small_camera, [22.5 * i for i in range(16)]), map_path)
    params = _write_params(root / "params.yaml", prefix, max_rate=RATE)
    log, stats = root / "node.log", root / "stats.json"
    proc = _start(
        [
            "ros-node",
            "--map",
            str(map_path),
            "--params-file",
            str(root / "params.yaml"),
            "--domain-id",
            str(domain),
            "--stats",
            str(stats),
        ],
        log,
    )
    dds = DdsTransport(domain, print)
    driver, listener = CameraDriver(dds, params), CompassListener(dds, params)
    wait_for(driver.matched, STARTUP_S, "the node's image subscription", proc, log)
    yield SimpleNode(
        proc,
        driver,
        listener,
        log,
        stats,
        dds.writer(params.imu_topic, m.Imu),
        dds.writer(params.position_prior_topic, m.PoseWithCovarianceStamped),
    )
    dds.close()
    code = stop_node(proc)
    assert code == 0, log.read_text()


class SimpleNode:
    def __init__(self, proc, driver, listener, log, stats, imu, prior):
        self.proc, self.driver, self.listener, self.log, self.stats = proc, driver, listener, log, stats
        self.imu, self.prior = imu, prior

    def pose_for(self, image, camera, timeout: float = 10.0):
        """Publish ``image`` (again every 0.3 s: best effort) until the pose stamped with it comes."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            stamp = self.driver.publish(image, camera)
            t_end = time.monotonic() + 0.3
            while time.monotonic() < t_end:
                hit = [p for p in self.listener.poses if p.stamp_ns == stamp]
                if hit:
                    return hit[0]
                time.sleep(0.01)
            assert self.proc.poll() is None, self.log.read_text()
        pytest.fail(f"no pose for a published frame:\n{self.log.read_text()}")


def _deg_err(yaw: float, heading_deg: float) -> float:
    return abs(math.degrees(math.remainder(yaw - math.radians(heading_deg), 2 * math.pi)))


def test_headings_over_dds(node, panorama, small_camera) -> None:
    for heading in (10.0, 100.0, 200.0, 300.0):
        pose = node.pose_for(render_view(panorama, small_camera, math.radians(heading)), small_camera)
        assert _deg_err(pose.yaw, heading) < 1.5, heading
        assert pose.frame_id == "map"
        assert 0 < pose.covariance[35] < math.radians(3) ** 2 and pose.covariance[0] == UNKNOWN_VARIANCE
    assert node.listener.wait_for(4, 5, "confidences") and max(node.listener.confidences) > 0.9
    assert node.listener.wait_for(4, 5, "field_sides")


def test_fused_heading_over_dds_with_the_imu(node, panorama, small_camera) -> None:
    """The node fuses its fixes with an IMU topic and publishes the fused pose and the flip probability."""
    from viscompass.ros.rosmsg import ns_to_stamp

    view = render_view(panorama, small_camera, math.radians(150.0))
    deadline = time.monotonic() + 15
    while True:
        now = time.time_ns()
        for k in range(5):  # a still robot: zero rate, stamped on the camera's clock (the driver stamps time_ns)
            node.imu.write(m.Imu(header=m.Header(m.Time(*ns_to_stamp(now - (5 - k) * 10_000_000)), "imu")))
        node.pose_for(view, small_camera)
        fused = [p for p in node.listener.fused if _deg_err(p.yaw, 150.0) < 2.0]
        if len(fused) >= 3 and node.listener.flips and node.listener.flips[-1] < 0.05:
            break
        assert time.monotonic() < deadline, f"no fused pose near 150 degrees: {node.listener.fused[-3:]}\n{node.log.read_text()}"
    # the yaw variance is the belief's second moment: the mode's std^2 + flip probability x pi^2
    assert fused[-1].covariance[35] < math.radians(3.0) ** 2 + 0.05 * math.pi**2 and fused[-1].frame_id == "map"


def test_malformed_and_wrongly_encoded_frames_are_counted_not_fatal(node, panorama, small_camera) -> None:
    good = render_view(panorama, small_camera, math.radians(45.0))
    wrong = image_message(good, time.time_ns())
    wrong.encoding = "bgr9000"
    short = image_message(good, time.time_ns())
    short.data = short.data[:1000]
    deadline = time.monotonic() + 15
    while True:  # best effort: send again until the node has seen both (each in a rate slot of its own)
        for msg in (wrong, short):
            node.driver.image.write(msg)
            time.sleep(1.0 / RATE + 0.05)
        log = node.log.read_text()
        if "unsupported encoding 'bgr9000'" in log and "needs" in log:
            break
        assert time.monotonic() < deadline, log
    assert node.proc.poll() is None
    assert _deg_err(node.pose_for(good, small_camera).yaw, 45.0) < 1.5  # still working


def test_second_half_topic_flips_the_heading(node, panorama, small_camera) -> None:
    view = render_view(panorama, small_camera, math.radians(30.0))
    flag = node.driver.second_half
    deadline = time.monotonic() + 10
    while not flag.get_matched_subscriptions() and time.monotonic() < deadline:
        time.sleep(0.05)
    for flip, expected in ((True, 210.0), (False, 30.0)):
        flag.write(m.Bool(flip))
        deadline = time.monotonic() + 10  # the flag and the frames travel on separate topics
        while _deg_err(node.pose_for(view, small_camera).yaw, expected) > 1.5:
            assert time.monotonic() < deadline, f"the heading did not flip to {expected}"


def test_rate_limit_and_stale_frames_under_a_30hz_camera(node, panorama, small_camera) -> None:
    view = render_view(panorama, small_camera, math.radians(80.0))
    before = len(node.listener.poses)
    start = time.monotonic()
    while time.monotonic() - start < 2.0:
        node.driver.publish(view, small_camera)
        time.sleep(1 / 30)
    time.sleep(0.5)
    got = len(node.listener.poses) - before
    assert 1 <= got <= RATE * 2.5 + 2, got  # about 60 frames sent, at most RATE per second answered


def test_a_localisation_estimate_on_the_prior_topic_reaches_the_compass(node, panorama, small_camera) -> None:
    """The map here has one position (no landmarks), so the prior changes no answer: the node's
    count of frames estimated with a prior (checked at shutdown) shows it arrived."""
    from viscompass.ros.rosmsg import ns_to_stamp

    view = render_view(panorama, small_camera, math.radians(60.0))
    covariance = [0.0] * 36
    covariance[0] = covariance[7] = 0.25
    for _ in range(3):
        header = m.Header(m.Time(*ns_to_stamp(time.time_ns())), "map")
        pose = m.PoseWithCovariance(m.Pose(m.Point(1.0, -0.5, 0.0), m.Quaternion(0.0, 0.0, 0.0, 1.0)), covariance)
        node.prior.write(m.PoseWithCovarianceStamped(header, pose))
        assert _deg_err(node.pose_for(view, small_camera).yaw, 60.0) < 1.5


def test_stats_at_shutdown(node) -> None:
    code = stop_node(node.proc, signal.SIGINT)
    assert code == 0, node.log.read_text()
    stats = json.loads(node.stats.read_text())
    assert stats["bad"] >= 2 and stats["published"] >= 8 and stats["dropped"] > 0 and stats["prior_used"] >= 1
    assert stats["latency_ms_median"] > 0 and stats["latency_ms_p99"] >= stats["latency_ms_median"]


def test_recording_mode_builds_a_map_on_triggers(dds_env, panorama, small_camera) -> None:
    root, domain, prefix = dds_env
    prefix += "rec"
    params = _write_params(root / "rec.yaml", prefix)
    out, log = root / "recorded.vcmap", root / "rec.log"
    proc = _start(["ros-node", "--record", str(out), "--params-file", str(root / "rec.yaml"), "--domain-id", str(domain)], log)
    dds = DdsTransport(domain, print)
    driver = CameraDriver(dds, params)
    tf = dds.writer("/tf", m.TFMessage)
    capture = dds.writer(params.capture_topic, m.Empty)
    capture_at = dds.writer(params.capture_heading_topic, m.Float64)
    try:
        wait_for(
            lambda: (
                driver.matched()
                and capture.get_matched_subscriptions()
                and capture_at.get_matched_subscriptions()
                and tf.get_matched_subscriptions()
            ),
            STARTUP_S,
            "the recorder's subscriptions",
            proc,
            log,
        )
        for heading, trigger in ((0.0, "tf"), (90.0, "tf"), (200.0, "given")):
            view = render_view(panorama, small_camera, math.radians(heading))
            stamp = driver.publish(view, small_camera)
            sec, nanosec = divmod(stamp, 1_000_000_000)
            yaw = math.radians(heading)
            transform = m.TransformStamped(
                m.Header(m.Time(sec, nanosec), "odom"),
                "base_link",
                m.Transform(m.Vector3(), m.Quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))),
            )
            tf.write(m.TFMessage([transform]))
            for _ in range(2):  # best effort: make sure the newest frame the recorder holds is this view
                time.sleep(0.1)
                driver.publish(view, small_camera)
            time.sleep(0.2)
            deadline = time.monotonic() + 15
            while f"at {heading:.1f} deg" not in log.read_text():
                refused = log.read_text().count("not captured")
                if trigger == "tf":
                    capture.write(m.Empty())
                else:
                    capture_at.write(m.Float64(math.radians(heading)))
                wait_for(  # captured, or refused because the frame or its tf had not arrived yet: then again
                    lambda h=heading, r=refused: (
                        f"at {h:.1f} deg" in log.read_text() or log.read_text().count("not captured") > r
                    ),
                    10,
                    f"the capture at {heading}",
                    proc,
                    log,
                )
                assert time.monotonic() < deadline, log.read_text()
        driver.publish(render_view(panorama, small_camera, math.radians(300.0)), small_camera)
        time.sleep(0.3)
        proc.stdin.write(b"300\n")  # a heading typed on the keyboard
        proc.stdin.flush()
        wait_for(lambda: "at 300.0 deg" in log.read_text(), 10, "the keyboard capture", proc, log)
        proc.stdin.write(b"q\n")  # the key that saves and quits
        proc.stdin.flush()
        assert proc.wait(30) == 0, log.read_text()
    finally:
        dds.close()
        stop_node(proc)
    fmap = load_map(out)
    assert sorted(round(math.degrees(i.heading), 3) for i in fmap.images) == [0.0, 90.0, 200.0, 300.0]
    assert fmap.cameras[0].source == "camera_info"


def test_the_cyclone_configuration_puts_the_fast_dds_compatibility_before_the_users() -> None:
    from viscompass.ros.dds import FASTDDS_COMPATIBILITY, cyclone_config

    assert "<IgnoreTypeInformation>1.15</IgnoreTypeInformation>" in FASTDDS_COMPATIBILITY  # eProsima's vendor id
    assert cyclone_config({}) == FASTDDS_COMPATIBILITY
    assert cyclone_config({"CYCLONEDDS_URI": " file:///etc/dds.xml "}) == f"{FASTDDS_COMPATIBILITY},file:///etc/dds.xml"


def test_a_configuration_cyclone_refuses_is_a_user_error_and_an_existing_domain_is_used(loopback_network) -> None:
    from cyclonedds.domain import DomainParticipant

    from viscompass.errors import ViscompassError
    from viscompass.ros.dds import participant

    bad = {"CYCLONEDDS_URI": "<CycloneDDS><Domain Id='any'><Bogus>1</Bogus></Domain></CycloneDDS>"}
    with pytest.raises(ViscompassError, match="Cyclone DDS refused its configuration for domain 229.*Bogus"):
        participant(229, bad)
    first = DomainParticipant(230)  # the application made the domain before: its configuration stays
    assert participant(230, bad).guid != first.guid


def test_a_closed_transport_calls_back_no_more(loopback_network) -> None:
    """After ``close`` no sample reaches Python: a callback during interpreter shutdown can crash it."""
    from viscompass.ros.dds import DEFAULT_QOS

    dds = DdsTransport(231, print)
    got: list[float] = []
    dds.subs.add("/vcclose/flag", m.Float32, DEFAULT_QOS, lambda msg, _received: got.append(msg.data))
    writer = dds.writer("/vcclose/flag", m.Float32)
    deadline = time.monotonic() + 10.0
    while not got and time.monotonic() < deadline:
        writer.write(m.Float32(1.0))
        time.sleep(0.05)
    assert got, "the sample never arrived before close"
    dds.close()
    time.sleep(0.2)  # let any sample in flight land
    before = len(got)
    for _ in range(5):
        writer.write(m.Float32(2.0))
        time.sleep(0.05)
    assert len(got) == before


def test_a_latched_sample_written_before_the_reader_reaches_its_callback(loopback_network) -> None:
    """A transient-local sample (``/tf_static``) that is there before the reader is made is
    delivered once, also when Cyclone calls the listener while the reader is being made."""
    from viscompass.ros.dds import STATIC_QOS

    writer_side = DdsTransport(232, print)
    writer = writer_side.writer("/vclatched/flag", m.Float32, STATIC_QOS)
    writer.write(m.Float32(7.0))
    got: list[float] = []
    reader_side = DdsTransport(232, print)
    try:
        reader_side.subs.add("/vclatched/flag", m.Float32, STATIC_QOS, lambda msg, _received: got.append(msg.data))
        deadline = time.monotonic() + 10.0
        while not got and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)  # a second delivery would land now
        assert got == [7.0]
        assert reader_side.errors == 0
    finally:
        reader_side.close()
        writer_side.close()


@pytest.mark.skipif(importlib.util.find_spec("rclpy") is None, reason="rclpy is not importable here (no ROS 2 installation)")
def test_ros_2_lists_the_dds_node_and_its_endpoints(dds_env, panorama, small_camera) -> None:  # pragma: no cover - needs ROS 2
    """``ros_discovery_info``: rclpy's graph API (rmw_fastrtps_cpp) lists the DDS node by its name."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    root, domain, prefix = dds_env
    prefix += "graph"
    params = _write_params(root / "graph.yaml", prefix)
    text = (root / "graph.yaml").read_text()
    (root / "graph.yaml").write_text(text.replace("visual_compass:", "vc_graph_test:", 1))  # the node's name
    map_path = root / "graph.vcmap"
    save_map(make_map(panorama, small_camera, [0.0, 90.0, 180.0, 270.0]), map_path)
    log = root / "graph.log"
    args = ["ros-node", "--map", str(map_path), "--params-file", str(root / "graph.yaml"), "--node-name", "vc_graph_test"]
    proc = _start([*args, "--domain-id", str(domain + 1)], log)
    rclpy.init(domain_id=domain + 1, signal_handler_options=SignalHandlerOptions.NO)
    try:
        ros = rclpy.create_node("vc_graph_probe")
        deadline = time.monotonic() + STARTUP_S
        nodes: list = []
        pubs: list = []
        while time.monotonic() < deadline:
            assert proc.poll() is None, log.read_text()
            rclpy.spin_once(ros, timeout_sec=0.2)
            nodes = ros.get_node_names_and_namespaces()
            pubs = ros.get_publishers_info_by_topic(params.pose_topic)
            if ("vc_graph_test", "/") in nodes and pubs:
                break
        assert ("vc_graph_test", "/") in nodes, nodes
        # the endpoints are there (Fast DDS does not yet tie them to the node: see docs/ros2.md)
        assert [p.topic_type for p in pubs] == ["geometry_msgs/msg/PoseWithCovarianceStamped"]
        ros.destroy_node()
    finally:
        rclpy.shutdown()
        code = stop_node(proc)
    assert code == 0, log.read_text()
