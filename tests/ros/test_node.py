"""The node's logic without transport: newest frame only, stale frames, rate limit, flip,
bad frames, recording, fusion, position priors, the relative source."""

from __future__ import annotations

import math
import struct
import threading
import time
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from tests.support.images import nadir_view
from tests.support.messages import image_message_of, prior_msg
from viscompass.data import DEFAULT_AERIAL, data_path
from viscompass.errors import ViscompassError
from viscompass.ros import CompassNode, HeadingReading, NodeParams, Recorder, heading_sources
from viscompass.ros.pose import flipped
from viscompass.ros.rosmsg import image_fields, yaw_from_quaternion


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class FakeSource:
    """Answers the frame's mean grey level as the heading (so each frame is recognisable)."""

    relative = False

    def __init__(self) -> None:
        self.calls = 0
        self.priors: list = []

    def read(self, image, t, camera=None, position_prior=None, attitude=None) -> HeadingReading:
        self.calls += 1
        self.priors.append(position_prior)
        return HeadingReading(math.radians(float(image.mean())), 0.9, math.radians(2.0), False, 50, 0.8)


def image_msg(level: int, stamp: tuple[int, int] = (5, 0), **changes) -> SimpleNamespace:
    image = np.full((32, 32), level, np.uint8)
    image[0, 0] = level + 1  # not blank
    return image_message_of(image, stamp, **changes)


def make(**params) -> tuple[CompassNode, Clock, FakeSource, list[str]]:
    clock, source, warnings = Clock(), FakeSource(), []
    return CompassNode(source, NodeParams(**params), clock=clock, warn=warnings.append), clock, source, warnings


def test_newest_frame_only_and_the_replaced_are_counted() -> None:
    node, clock, _, _ = make()
    for level in (10, 20, 30):
        node.offer(image_msg(level))
    frame = node.take(0.0)
    out = node.process(frame)
    assert math.degrees(out.reading.angle) == pytest.approx(30 + 1 / 1024)
    assert node.stats.received == 3 and node.stats.dropped == 2
    assert node.take(0.0) is None


def test_stale_frames_are_dropped() -> None:
    node, clock, _, _ = make(max_age=0.2, max_rate=1.0)
    node.offer(image_msg(10))
    assert node.take(0.0) is not None  # processed at t=100; next allowed at 101
    clock.t += 0.1
    node.offer(image_msg(20))  # waits for the rate limit ...
    clock.t += 0.9  # ... and is 0.9 s old when its turn comes
    assert node.take(0.0) is None
    assert node.stats.stale == 1
    node.offer(image_msg(30))
    assert node.take(0.0).msg.data == image_msg(30).data


def test_rate_limit_holds_over_a_stream() -> None:
    node, clock, _, _ = make(max_rate=5.0)
    taken = 0
    for _ in range(300):  # 10 s of a 30 Hz camera
        node.offer(image_msg(10))
        if node.take(0.0) is not None:
            taken += 1
        clock.t += 1 / 30
    assert 49 <= taken <= 51
    assert node.stats.dropped + taken + (node._slot is not None) == 300  # the last one still waits


def test_rate_limit_wait_returns_the_frame_when_allowed() -> None:
    node, _, _, _ = make(max_rate=20.0)  # real clock
    node.clock = __import__("time").monotonic
    node.offer(image_msg(10))
    assert node.take(0.0) is not None
    node.offer(image_msg(20))
    assert node.take(0.0) is None  # too early
    assert node.take(0.5) is not None  # comes after 1/20 s


def test_second_half_flips_heading_side_and_position() -> None:
    node, _, _, _ = make()
    node.offer(image_msg(30))
    first = node.process(node.take(0.0))
    node.set_second_half(True)
    node.offer(image_msg(30))
    second = node.process(node.take(0.0))
    assert math.degrees(second.reading.angle) == pytest.approx(math.degrees(first.reading.angle) + 180.0)
    assert second.p_opponent_half == pytest.approx(1 - first.p_opponent_half)
    assert yaw_from_quaternion(*second.pose.quaternion) == pytest.approx(math.remainder(second.reading.angle, 2 * math.pi))
    reading = HeadingReading(0.5, 0.9, 0.1, False, position=(1.0, -2.0), p_opponent_half=0.7)
    assert flipped(reading).position == (-1.0, 2.0)
    rel = HeadingReading(0.5, 0.9, 0.1, True)
    assert flipped(rel) is rel  # a relative yaw has no field frame


def test_bad_frames_are_counted_and_skipped_once_warned() -> None:
    node, _, source, warnings = make()
    bad = [
        image_msg(10, encoding="yuv999"),
        image_msg(10, data=b"\x00" * 10),
        image_msg(10, data=b"\x00" * 11),
        SimpleNamespace(header=None, format="jpeg", data=b"junk"),  # a compressed one with a bad header
        SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=1, nanosec=0))),  # fields missing
    ]
    for msg in bad:
        node.offer(msg)
        assert node.process(node.take(0.0)) is None
    assert node.stats.bad == 5 and source.calls == 0
    assert len(warnings) == 4  # the two short-data messages are one kind of problem
    node.offer(image_msg(40))
    assert node.process(node.take(0.0)) is not None


def test_min_confidence_withholds_the_pose_but_not_the_confidence() -> None:
    node, _, _, _ = make(min_confidence=0.95)
    node.offer(image_msg(10))
    out = node.process(node.take(0.0))
    assert out.pose is None and out.confidence == 0.9


def test_spin_publishes_until_stopped() -> None:
    node, _, _, _ = make()
    node.clock = __import__("time").monotonic
    stop, got = threading.Event(), []
    worker = threading.Thread(target=node.spin, args=(got.append, stop, 3))
    worker.start()
    for level in (10, 20, 30):
        node.offer(image_msg(level))
        while node._slot is not None:
            pass
    worker.join(5)
    assert not worker.is_alive() and len(got) == 3 and node.stats.summary()["published"] == 3
    assert node.stats.summary()["latency_ms_median"] >= 0


def test_recorder_captures_with_tf_or_given_heading(panorama, small_camera) -> None:
    from viscompass.synthetic.panorama import render_view

    rec = Recorder(NodeParams(), small_camera)
    assert not rec.capture()  # no image yet
    view = render_view(panorama, small_camera, 0.0)
    f = image_fields(view)
    msg = SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=10, nanosec=0)),
        height=f.height,
        width=f.width,
        encoding="bgr8",
        is_bigendian=0,
        step=f.step,
        data=f.data.tobytes(),
    )
    rec.offer(msg)
    assert not rec.capture()  # no tf yet
    rec.tf.add("odom", "base_link", 9.9, (0.0, 0.0, math.sin(0.25), math.cos(0.25)))
    rec.tf.add("odom", "base_link", 10.1, (0.0, 0.0, math.sin(0.35), math.cos(0.35)))
    assert rec.capture()
    assert rec.captured[-1][1] == pytest.approx(0.6, abs=1e-3)
    assert rec.capture(math.radians(-90))
    assert rec.captured[-1][1] == pytest.approx(math.radians(270))
    fmap = rec.build()
    assert len(fmap.images) == 2 and fmap.images[1].heading == pytest.approx(math.radians(270))


def imu_msg(t: float, rate: float) -> SimpleNamespace:
    sec = int(t)
    stamp = SimpleNamespace(sec=sec, nanosec=int(round((t - sec) * 1e9)))
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), angular_velocity=SimpleNamespace(x=0.0, y=0.0, z=rate))


def test_fusion_in_the_node_follows_the_imu_rejects_a_mirrored_fix_and_forgets_after_a_fall() -> None:
    node, _, _, warnings = make(imu_topic="imu/data")
    assert node.fusion is not None
    fused = []
    for k in range(20):
        for j in range(10):  # IMU at 10 Hz up to this frame: 1 deg/s, as the headings turn
            node.imu(imu_msg(1 + k + j / 10, math.radians(1.0)))
        level = 10 + k + (180 if k == 12 else 0)  # frame 12 sees the other goal
        node.offer(image_msg(level, stamp=(1 + k, 0)))
        out = node.process(node.take(0.0))
        fused.append(out.fused)
        assert out.fused_pose is not None and out.fused_pose.covariance[35] == pytest.approx(out.fused.yaw_variance)
    errors = [abs(math.degrees(b.heading) - (10 + k)) for k, b in enumerate(fused)]
    assert errors[12] < 3.0 and max(errors[5:]) < 3.0 and fused[-1].flip_probability < 0.01
    node.fall()
    after = []
    for k in range(20, 23):
        node.offer(image_msg(100, stamp=(1 + k, 0)))
        after.append(node.process(node.take(0.0)).fused)
    assert after[0].flip_probability > 0.05 and after[-1].flip_probability < 0.05  # one fix is not enough to be sure
    assert abs(math.degrees(after[-1].heading) - 100) < 3.0 and not warnings


def test_no_fusion_for_the_relative_compass_or_by_default() -> None:
    assert make()[0].fusion is None
    assert make(relative=True, fuse=True)[0].fusion is None


def test_second_half_turns_the_fused_belief_with_the_fixes() -> None:
    node, _, _, _ = make(imu_topic="imu/data")
    for k in range(10):
        node.imu(imu_msg(1 + k, 0.0))
        node.offer(image_msg(20, stamp=(1 + k, 0)))
        out = node.process(node.take(0.0))
    assert abs(math.degrees(out.fused.heading) - 20) < 2
    node.set_second_half(True)
    node.imu(imu_msg(11, 0.0))
    node.offer(image_msg(20, stamp=(11, 0)))
    out = node.process(node.take(0.0))
    assert abs(math.degrees(out.fused.heading) - 200) < 2 and out.fused.flip_probability < 0.05


def test_unstamped_imu_messages_are_refused() -> None:
    node, _, _, warnings = make(imu_topic="imu/data")
    node.imu(imu_msg(0.0, 0.1))
    assert node.stats.bad == 1 and "without a header stamp" in warnings[0] and not node._imu


def imu_cdr(t: float, rate: float) -> bytes:
    """A serialised sensor_msgs/Imu (XCDR1, little-endian), as an rclpy raw subscription hands it over."""
    sec = int(t)
    head = struct.pack("<iII", sec, int(round((t - sec) * 1e9)), 4) + b"imu\0"
    return b"\x00\x01\x00\x00" + head + struct.pack("<15d", *[0.0] * 15) + struct.pack("<d", rate) + bytes(8 * 21)


def test_serialised_imu_messages_are_fused_as_the_messages_are() -> None:
    fused = []
    for feed in ("msg", "cdr"):
        node, _, _, warnings = make(imu_topic="imu/data")
        for k in range(5):
            for j in range(10):
                t, rate = 1 + k + j / 10, math.radians(2.0)
                node.imu(imu_msg(t, rate)) if feed == "msg" else node.imu_cdr(imu_cdr(t, rate))
            node.offer(image_msg(10 + 2 * k, stamp=(1 + k, 0)))
            out = node.process(node.take(0.0))
        fused.append(out.fused)
        assert not warnings
    assert fused[0] == fused[1]
    node.imu_cdr(b"\x00\x03\x00\x00" + bytes(200))  # an encapsulation that is not CDR
    node.imu_cdr(imu_cdr(3.0, 0.1)[:40])  # cut short
    node.imu_cdr(imu_cdr(0.0, 0.1))  # unstamped
    assert node.stats.bad == 3 and len(warnings) == 2 and "malformed IMU message" in warnings[0]


def test_imu_messages_the_transport_queued_are_taken_before_each_fix() -> None:
    node, _, _, warnings = make(imu_topic="imu/data")
    queue: list[object] = []
    node.imu_queued = lambda: [queue.pop(0) for _ in range(len(queue))]
    for k in range(6):
        queue.extend(imu_msg(1 + k + j / 10, math.radians(1.0)) for j in range(10))
        node.offer(image_msg(10 + k, stamp=(1 + k, 0)))
        out = node.process(node.take(0.0))
        assert not queue and all(t > 1 + k for t, _ in node._imu)  # taken; the samples after the frame wait
    assert abs(math.degrees(out.fused.heading) - 15) < 2.0

    def broken() -> list[object]:
        raise ValueError("bad sample")

    node.imu_queued = broken
    node.offer(image_msg(16, stamp=(7, 0)))
    assert node.process(node.take(0.0)).fused is not None  # the frame is still fused, the failure counted
    assert node.stats.bad == 1 and "bad sample" in warnings[0]


def _prior_seen(node: CompassNode, source: FakeSource, stamp: tuple[int, int]):
    node.offer(image_msg(40, stamp))
    node.process(node.take(0.0))
    return source.priors[-1]


def test_position_prior_reaches_the_compass_near_its_stamp_and_turns_with_the_second_half() -> None:
    node, _, source, _ = make(position_prior_topic="/localization/pose")
    assert _prior_seen(node, source, (5, 0)) is None  # none received yet
    node.position_prior(prior_msg(2.0, 1.0, 0.04, stamp=(5, 0)))
    assert _prior_seen(node, source, (5, 300_000_000)) == pytest.approx((2.0, 1.0, 0.2))
    assert _prior_seen(node, source, (7, 0)) is None  # 2 s from the prior: older than max_prior_age
    node.set_second_half(True)  # the estimate is in the output frame, the map is not
    assert _prior_seen(node, source, (4, 500_000_000)) == pytest.approx((-2.0, -1.0, 0.2))
    assert node.stats.prior_used == 2


def test_position_priors_without_stamp_or_covariance_are_refused_once_warned() -> None:
    node, _, source, warnings = make(position_prior_topic="/localization/pose")
    node.position_prior(prior_msg(2.0, 1.0, 0.0))  # zero covariance: unknown, not exact
    node.position_prior(prior_msg(2.0, 1.0, 0.0))
    node.position_prior(prior_msg(2.0, 1.0, 0.04, stamp=(0, 0)))
    node.position_prior(SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=5, nanosec=0))))
    assert _prior_seen(node, source, (5, 0)) is None
    assert len(warnings) == 3 and node.stats.bad == 4
    assert any("positive x/y variances" in w for w in warnings) and any("header stamp" in w for w in warnings)


def test_max_prior_age_must_be_positive() -> None:
    with pytest.raises(ViscompassError, match="max_prior_age"):
        NodeParams(max_prior_age=0.0).validate()


def test_a_failing_publish_is_counted_and_the_worker_goes_on() -> None:
    node, _, _, warnings = make()
    stop = threading.Event()
    calls = {"n": 0}

    def publish(output) -> None:
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("DDS write timed out")

    for level in (10, 20):
        node.offer(image_msg(level))
        node.spin(publish, stop, max_frames=node.stats.processed + 1)
        stop.clear()
    assert calls["n"] == 2 and node.stats.published == 1 and node.stats.publish_failed == 1
    assert any("publishing failed" in w for w in warnings)


@pytest.fixture(scope="module")
def photo():
    return cv2.imread(str(data_path(DEFAULT_AERIAL)))


def test_node_with_the_relative_source(photo) -> None:
    from tests.support.messages import image_message_of
    from viscompass.ros import CompassNode, NodeParams

    def message(image, k):
        return image_message_of(image, (100 + k, 0))

    node = CompassNode(heading_sources.relative_source(), NodeParams(relative=True, second_half=True))
    outputs = []
    for k in range(3):
        node.offer(message(nadir_view(photo, 5.0 * k), k))
        outputs.append(node.process(node.take(0.0)))
    assert [o.pose.frame_id for o in outputs] == ["odom"] * 3 and all(o.p_opponent_half is None for o in outputs)
    assert math.degrees(outputs[2].reading.angle) == pytest.approx(10.0, abs=0.05)  # not flipped: no field frame


def test_recorder_captures_are_capped(panorama, small_camera) -> None:
    from viscompass.synthetic.panorama import render_view

    warnings: list[str] = []
    rec = Recorder(NodeParams(), small_camera, warn=warnings.append, max_captures=2)
    rec.offer(image_message_of(render_view(panorama, small_camera, 0.0), (10, 0)))
    assert rec.capture(0.1) and rec.capture(0.2)
    assert warnings == ["2 frames captured, the maximum: further captures are refused; press q to save"]
    assert not rec.capture(0.3) and len(rec.captured) == 2
    assert "maximum of 2 frames" in warnings[-1]


class MountSource(FakeSource):
    """Records the camera mount each frame was estimated with."""

    def __init__(self) -> None:
        super().__init__()
        self.mounts: list = []
        self.attitudes: list = []

    def read(self, image, t, camera=None, position_prior=None, attitude=None) -> HeadingReading:
        self.mounts.append(None if camera is None else camera.mount)
        self.attitudes.append(attitude)
        return super().read(image, t, camera, position_prior)


def _head_tf(tf, times: list[float], pans_deg: list[float], tilt_deg: float) -> None:
    for t, pan in zip(times, pans_deg):
        tf.add("base_footprint", "head_pan", t, (0.0, 0.0, math.sin(math.radians(pan) / 2), math.cos(math.radians(pan) / 2)))
        tf.add("head_pan", "head_tilt", t, (0.0, math.sin(math.radians(tilt_deg) / 2), 0.0, math.cos(math.radians(tilt_deg) / 2)))
    tf.add("head_tilt", "camera_optical_frame", 0.0, (-0.5, 0.5, -0.5, 0.5), static=True)


def test_a_moving_head_gives_each_frame_its_mount_and_frames_without_tf_are_skipped() -> None:
    from viscompass.camera import CameraModel

    source, warnings = MountSource(), []
    node = CompassNode(source, NodeParams(mount_from_tf=True, base_frame="base_footprint"), clock=Clock(), warn=warnings.append)
    node.camera = CameraModel.from_fov(32, 32, 60.0)  # as from camera_info
    assert node.tf is not None
    _head_tf(node.tf, [4.9, 5.0, 5.1], [-50.0, -40.0, -30.0], 20.0)
    out = node.process(node_frame(node, image_msg(10, (5, 50_000_000))))  # halfway between the samples at 5.0 and 5.1
    assert out is not None
    mount = source.mounts[-1]
    assert (math.degrees(mount.yaw), math.degrees(mount.pitch)) == pytest.approx((-35.0, 20.0), abs=1e-9)
    # the tf's pitch and roll are the frame's known attitude (the gravity-aware pose), not an assumed mount
    assert source.attitudes[-1] == pytest.approx((mount.pitch, mount.roll))
    assert node.process(node_frame(node, image_msg(10, (5, 500_000_000)))) is None  # 0.4 s after the newest transform
    assert node.process(node_frame(node, image_msg(10, (5, 0), frame_id="other_camera"))) is None  # not in the tree
    assert node.process(node_frame(node, image_msg(10, (0, 0)))) is None  # unstamped
    assert (node.stats.no_tf, node.stats.processed, source.calls) == (3, 1, 1)
    assert any("no tf base_footprint <- camera_optical_frame within tf_max_gap 0.1 s" in w for w in warnings)
    assert any("no chain" in w for w in warnings)
    assert node.stats.summary()["no_tf"] == 3


def test_mount_from_tf_needs_the_absolute_compass() -> None:
    with pytest.raises(ViscompassError, match="mount_from_tf needs the absolute compass"):
        NodeParams(mount_from_tf=True, relative=True).validate()
    with pytest.raises(ViscompassError, match="tf_max_gap"):
        NodeParams(tf_max_gap=0.0).validate()


def node_frame(node: CompassNode, msg) -> object:
    node.offer(msg)
    frame = node.take(0.0)
    assert frame is not None
    return frame


def test_a_recording_on_a_moving_head_keeps_each_captures_attitude(tmp_path, panorama, small_camera) -> None:
    from viscompass.camera import CameraMount
    from viscompass.io.dataset import load_dataset, map_views
    from viscompass.synthetic.panorama import render_view

    params = NodeParams(mount_from_tf=True, base_frame="base_footprint", heading_frame="odom")
    rec = Recorder(params, small_camera, captures_dir=tmp_path / "caps")
    _head_tf(rec.tf, [9.9, 10.1], [30.0, 30.0], 10.0)
    rec.tf.add("odom", "base_footprint", 9.9, (0.0, 0.0, math.sin(0.25), math.cos(0.25)))  # base heading 0.5 rad
    rec.tf.add("odom", "base_footprint", 10.1, (0.0, 0.0, math.sin(0.25), math.cos(0.25)))
    view = render_view(panorama, small_camera.with_mount(CameraMount(math.radians(30), math.radians(10))), 0.5)
    rec.offer(image_message_of(view, (10, 0)))
    assert rec.capture()
    assert rec.captured[-1][1] == pytest.approx(0.5 + math.radians(30))  # the camera's heading
    assert rec.attitudes[-1] == pytest.approx((math.radians(10), 0.0))
    rec.offer(image_message_of(view, (12, 0)))  # the head's transforms end at 10.1 s
    assert not rec.capture(0.0)
    fmap = rec.build()
    assert fmap.images[0].attitude is not None and math.degrees(fmap.images[0].attitude[0]) == pytest.approx(10.0)
    views = map_views(load_dataset(tmp_path / "caps"))  # what map build reads again
    assert views[0].attitude == pytest.approx((math.radians(10), 0.0))
    assert views[0].heading == pytest.approx(0.5 + math.radians(30), abs=1e-8)


class ShapeSource(FakeSource):
    """Remembers the size of every image it is given."""

    def __init__(self) -> None:
        super().__init__()
        self.shapes: list[tuple[int, ...]] = []

    def read(self, image, t, camera=None, position_prior=None, attitude=None) -> HeadingReading:
        self.shapes.append(image.shape)
        return super().read(image, t, camera, position_prior)


def test_image_scale_gives_the_compass_the_scaled_image() -> None:
    source = ShapeSource()
    node = CompassNode(source, NodeParams(image_scale=0.5))
    node.offer(image_msg(40))
    out = node.process(node.take(0.0))
    assert source.shapes == [(16, 16)] and out is not None
    assert math.degrees(out.reading.angle) == pytest.approx(40, abs=0.1)  # area averaging keeps the level
    plain = ShapeSource()
    node = CompassNode(plain, NodeParams())
    node.offer(image_msg(40))
    node.process(node.take(0.0))
    assert plain.shapes == [(32, 32)]


@pytest.mark.parametrize("scale", [0.0, -0.5, 1.5, math.nan])
def test_image_scale_must_be_in_the_unit_interval(scale) -> None:
    with pytest.raises(ViscompassError, match="image_scale must be in"):
        NodeParams(image_scale=scale).validate()


def test_image_scale_needs_the_absolute_compass() -> None:
    with pytest.raises(ViscompassError, match="image_scale needs the absolute compass"):
        NodeParams(image_scale=0.5, relative=True).validate()
    assert NodeParams(image_scale=1.0, relative=True).validate().image_scale == 1.0


class SlowSource(FakeSource):
    """Takes ``delay`` seconds a frame, as the compass does, while newer frames arrive."""

    def __init__(self, delay: float) -> None:
        super().__init__()
        self.delay = delay
        self.levels: list[int] = []

    def read(self, image, t, camera=None, position_prior=None, attitude=None) -> HeadingReading:
        self.levels.append(int(image[1, 1]))
        time.sleep(self.delay)
        return super().read(image, t, camera, position_prior)


def test_the_worker_takes_the_newest_frame_waiting_never_an_older_one() -> None:
    source = SlowSource(0.02)
    node = CompassNode(source, NodeParams())
    stop, offered, published = threading.Event(), [], []
    worker = threading.Thread(target=node.spin, args=(published.append, stop))
    worker.start()
    try:
        for level in range(10, 70):  # a camera twice as fast as the compass
            node.offer(image_msg(level))
            offered.append(level)
            time.sleep(0.01)
        deadline = time.monotonic() + 5.0
        while (node.stats.processed + node.stats.dropped < len(offered)) and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        stop.set()
        node.wake()
        worker.join(5)
    levels = source.levels
    assert levels == sorted(set(levels)) and levels[-1] == offered[-1]  # in order, and the last one is answered
    assert node.stats.processed + node.stats.dropped == len(offered) and node.stats.dropped > 0
    assert len(published) == node.stats.published == len(levels)


def test_stats_give_the_workers_cpu_per_stage_and_each_threads_cpu() -> None:
    node, _, _, _ = make(imu_topic="imu/data")
    node.clock = time.monotonic
    for k in range(5):
        node.imu(imu_msg(1 + k, 0.0))
    stop, got = threading.Event(), []
    worker = threading.Thread(target=node.spin, args=(got.append, stop, 3), name="compass-worker")
    worker.start()
    for k in range(3):
        node.offer(image_msg(20, stamp=(1 + k, 0)))
        while node._slot is not None:
            pass
    worker.join(5)
    summary = node.stats.summary()
    assert summary["published"] == 3 and summary["fusion_cpu_ms_median"] > 0
    assert summary["compass_cpu_ms_median"] >= 0 and summary["publish_cpu_ms_median"] >= 0
    assert 0 < summary["worker_cpu_s"] <= summary["process_cpu_s"]
    assert "MainThread" in summary["thread_cpu_s"]  # Python threads under their own names
    assert node.stats.cpu.values().shape == (3, 3)


def test_configure_makes_the_filter_and_tf_buffer_the_new_parameters_ask_for() -> None:
    """A transport's own overrides (rclpy's ``--ros-args -p``) take effect as if given at the start."""
    node = CompassNode(FakeSource(), NodeParams())
    assert node.fusion is None and node.tf is None
    node.configure(NodeParams(imu_topic="/imu", mount_from_tf=True, tf_max_gap=0.2, second_half=True))
    assert node.fusion is not None and node.tf is not None and node.tf.max_gap == 0.2 and node.second_half
    fusion, tf = node.fusion, node.tf
    node.configure(NodeParams(imu_topic="/imu", mount_from_tf=True, tf_max_gap=0.2, second_half=True))
    assert node.fusion is fusion and node.tf is tf  # kept when nothing changed
    node.configure(NodeParams(imu_topic="/imu", mount_from_tf=True, tf_max_gap=0.05))
    assert node.tf is not tf and node.tf is not None and node.tf.max_gap == 0.05 and not node.second_half
    node.configure(NodeParams())
    assert node.fusion is None and node.tf is None and node.params == NodeParams()
