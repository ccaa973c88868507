"""Interoperability with real ROS 2: ``ros-node`` (both transports) against an rclpy talker and
listener on ``rmw_fastrtps_cpp`` (the Kilted wheels of the ``kilted`` extra, Fast DDS 3.2).

Each run is two subprocesses on the loopback network (``loopback_network``: a fresh network
namespace where allowed, loopback-only configurations for both vendors always): the node, and
the rclpy peer (:mod:`viscompass.ros.rclpy_camera`), which publishes rendered frames raw or
compressed, under the sensor-data QoS then the reliable one, sets the second-half flag for the
last third, and records what the node publishes and the ROS graph. Every answer is checked
against the compass run here on the same frames (what ``predict`` computes). Both processes
have hard timeouts and are stopped (SIGTERM, as a launch system does) and reaped.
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
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.support.maps import make_map
from viscompass.absolute import AbsoluteCompass, load_map, save_map
from viscompass.ros.rclpy_camera import PeerSpec, fastdds_loopback_profile
from viscompass.synthetic.panorama import render_view

HAVE_RCLPY = importlib.util.find_spec("rclpy") is not None
needs_rclpy = pytest.mark.skipif(
    not HAVE_RCLPY,
    reason="rclpy is not importable: the ROS 2 Kilted wheels are not installed here "
    "(pip install -e '.[kilted]'; wheels exist for Linux, CPython 3.10-3.12)",
)
HEADINGS = [7.0 + 29.0 * i for i in range(12)]  # 12 frames: 4 sensor-data, 4 reliable, 4 in the second half
NODE_TIMEOUT_S = 120.0


def test_fastdds_profile_binds_and_sends_on_loopback_only(tmp_path) -> None:
    root = ET.parse(fastdds_loopback_profile(tmp_path / "f.xml", buffer_bytes=1 << 20)).getroot()
    ns = {"f": "http://www.eprosima.com"}
    (transport,) = root.findall(".//f:transport_descriptor", ns)
    assert transport.findtext("f:type", namespaces=ns) == "UDPv4"
    assert [a.text for a in transport.findall("f:interfaceWhiteList/f:address", ns)] == ["127.0.0.1"]
    assert transport.findtext("f:receiveBufferSize", namespaces=ns) == str(1 << 20)
    rtps = root.find(".//f:participant[@is_default_profile='true']/f:rtps", ns)
    assert rtps is not None and rtps.findtext("f:useBuiltinTransports", namespaces=ns) == "false"
    addresses = {a.text for a in rtps.iter("{http://www.eprosima.com}address")}
    assert addresses == {"127.0.0.1"}  # initial peers, metatraffic and user unicast locators
    assert rtps.find(".//f:metatrafficMulticastLocatorList", ns) is None


@pytest.fixture(scope="module")
def interop(loopback_network, tmp_path_factory, panorama, small_camera):
    """The map (file), the frames (PNG and JPEG files) and the compass's answers on them."""
    root = tmp_path_factory.mktemp("interop")
    map_path = root / "field.vcmap"
    save_map(make_map(panorama, small_camera, [22.5 * i for i in range(16)]), map_path)
    compass = AbsoluteCompass(load_map(map_path))
    frames: dict[bool, list[str]] = {False: [], True: []}
    expected: dict[bool, list] = {False: [], True: []}
    for i, heading in enumerate(HEADINGS):
        view = render_view(panorama, small_camera, math.radians(heading))
        for compressed, ext, flags in ((False, ".png", []), (True, ".jpg", [cv2.IMWRITE_JPEG_QUALITY, 90])):
            path = root / f"frame{i:02d}{ext}"
            ok, data = cv2.imencode(ext, view, flags)
            assert ok
            path.write_bytes(data.tobytes())
            frames[compressed].append(str(path))
            image = cv2.imdecode(np.frombuffer(path.read_bytes(), np.uint8), cv2.IMREAD_COLOR)  # as the node decodes it
            expected[compressed].append(compass.predict(image).estimate)
    return root, map_path, frames, expected


def _params_file(path: Path, prefix: str) -> dict[str, str]:
    topics = {
        "image_topic": f"{prefix}/image_raw",
        "camera_info_topic": f"{prefix}/camera_info",
        "pose_topic": f"{prefix}/pose",
        "confidence_topic": f"{prefix}/confidence",
        "field_side_topic": f"{prefix}/field_side",
        "second_half_topic": f"{prefix}/second_half",
    }
    path.write_text("visual_compass:\n  ros__parameters:\n" + "".join(f"    {k}: {v}\n" for k, v in topics.items()))
    return topics


def _reap(proc: subprocess.Popen, sig: int, timeout: float) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
            return -9
    return proc.returncode


def _run(interop, loopback_network, transport: str, compressed: bool) -> tuple[dict, dict, PeerSpec]:
    root, map_path, frames, _ = interop
    tag = f"{transport}{'_jpeg' if compressed else '_raw'}"
    work = root / tag
    work.mkdir()
    domain = 100 + (os.getpid() + hash(tag)) % 100
    prefix = f"/vc{os.getpid()}/{tag}"
    topics = _params_file(work / "params.yaml", prefix)
    camera = load_map(map_path).cameras[0]
    spec = PeerSpec(
        frames=frames[compressed],
        out=str(work / "peer.json"),
        qos=["sensor_data"] * 4 + ["reliable"] * 8,
        compressed=compressed,
        camera_info={"width": camera.width, "height": camera.height, "k": [float(v) for v in camera.matrix]},
        second_half_from=8,
        startup_s=60.0,
        total_s=90.0,
        **topics,
    )
    env = loopback_network.environ(domain)
    node_args = ["ros-node", "--map", str(map_path), "--params-file", str(work / "params.yaml"), "--transport", transport]
    node_args += ["--stats", str(work / "stats.json")]
    if compressed:
        node_args += ["--ros-args", "-p", "compressed:=true"] if transport == "rclpy" else []
        if transport == "dds":
            with (work / "params.yaml").open("a") as handle:
                handle.write("    compressed: true\n")
    node_log, peer_log = (work / "node.log").open("w"), (work / "peer.log").open("w")
    node = subprocess.Popen([sys.executable, "-m", "viscompass.cli", *node_args], env=env, stdout=node_log, stderr=subprocess.STDOUT)
    peer = subprocess.Popen(
        [sys.executable, "-m", "viscompass.ros.rclpy_camera", str(spec.save(work / "spec.json"))],
        env=env,
        stdout=peer_log,
        stderr=subprocess.STDOUT,
    )
    try:
        peer_code = peer.wait(NODE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        peer_code = _reap(peer, signal.SIGKILL, 5)
    finally:
        node_code = _reap(node, signal.SIGTERM, 20)
        _reap(peer, signal.SIGKILL, 5)
        node_log.close()
        peer_log.close()
    logs = f"node:\n{(work / 'node.log').read_text()}\npeer:\n{(work / 'peer.log').read_text()}"
    assert peer_code == 0, f"the peer failed ({peer_code}); {logs}"
    assert node_code == 0, f"the node did not stop cleanly on SIGTERM ({node_code}); {logs}"
    return json.loads(Path(spec.out).read_text()), json.loads((work / "stats.json").read_text()), spec


@needs_rclpy
@pytest.mark.parametrize("transport", ["dds", "rclpy"])
@pytest.mark.parametrize("compressed", [False, True], ids=["raw", "compressed"])
def test_node_against_rclpy_over_fastdds(interop, loopback_network, transport, compressed) -> None:
    result, stats, spec = _run(interop, loopback_network, transport, compressed)
    expected = interop[3][compressed]
    index = {s["stamp_ns"]: s["index"] for s in result["sent"]}
    qos_of = {s["stamp_ns"]: s["qos"] for s in result["sent"]}
    poses = {index[p["stamp_ns"]]: p for p in result["poses"] if p["stamp_ns"] in index}
    assert len(poses) == len(result["poses"]), "a pose with a stamp that was not sent"
    answered = [i for i, e in enumerate(expected) if e.heading is not None]
    assert len(answered) >= 10, "the compass answers most frames here"
    assert len([i for i in answered if i in poses]) >= 0.99 * len(answered), (sorted(poses), answered)
    assert {qos_of[p["stamp_ns"]] for p in result["poses"]} == {"sensor_data", "reliable"}
    for i in answered:
        pose, estimate = poses[i], expected[i]
        flip = math.pi if i >= spec.second_half_from else 0.0
        assert abs(math.remainder(pose["yaw"] - estimate.heading - flip, 2 * math.pi)) <= 1e-6, (i, pose["yaw"], estimate)
        assert pose["frame_id"] == "map"
        assert pose["covariance"][35] == pytest.approx(estimate.heading_std**2, rel=1e-6)
        assert pose["covariance"][0] == 1e6 and pose["position"] == [0.0, 0.0, 0.0]
        qx, qy, qz, qw = pose["quaternion"]
        assert qx == qy == 0.0 and qz * qz + qw * qw == pytest.approx(1.0)
    assert len(result["confidences"]) >= len(expected) and all(0.0 <= c <= 1.0 for _, c in result["confidences"])
    assert len(result["field_sides"]) >= len(answered) and all(0.0 <= s <= 1.0 for _, s in result["field_sides"])
    assert stats["published"] >= len(answered) and stats["bad"] == 0
    _check_graph(result["graph"], spec, transport)


def _check_graph(graph: dict, spec: PeerSpec, transport: str) -> None:
    """ROS 2's view of the node: topic names and types, QoS of its endpoints, node names."""
    image_topic, image_type = (
        (spec.image_topic + "/compressed", "sensor_msgs/msg/CompressedImage")
        if spec.compressed
        else (spec.image_topic, "sensor_msgs/msg/Image")
    )
    topics = graph["topics"]
    assert topics[spec.pose_topic] == ["geometry_msgs/msg/PoseWithCovarianceStamped"]
    assert topics[spec.confidence_topic] == topics[spec.field_side_topic] == ["std_msgs/msg/Float32"]
    assert topics[image_topic] == [image_type] and topics[spec.camera_info_topic] == ["sensor_msgs/msg/CameraInfo"]
    assert topics[spec.second_half_topic] == ["std_msgs/msg/Bool"]
    peers = {"vc_test_camera", "vc_test_listener"}
    (pose_pub,) = [e for e in graph["publishers"][spec.pose_topic] if e["node"] not in peers]
    assert pose_pub["type"] == "geometry_msgs/msg/PoseWithCovarianceStamped" and pose_pub["reliability"] == "reliable"
    assert pose_pub["durability"] == "volatile"
    for topic in (image_topic, spec.camera_info_topic):
        (sub,) = [e for e in graph["subscriptions"][topic] if e["node"] not in peers]
        assert sub["reliability"] == "best_effort", (topic, sub)  # sensor data: matches both publisher kinds
    (flag_sub,) = [e for e in graph["subscriptions"][spec.second_half_topic] if e["node"] not in peers]
    assert flag_sub["reliability"] == "reliable"
    if transport == "rclpy":
        assert "/visual_compass" in graph["nodes"] and pose_pub["node"] == "visual_compass"
    else:  # plain DDS publishes no ROS graph information: the endpoints are there, the node is not listed
        assert "/visual_compass" not in graph["nodes"] and pose_pub["node"] == "_CREATED_BY_BARE_DDS_APP_"


@needs_rclpy
def test_rclpy_transport_takes_the_domain_id_over_the_environment(interop, loopback_network) -> None:
    """``--domain-id`` wins over ``ROS_DOMAIN_ID``: a node started with another id in its
    environment is seen on the given domain only."""
    root, map_path, _, _ = interop
    work = root / "domain"
    work.mkdir()
    domain = 200 + os.getpid() % 30
    topics = _params_file(work / "params.yaml", f"/vc{os.getpid()}/domain")
    env = loopback_network.environ(domain + 1)  # the node's environment says another domain
    node = subprocess.Popen(
        [sys.executable, "-m", "viscompass.cli", "ros-node", "--map", str(map_path), "--params-file", str(work / "params.yaml")]
        + ["--transport", "rclpy", "--domain-id", str(domain), "--ros-args", "-r", "__node:=vc_domain_test"],
        env=env,
        stdout=(work / "node.log").open("w"),
        stderr=subprocess.STDOUT,
    )
    probe = (
        "import sys, time, rclpy\n"
        "rclpy.init(domain_id=int(sys.argv[1]))\n"
        "n = rclpy.create_node('vc_probe')\n"
        "deadline = time.monotonic() + float(sys.argv[3])\n"
        "while time.monotonic() < deadline and n.count_publishers(sys.argv[2]) == 0:\n"
        "    rclpy.spin_once(n, timeout_sec=0.1)\n"
        "print(n.count_publishers(sys.argv[2]), sorted(n.get_node_names()))\n"
    )
    try:
        seen = subprocess.run(
            [sys.executable, "-c", probe, str(domain), topics["pose_topic"], "60"], env=env, capture_output=True, text=True, timeout=90
        )
        other = subprocess.run(
            [sys.executable, "-c", probe, str(domain + 1), topics["pose_topic"], "2"], env=env, capture_output=True, text=True, timeout=30
        )
    finally:
        time.sleep(0.2)
        code = _reap(node, signal.SIGINT, 20)
    log = (work / "node.log").read_text()
    assert seen.stdout.startswith("1 ") and "vc_domain_test" in seen.stdout, (seen.stdout, seen.stderr, log)
    assert other.stdout.startswith("0 "), (other.stdout, log)
    assert code == 0, f"SIGINT: exit {code}\n{log}"  # rclpy's own handlers are off: a clean stop with its stats
    assert "received 0" in log
