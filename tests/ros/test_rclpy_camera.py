"""Interoperability with real ROS 2: ``ros-node`` (both transports) against an rclpy talker and
listener on ``rmw_fastrtps_cpp`` (the Kilted wheels of the ``kilted`` extra, Fast DDS 3.2).

Each run is two subprocesses on the loopback network (``loopback_network``: a fresh network
namespace where allowed, loopback-only configurations for both vendors always): the node, and
the rclpy peer (:mod:`viscompass.ros.rclpy_camera`), which publishes rendered frames raw or
compressed, under the sensor-data QoS then the reliable one, sets the second-half flag for the
last third, and records what the node publishes and the ROS graph. Every answer is checked
against the compass run here on the same frames (what ``predict`` computes). The four runs
(dds/rclpy x raw/compressed) go side by side, on their own domains and topics; every process
has a hard timeout, the nodes are stopped by a signal (SIGTERM as a launch system sends, SIGINT
as Ctrl-C does) and must exit 0 with their stats, and all are reaped.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.support.maps import make_map
from viscompass.absolute import AbsoluteCompass, load_map, save_map
from viscompass.ros.rclpy_camera import PeerSpec, fastdds_loopback_profile
from viscompass.synthetic.panorama import render_view

HAVE_RCLPY = importlib.util.find_spec("rclpy") is not None
RCLPY_MISSING = (
    "rclpy is not importable: the ROS 2 Kilted wheels are not installed here "
    "(pip install -e '.[kilted]'; wheels exist for Linux, CPython 3.10-3.12)"
)
needs_rclpy = pytest.mark.skipif(not HAVE_RCLPY, reason=RCLPY_MISSING)
RCLPY_NODE = "vc_compass_rclpy"  # the rclpy node's name, given by --ros-args -r __node:=
STARTUP_S = 60.0
HEADINGS = [7.0 + 29.0 * i for i in range(12)]  # 12 frames: 4 sensor-data, 4 reliable, 4 in the second half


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


def _can_unshare() -> bool:
    return (
        sys.platform == "linux" and os.geteuid() == 0 and shutil.which("unshare") is not None and shutil.which("ip") is not None
    )


@needs_rclpy
@pytest.mark.skipif(not _can_unshare(), reason="needs root, unshare and ip (a network namespace with a veth pair)")
def test_the_loopback_configurations_send_nothing_to_another_interface() -> None:
    """In a namespace with a second interface (the default route, multicast-capable), Cyclone
    DDS and Fast DDS exchange images with the loopback configurations and send no packet on that
    interface; with their default configurations they do (the control: the check can fail)."""
    command = ["unshare", "-n", sys.executable, "-m", "tests.support.leakcheck"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parents[2]), os.environ.get("PYTHONPATH", "")])}
    procs = {
        mode: subprocess.Popen([*command, mode], env=env, stdout=subprocess.PIPE, text=True) for mode in ("confined", "default")
    }
    out = {}
    for mode, proc in procs.items():
        try:
            stdout, _ = proc.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, _ = proc.communicate()
        assert proc.returncode == 0, (mode, stdout)
        out[mode] = json.loads(stdout.strip().splitlines()[-1])
    assert out["confined"]["images_received"] > 0 and out["confined"]["veth_tx_packets"] == 0, out
    assert out["default"]["veth_tx_packets"] > 0, out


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


@dataclass
class Run:
    """One node and its rclpy peer, started together."""

    transport: str
    compressed: bool
    spec: PeerSpec
    work: Path
    node: subprocess.Popen
    peer: subprocess.Popen
    stop_signal: int

    def finish(self, deadline: float) -> tuple[dict, dict]:
        """Wait for the peer (until ``deadline``, monotonic), stop the node; the results."""
        try:
            peer_code = self.peer.wait(max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            peer_code = _reap(self.peer, signal.SIGKILL, 5)
        finally:
            node_code = _reap(self.node, self.stop_signal, 20)
            _reap(self.peer, signal.SIGKILL, 5)
        logs = f"node:\n{(self.work / 'node.log').read_text()}\npeer:\n{(self.work / 'peer.log').read_text()}"
        assert peer_code == 0, f"the peer failed ({peer_code}); {logs}"
        assert node_code == 0, f"the node did not stop cleanly on {signal.Signals(self.stop_signal).name} ({node_code}); {logs}"
        return json.loads(Path(self.spec.out).read_text()), json.loads((self.work / "stats.json").read_text())


def _start(
    interop, loopback_network, transport: str, compressed: bool, domain: int, imu: bool = False, rate_hz: float = 0.0
) -> Run:
    """Start the node and the peer. The rclpy node also gets ``--domain-id`` against another
    ``ROS_DOMAIN_ID`` in its environment (the peer is on the given one), ``--ros-args`` (the
    compressed parameter, a node name) and SIGINT, the DDS node SIGTERM. With ``imu`` the peer
    publishes a 200 Hz IMU and the node fuses it (the topics in the parameters file for the DDS
    node, as ``--ros-args -p`` for the rclpy one)."""
    root, map_path, frames, _ = interop
    tag = f"{transport}{'_jpeg' if compressed else '_raw'}" + ("_imu" if imu else "") + ("_stream" if rate_hz else "")
    work = root / tag
    work.mkdir()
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
        startup_s=STARTUP_S,
        total_s=STARTUP_S + 30.0,
        imu_topic=f"{prefix}/imu" if imu else "",
        fused_pose_topic=f"{prefix}/fused_pose",
        rate_hz=rate_hz,
        **topics,
    )
    if imu and transport == "dds":
        with (work / "params.yaml").open("a") as handle:
            handle.write(f"    imu_topic: {prefix}/imu\n    fused_pose_topic: {prefix}/fused_pose\n")
    node_env = loopback_network.environ(domain)
    args = ["ros-node", "--map", str(map_path), "--params-file", str(work / "params.yaml"), "--transport", transport]
    args += ["--stats", str(work / "stats.json")]
    if transport == "rclpy":
        node_env["ROS_DOMAIN_ID"] = str(domain + 1)
        args += ["--domain-id", str(domain), "--ros-args", "-r", f"__node:={RCLPY_NODE}"]
        args += ["-p", "compressed:=true"] if compressed else []
        args += ["-p", f"imu_topic:={prefix}/imu", "-p", f"fused_pose_topic:={prefix}/fused_pose"] if imu else []
    elif compressed:
        with (work / "params.yaml").open("a") as handle:
            handle.write("    compressed: true\n")
    with (work / "node.log").open("w") as node_log, (work / "peer.log").open("w") as peer_log:
        node = subprocess.Popen(
            [sys.executable, "-m", "viscompass.cli", *args], env=node_env, stdout=node_log, stderr=subprocess.STDOUT
        )
        peer = subprocess.Popen(
            [sys.executable, "-m", "viscompass.ros.rclpy_camera", str(spec.save(work / "spec.json"))],
            env=loopback_network.environ(domain),
            stdout=peer_log,
            stderr=subprocess.STDOUT,
        )
    return Run(transport, compressed, spec, work, node, peer, signal.SIGINT if transport == "rclpy" else signal.SIGTERM)


@pytest.fixture(scope="module")
def runs(interop, loopback_network):
    """The four runs (dds/rclpy x raw/compressed), side by side on separate domains and topics."""
    if not HAVE_RCLPY:
        pytest.skip(RCLPY_MISSING)
    base = 100 + os.getpid() % 50
    started = [
        _start(interop, loopback_network, t, c, base + 2 * i)
        for i, (t, c) in enumerate((t, c) for t in ("dds", "rclpy") for c in (False, True))
    ]
    deadline = time.monotonic() + STARTUP_S + 40.0
    results, failures = {}, []
    for run in started:
        try:
            results[run.transport, run.compressed] = (*run.finish(deadline), run.spec)
        except AssertionError as exc:
            failures.append(str(exc))
    assert not failures, "\n".join(failures)
    return results


@needs_rclpy
@pytest.mark.parametrize("transport", ["dds", "rclpy"])
@pytest.mark.parametrize("compressed", [False, True], ids=["raw", "compressed"])
def test_node_against_rclpy_over_fastdds(interop, runs, transport, compressed) -> None:
    result, stats, spec = runs[transport, compressed]
    expected = interop[3][compressed]
    index = {s["stamp_ns"]: s["index"] for s in result["sent"]}  # a frame resent after resend_s has two stamps
    qos_of = {s["stamp_ns"]: s["qos"] for s in result["sent"]}
    assert all(p["stamp_ns"] in index for p in result["poses"]), "a pose with a stamp that was not sent"
    answered = [i for i, e in enumerate(expected) if e.heading is not None]
    assert len(answered) >= 10, "the compass answers most frames here"
    with_pose = {index[p["stamp_ns"]] for p in result["poses"]}
    assert len(with_pose & set(answered)) >= 0.99 * len(answered), (sorted(with_pose), answered)
    assert {qos_of[p["stamp_ns"]] for p in result["poses"]} == {"sensor_data", "reliable"}
    for pose in result["poses"]:
        i = index[pose["stamp_ns"]]
        estimate = expected[i]
        assert estimate.heading is not None, f"a pose for frame {i}, which predict does not answer"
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
        # --domain-id won over ROS_DOMAIN_ID (the peer is on the given domain), --ros-args renamed the node
        assert f"/{RCLPY_NODE}" in graph["nodes"] and pose_pub["node"] == RCLPY_NODE
    else:  # the DDS node announces itself on ros_discovery_info: listed, its endpoints not yet tied to it
        assert "/visual_compass" in graph["nodes"] and pose_pub["node"] == "_CREATED_BY_BARE_DDS_APP_"


@needs_rclpy
@pytest.mark.parametrize("transport", ["dds", "rclpy"])
def test_the_peers_imu_is_fused_by_the_node(interop, loopback_network, transport) -> None:
    """The rclpy peer's 200 Hz ``sensor_msgs/Imu`` (Fast DDS) reaches the node, which fuses it:
    a fused pose for (nearly) every answered frame, and no IMU sample late."""
    run = _start(interop, loopback_network, transport, False, 190 + 2 * (transport == "rclpy") + os.getpid() % 8 * 4, imu=True)
    result, stats = run.finish(time.monotonic() + STARTUP_S + 40.0)
    expected = interop[3][False]
    index = {s["stamp_ns"]: s["index"] for s in result["sent"]}
    fused = [stamp for stamp, _received in result["fused"] if stamp in index]
    assert len(fused) >= 0.9 * sum(e.heading is not None for e in expected), (len(fused), stats)
    assert stats["imu_late"] == 0 and stats["fusion_cpu_ms_median"] > 0
    headings = {p["stamp_ns"]: p["yaw"] for p in result["poses"]}
    assert len(headings) >= 10 and set(headings) <= set(index)


@needs_rclpy
def test_a_streamed_run_counts_from_a_node_that_answers(interop, loopback_network) -> None:
    """At a camera's rate, the peer first resends one frame until the DDS node answers it: seeing
    the node's reader is not the node matching ours (Fast DDS matches about a second before
    Cyclone), and a stream started at once lost its first second (30 frames at 30 Hz). Every
    streamed frame then reaches the node (which may still drop some for processing time), and no
    warm-up answer is counted."""
    run = _start(interop, loopback_network, "dds", False, 60 + os.getpid() % 8 * 2, rate_hz=30.0)
    result, stats = run.finish(time.monotonic() + STARTUP_S + 40.0)
    sent = {s["stamp_ns"] for s in result["sent"]}
    assert result["warm_up_frames"] >= 1
    # every streamed frame arrived, and at least the answered warm-up frame (earlier ones may be lost)
    assert len(sent) + 1 <= stats["received"] <= len(sent) + result["warm_up_frames"], (result["warm_up_frames"], stats)
    assert len(sent) >= 12
    assert {p["stamp_ns"] for p in result["poses"]} <= sent  # the warm-up's answers were forgotten
    assert len(result["poses"]) >= 0.5 * len(sent)
