"""The per-frame step shared by the node and bag run: read, flip, pose, gate, fusion fix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viscompass.errors import ViscompassError
from viscompass.fusion import OnlineFusion
from viscompass.ros import HeadingReading, frame_step

IMAGE = np.zeros((8, 8), np.uint8)


class Source:
    """Answers a fixed heading (rad) and confidence; records what it was given."""

    relative = False

    def __init__(self, yaw: float | None = 0.5, confidence: float = 0.9, fail: bool = False) -> None:
        self.yaw, self.confidence, self.fail = yaw, confidence, fail
        self.calls: list[tuple[float, object, object]] = []
        self.attitudes: list[object] = []

    def read(self, image, t, camera=None, position_prior=None, attitude=None) -> HeadingReading:
        self.calls.append((t, camera, position_prior))
        self.attitudes.append(attitude)
        if self.fail:
            raise ViscompassError("blank image")
        std = math.radians(2.0) if self.yaw is not None else math.inf
        return HeadingReading(self.yaw, self.confidence, std, False, 40, 0.2)


class Fusion(OnlineFusion):
    """OnlineFusion that records its fixes."""

    def __init__(self) -> None:
        super().__init__()
        self.fixes: list[tuple[float, float | None, float]] = []

    def fix(self, t, heading, confidence, std):  # type: ignore[no-untyped-def]
        self.fixes.append((t, heading, confidence))
        return super().fix(t, heading, confidence, std)


def test_reading_and_pose_with_the_stamp_frame_prior_and_camera() -> None:
    source = Source()
    camera = object()
    step = frame_step(source, IMAGE, t=3.0, stamp_ns=7, frame_id="map", camera=camera, prior=(1.0, 2.0, 0.5))  # type: ignore[arg-type]
    assert source.calls == [(3.0, camera, (1.0, 2.0, 0.5))]
    assert step.reading is not None and step.reading.angle == pytest.approx(0.5)
    assert step.pose is not None and step.pose.stamp_ns == 7 and step.pose.frame_id == "map"
    assert step.pose.yaw == pytest.approx(0.5)
    assert step.confidence == pytest.approx(0.9) and step.p_opponent_half == pytest.approx(0.2)
    assert step.belief is None and step.fused_pose is None


def test_flip_turns_the_reading_by_half_a_turn() -> None:
    step = frame_step(Source(), IMAGE, t=0.0, stamp_ns=1, frame_id="map", flip=True)
    assert step.reading is not None and step.reading.angle == pytest.approx(0.5 + math.pi)
    assert step.pose is not None and step.pose.yaw % (2 * math.pi) == pytest.approx(0.5 + math.pi)


def test_below_min_confidence_the_pose_is_withheld_but_the_reading_kept() -> None:
    step = frame_step(Source(confidence=0.3), IMAGE, t=0.0, stamp_ns=1, frame_id="map", min_confidence=0.5)
    assert step.pose is None
    assert step.reading is not None and step.confidence == pytest.approx(0.3)


def test_no_answer_gives_no_pose() -> None:
    step = frame_step(Source(yaw=None, confidence=0.0), IMAGE, t=0.0, stamp_ns=1, frame_id="map")
    assert step.reading is not None and step.pose is None


def test_a_frame_without_image_is_fused_as_a_no_answer_fix() -> None:
    source, fusion = Source(), Fusion()
    step = frame_step(source, None, t=1.0, stamp_ns=1, frame_id="map", fusion=fusion, fusion_t=1.0)
    assert source.calls == []
    assert step.reading is None and step.pose is None and step.confidence == 0.0 and step.p_opponent_half is None
    assert fusion.fixes == [(1.0, None, 0.0)]
    assert step.belief is not None and step.belief.std > 1.0  # no answer yet: the heading is unknown


def test_fusion_calls_the_hook_before_the_fix_and_gives_the_fused_pose() -> None:
    fusion, order = Fusion(), []

    def before(f: OnlineFusion, t: float) -> None:
        assert f is fusion and len(fusion.fixes) == len(order)  # this frame's fix comes after the hook
        order.append(t)

    step = None
    for i in range(5):
        step = frame_step(
            Source(), IMAGE, t=i * 0.1, stamp_ns=100 + i, frame_id="odom", fusion=fusion, fusion_t=i * 0.1, before_fix=before
        )
    assert order == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert step is not None and step.belief is not None
    assert step.belief.heading == pytest.approx(0.5, abs=math.radians(1.0))
    assert step.fused_pose is not None and step.fused_pose.stamp_ns == 104 and step.fused_pose.frame_id == "odom"


def test_without_fusion_time_there_is_no_fix() -> None:
    fusion = Fusion()
    step = frame_step(Source(), IMAGE, t=0.0, stamp_ns=0, frame_id="map", fusion=fusion, fusion_t=None)
    assert fusion.fixes == [] and step.belief is None and step.pose is not None


def test_a_source_error_propagates_before_any_fix() -> None:
    fusion, hooked = Fusion(), []
    with pytest.raises(ViscompassError, match="blank"):
        frame_step(
            Source(fail=True),
            IMAGE,
            t=0.0,
            stamp_ns=1,
            frame_id="map",
            fusion=fusion,
            fusion_t=0.0,
            before_fix=lambda f, t: hooked.append(t),
        )
    assert fusion.fixes == [] and hooked == []


def test_a_frame_mount_gives_the_camera_that_mount_and_its_pitch_and_roll_as_known_attitude() -> None:
    from viscompass.camera import CameraModel, CameraMount

    source, camera, mount = Source(), CameraModel.from_fov(32, 24, 60.0), CameraMount(0.4, 0.3, -0.1)
    frame_step(source, IMAGE, t=0.0, stamp_ns=1, frame_id="map", camera=camera, mount=mount)
    given = source.calls[-1][1]
    assert isinstance(given, CameraModel) and given.mount == mount
    assert source.attitudes[-1] == (0.3, -0.1)  # the tf's tilt is known: no 6-DOF pose with the attitude free
    frame_step(source, IMAGE, t=0.0, stamp_ns=1, frame_id="map", camera=camera)
    assert source.attitudes[-1] is None  # a static mount is only assumed
