"""The relative compass's plumbing (``--relative``) with a test double of the planned
``viscompass.relative.RelativeTracker`` API: the adapter, bag run output, the missing module."""

from __future__ import annotations

import csv
import math
import sys
import types
from types import SimpleNamespace

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from tests.bag_helpers import rendered_frames, write_bag
from tests.test_cli_bad_input import assert_user_error, run
from viscompass import heading_sources
from viscompass.camera import CameraModel
from viscompass.io import bag_writer
from viscompass.io.rosmsg import yaw_from_quaternion


class FakeTracker:
    """Turns 100 degrees per frame (so the yaw unwraps past 360), records what it was given."""

    def __init__(self, settings=None) -> None:
        self.settings = settings
        self.inputs: list[tuple[tuple[int, ...], np.dtype, float]] = []

    def update(self, gray, t):
        self.inputs.append((gray.shape, gray.dtype, t))
        k = len(self.inputs) - 1
        return SimpleNamespace(yaw=math.radians(100.0 * k), confidence=0.8, yaw_std=math.radians(0.5 + k), keyframe=k % 2 == 0)


@pytest.fixture
def fake_relative_module(monkeypatch):
    module = types.ModuleType("viscompass.relative")
    module.RelativeTracker = FakeTracker
    module.TrackerSettings = lambda method="pl": SimpleNamespace(method=method)
    monkeypatch.setitem(sys.modules, "viscompass.relative", module)
    return module


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory, panorama):
    camera = CameraModel.from_fov(160, 120, 70.0)
    frames = rendered_frames(panorama, camera, [0, 10, 20, 30, 40])
    return write_bag(tmp_path_factory.mktemp("rel") / "rel", frames, None, fmt="mcap", tf=False, odom=False)


def test_relative_source_imports_the_planned_api_lazily(fake_relative_module) -> None:
    source = heading_sources.relative_source()
    assert isinstance(source.tracker, FakeTracker) and source.tracker.settings.method == "pl"
    image = np.random.default_rng(0).integers(0, 256, (40, 50, 3), dtype=np.uint8)
    first, second = source.read(image, 1.0), source.read(image, 1.5)
    assert source.tracker.inputs == [((40, 50), np.uint8, 1.0), ((40, 50), np.uint8, 1.5)]
    assert first.relative and first.yaw == 0.0 and second.yaw == pytest.approx(math.radians(100))
    assert second.p_opponent_half is None and second.yaw_std == pytest.approx(math.radians(1.5))


def test_relative_without_the_module_is_a_clear_user_error(capsys, monkeypatch, small_bag, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "viscompass.relative", None)  # import fails as when it does not exist
    code, _, err = run(
        capsys, "bag", "run", str(small_bag), "--image-topic", "/camera/image_raw", "--relative", "-o", str(tmp_path / "o.csv")
    )
    assert_user_error(code, err, "the relative compass is not available in this version")
    code, _, err = run(capsys, "ros-node", "--relative")
    assert_user_error(code, err, "the relative compass is not available in this version")


def test_bag_run_relative_publishes_a_relative_pose(capsys, fake_relative_module, small_bag, tmp_path) -> None:
    out = tmp_path / "rel_out.mcap"
    code, _, err = run(capsys, "bag", "run", str(small_bag), "--image-topic", "/camera/image_raw", "--relative", "-o", str(out))
    assert code == 0, err
    with AnyReader([out]) as reader:
        assert bag_writer.FIELD_SIDE_TOPIC not in reader.topics  # no field side for a relative yaw
        conns = [c for c in reader.connections if c.topic == bag_writer.POSE_TOPIC]
        poses = [reader.deserialize(raw, c.msgtype) for c, _t, raw in reader.messages(connections=conns)]
    assert [p.header.frame_id for p in poses] == ["odom"] * 5
    for k, p in enumerate(poses):
        q = p.pose.pose.orientation
        assert math.remainder(yaw_from_quaternion(q.x, q.y, q.z, q.w) - math.radians(100.0 * k), 2 * math.pi) == pytest.approx(
            0, abs=1e-9
        )
        assert p.pose.covariance[35] == pytest.approx(math.radians(0.5 + k) ** 2)
    table = tmp_path / "rel.csv"
    code, _, err = run(capsys, "bag", "run", str(small_bag), "--image-topic", "/camera/image_raw", "--relative", "-o", str(table))
    assert code == 0, err
    rows = list(csv.DictReader(table.open()))
    assert list(rows[0]) == ["frame", "t", "yaw_deg", "confidence", "yaw_std_deg"]
    assert [float(r["yaw_deg"]) for r in rows] == [0.0, 100.0, 200.0, 300.0, 400.0]  # unwrapped


def test_node_with_the_relative_source(fake_relative_module) -> None:
    from tests.ros.test_node import image_msg
    from viscompass.ros.node import CompassNode
    from viscompass.ros.params import NodeParams

    source = heading_sources.relative_source()
    node = CompassNode(source, NodeParams(relative=True, second_half=True))
    outputs = []
    for k in range(3):
        node.offer(image_msg(10 * k + 10, stamp=(100 + k, 500_000_000)))
        outputs.append(node.process(node.take(0.0)))
    assert [t for _s, _d, t in source.tracker.inputs] == [100.5, 101.5, 102.5]  # the header stamps
    assert [o.pose.frame_id for o in outputs] == ["odom"] * 3 and all(o.p_opponent_half is None for o in outputs)
    assert outputs[2].reading.yaw == pytest.approx(math.radians(200))  # not flipped: no field frame
