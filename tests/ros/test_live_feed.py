"""The node's live page and debug image (``viscompass.ros.live_feed``): the feed on its own (never
blocking the caller, the debug image's rate bound), then ``ros-node --web 0 --debug-image`` over
DDS on loopback in a subprocess, fetched by a bounded HTTP client, rendered in headless Chromium,
and its debug image topic received by a DDS subscriber."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import threading
import time
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from tests.support.browser import screenshot
from tests.support.http import BoundedClient
from tests.support.maps import make_map
from tests.support.messages import image_message_of
from tests.support.node_process import stop_node, wait_for
from viscompass.absolute import AbsoluteCompass, save_map
from viscompass.geometry import angle_diff
from viscompass.io.live_web import draw_view
from viscompass.ros import CompassNode, HeadingReading, MapHeadingSource, NodeOutput, NodeParams
from viscompass.ros.live_feed import DebugImage, LiveFeed, view_frame
from viscompass.ros.node import Frame
from viscompass.synthetic.panorama import render_view

STARTUP_S = 60.0
DEBUG_RATE = 4.0


# ------------------------------------------------------------------ the feed on its own
def _output(k: int, image: np.ndarray) -> NodeOutput:
    header = SimpleNamespace(stamp=SimpleNamespace(sec=k, nanosec=0), frame_id="cam")
    frame = Frame(SimpleNamespace(header=header), float(k), k * 1_000_000_000)
    reading = HeadingReading(0.1 * k, 0.8, 0.05, False, p_opponent_half=0.7)
    return NodeOutput(None, 0.8, 0.7, float(k), reading, frame=frame, image=image)


def test_a_node_output_as_the_page_and_the_debug_image_show_it(panorama, small_camera) -> None:
    compass = AbsoluteCompass(make_map(panorama, small_camera, [22.5 * i for i in range(16)]))
    node = CompassNode(MapHeadingSource(compass), NodeParams())
    image = render_view(panorama, small_camera, math.radians(70.0))
    outputs = []
    for flip in (False, True):
        node.set_second_half(flip)
        node.offer(image_message_of(image, (7, 500_000_000), frame_id="cam_optical"))
        outputs.append(node.process(node.take(0.0)))
    for out in outputs:
        view = view_frame(out, 3)
        assert view.heading_deg == pytest.approx(math.degrees(out.pose.yaw) % 360.0, abs=1e-9)
        assert view.stamp_ns == 7_500_000_000 and view.t == 7.5 and 0 < view.std_deg < 3
        canvas = draw_view(view)
        assert canvas.shape == image.shape and not np.array_equal(canvas, image)  # features, dial and text drawn
    plain, flipped = (o.reading for o in outputs)
    # the second half turns the votes with the heading: the same matches agree with the answer
    assert flipped.angle == pytest.approx((plain.angle + math.pi) % (2 * math.pi))
    agree = [np.abs(angle_diff(r.votes, r.angle)) < math.radians(5) for r in (plain, flipped)]
    assert agree[0].sum() > 10 and np.array_equal(agree[0], agree[1])


def test_the_feed_never_blocks_its_caller_and_bounds_the_debug_rate(panorama, small_camera) -> None:
    image = render_view(panorama, small_camera, 0.0)
    published: list[tuple[float, DebugImage]] = []

    def slow_publish(debug: DebugImage) -> None:  # a slow subscriber
        published.append((time.monotonic(), debug))
        time.sleep(0.05)

    feed = LiveFeed(None, slow_publish, rate_hz=5.0).start()
    try:
        worst = 0.0
        start = time.monotonic()
        for k in range(1, 61):  # 2 s of a 30 Hz camera
            t0 = time.thread_time()
            feed.offer(_output(k, image))
            worst = max(worst, time.thread_time() - t0)
            time.sleep(1 / 30)
        elapsed = time.monotonic() - start
        deadline = time.monotonic() + 5
        while not (published and published[-1][1].stamp_ns == 60_000_000_000) and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        feed.close()
    assert worst < 0.005, f"offer took {worst * 1e3:.2f} ms of CPU"
    assert 3 <= len(published) <= 5.0 * elapsed + 2, len(published)
    gaps = np.diff([t for t, _ in published])
    assert gaps.min() >= 0.2 + 0.05, gaps  # a period from the end of one (the subscriber's 0.05 s) to the next
    assert published[-1][1].stamp_ns == 60_000_000_000, "the newest frame is published once its slot comes"
    assert feed.skipped > 0 and feed.debug_published == len(published) and feed.failed == 0
    first = published[0][1]
    assert first.frame_id == "cam" and (first.height, first.width) == image.shape[:2]
    assert cv2.imdecode(np.frombuffer(first.jpeg, np.uint8), cv2.IMREAD_COLOR).shape == image.shape


def test_a_failing_publisher_is_warned_once_and_counted(panorama, small_camera) -> None:
    warnings: list[str] = []

    def broken(_debug: DebugImage) -> None:
        raise OSError("the writer is gone")

    feed = LiveFeed(None, broken, rate_hz=50.0, warn=warnings.append).start()
    try:
        for k in range(1, 4):
            feed.offer(_output(k, render_view(panorama, small_camera, 0.0)))
            time.sleep(0.1)
    finally:
        feed.close()
    assert feed.failed == 3 and len(warnings) == 1 and "the writer is gone" in warnings[0]


def test_the_feeds_counts_are_in_the_nodes_stats(panorama, small_camera) -> None:
    """``start_live_feed`` hooks the feed to the node: what it skipped, dropped and published is
    in ``NodeStats.summary`` (``ros-node --stats``)."""
    from viscompass.ros.live_feed import start_live_feed

    node = CompassNode(FakeHeadingSource(), NodeParams())
    assert "debug_image_published" not in node.stats.summary()  # no feed: no feed counts
    published: list[DebugImage] = []
    params = NodeParams(debug_image=True, debug_image_rate=5.0)
    feed = start_live_feed(node, params, published.append, lambda _m: None, lambda _m: None)
    assert feed is not None
    image = render_view(panorama, small_camera, 0.0)
    try:
        for k in range(1, 31):  # 1 s of a 30 Hz camera through the node's hook
            for hook in node.after_publish:
                hook(_output(k, image))
            time.sleep(1 / 30)
        time.sleep(0.5)
    finally:
        feed.close()
    summary = node.stats.summary()
    assert {k: summary[k] for k in feed.counts()} == feed.counts()
    assert summary["feed_offered"] == 30 and summary["debug_image_published"] == len(published) >= 2
    assert summary["debug_image_skipped"] > 0 and summary["debug_image_skipped"] + len(published) <= 30
    assert summary["feed_dropped"] == summary["debug_image_failed"] == 0


class FakeHeadingSource:
    """A heading source the feed's test never calls (outputs are made by hand)."""

    relative = False


# ------------------------------------------------------------------ the node over DDS
class DebugListener:
    """Collects the node's debug images (stamp, frame_id, format, JPEG, receive time)."""

    def __init__(self, dds, topic: str) -> None:
        from viscompass.ros import messages as m
        from viscompass.ros.dds import DEFAULT_QOS
        from viscompass.ros.rosmsg import stamp_to_ns

        self.images: list[tuple[int, str, str, bytes, float]] = []
        self._lock = threading.Lock()

        def on_image(msg, received: float) -> None:
            with self._lock:
                self.images.append((stamp_to_ns(msg.header.stamp), msg.header.frame_id, msg.format, bytes(msg.data), received))

        dds.subs.add(topic, m.CompressedImage, DEFAULT_QOS, on_image)

    def since(self, t: float) -> list[tuple[int, str, str, bytes, float]]:
        with self._lock:
            return [i for i in self.images if i[4] >= t]


@pytest.fixture(scope="module")
def web_node(tmp_path_factory, loopback_network, panorama, small_camera):
    """``ros-node --web 0 --debug-image`` over DDS, with its camera driver, pose listener and debug image listener."""
    from viscompass.ros.dds import DdsTransport
    from viscompass.ros.dds_camera import CameraDriver, CompassListener

    root = tmp_path_factory.mktemp("web_node")
    domain, prefix = 1 + (os.getpid() * 11 + int(time.time())) % 200, f"/vcweb{os.getpid()}"
    map_path = root / "field.vcmap"
    save_map(make_map(panorama, small_camera, [22.5 * i for i in range(16)]), map_path)
    topics = {
        name: f"{prefix}/{name.removesuffix('_topic')}"
        for name in ("image_topic", "camera_info_topic", "pose_topic", "confidence_topic", "field_side_topic")
    }
    topics |= {"second_half_topic": f"{prefix}/second_half", "debug_image_topic": f"{prefix}/debug_image"}
    values = {**topics, "debug_image_rate": DEBUG_RATE}
    lines = ["visual_compass:", "  ros__parameters:"] + [f"    {k}: {json.dumps(v)}" for k, v in values.items()]
    (root / "params.yaml").write_text("\n".join(lines) + "\n")
    params = NodeParams(**values)
    log = root / "node.log"
    args = ["ros-node", "--map", str(map_path), "--params-file", str(root / "params.yaml"), "--domain-id", str(domain)]
    args += ["--stats", str(root / "stats.json")]
    with log.open("w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "viscompass.cli", *args, "--web", "0", "--debug-image"],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=os.environ.copy(),
        )
    dds = DdsTransport(domain, print)
    driver, listener = CameraDriver(dds, params), CompassListener(dds, params)
    debug = DebugListener(dds, params.debug_image_topic)
    try:
        wait_for(lambda: "live view: http://" in log.read_text(), STARTUP_S, "the live page's address", proc, log)
        url = re.search(r"live view: (http://127\.0\.0\.1:\d+/)", log.read_text())
        assert url, log.read_text()
        wait_for(driver.matched, STARTUP_S, "the node's image subscription", proc, log)
        yield SimpleNamespace(
            proc=proc, log=log, url=url.group(1), driver=driver, listener=listener, debug=debug, stats=root / "stats.json"
        )
    finally:
        dds.close()
        code = stop_node(proc)
    assert code == 0, log.read_text()


def _pose_for(node, image, camera, timeout: float = 15.0):
    """Publish ``image`` (again every 0.3 s: best effort) until the pose stamped with it comes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        stamp = node.driver.publish(image, camera)
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            hit = [p for p in node.listener.poses if p.stamp_ns == stamp]
            if hit:
                return hit[0]
            time.sleep(0.01)
        assert node.proc.poll() is None, node.log.read_text()
    pytest.fail(f"no pose for a published frame:\n{node.log.read_text()}")


def test_the_nodes_page_and_state_follow_its_published_pose(web_node, panorama, small_camera) -> None:
    client = BoundedClient(web_node.url)
    kind, page = client.get("")
    assert kind.startswith("text/html") and b'id="dial"' in page and b'id="history"' in page
    for heading in (60.0, 250.0):
        pose = _pose_for(web_node, render_view(panorama, small_camera, math.radians(heading)), small_camera)
        for _ in range(10):  # the feed's thread shows it just after the node published it
            state = json.loads(client.get("state.json")[1])
            if state is not None and state.get("stamp_ns") == pose.stamp_ns:
                break
            time.sleep(0.1)
        else:
            pytest.fail(f"the page never showed the frame stamped {pose.stamp_ns}: {state}")
        assert state["heading_deg"] == pytest.approx(math.degrees(pose.yaw) % 360.0, abs=1e-6)
        assert abs(math.remainder(state["heading_deg"] - heading, 360.0)) < 1.5
        assert state["std_deg"] == pytest.approx(math.degrees(math.sqrt(pose.covariance[35])), rel=1e-6)
        assert 0 < state["confidence"] <= 1 and 0 <= state["p_opponent_half"] <= 1 and state["history"]
    kind, jpeg = client.get(f"frame.jpg?n={state['frame']}")
    assert kind == "image/jpeg"
    assert cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).shape == (small_camera.height, small_camera.width, 3)


def test_chromium_shows_the_nodes_dial(web_node, panorama, small_camera, tmp_path) -> None:
    _pose_for(web_node, render_view(panorama, small_camera, math.radians(60.0)), small_camera)
    time.sleep(0.3)
    shot = cv2.imread(str(screenshot(web_node.url, tmp_path / "node.png", 1200, 700, wait_ms=3000)))
    assert shot.shape[:2] == (700, 1200)
    b, g, r = (shot[..., i].astype(int) for i in range(3))
    needle = (r > 180) & (g < 80) & (b < 80)  # the dial's red needle (#d62728)
    assert needle.sum() > 200, "no needle in the screenshot"
    ys, xs = np.nonzero(needle)
    assert np.ptp(xs) > 20 and np.ptp(ys) > 10  # turned from its vertical start to the heading (about 60 degrees)


def test_the_debug_image_topic_under_a_30hz_camera(web_node, panorama, small_camera) -> None:
    view = render_view(panorama, small_camera, math.radians(120.0))
    _pose_for(web_node, view, small_camera)  # the node is answering
    start = time.monotonic()
    sent = set()
    while time.monotonic() - start < 3.0:
        sent.add(web_node.driver.publish(view, small_camera))
        time.sleep(1 / 30)
    time.sleep(0.5)
    got = [i for i in web_node.debug.since(start) if i[0] in sent]
    assert len(got) >= 3, f"{len(got)} debug images:\n{web_node.log.read_text()}"
    span = got[-1][4] - got[0][4]
    assert len(got) <= DEBUG_RATE * span + 2, (len(got), span)  # about 90 frames sent, at most 4 a second drawn
    assert min(np.diff([i[4] for i in got])) >= 0.5 / DEBUG_RATE  # delivery jitter aside, spaced by the period
    for _, frame_id, fmt, jpeg, _ in got:
        assert frame_id == "camera_optical_frame" and "jpeg" in fmt
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert image is not None and image.shape == view.shape


def test_the_nodes_stats_count_the_debug_images(web_node) -> None:
    """Last in the module: stopped, the node's ``--stats`` has the live feed's counts: every debug
    image received was published, and frames of the 30 Hz camera were skipped for the 4 Hz rate."""
    assert stop_node(web_node.proc) == 0, web_node.log.read_text()
    stats = json.loads(web_node.stats.read_text())
    received = len(web_node.debug.since(0.0))
    assert stats["debug_image_published"] >= received >= 3, (stats, received)
    assert stats["debug_image_skipped"] > 30 and stats["debug_image_failed"] == 0
    assert stats["feed_offered"] == stats["published"] and stats["feed_dropped"] >= 0
    assert "debug_image_skipped" in web_node.log.read_text()  # the exit summary too
