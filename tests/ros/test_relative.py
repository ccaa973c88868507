"""``--relative``: the real relative tracker behind the heading-source adapter, ``bag run`` and the node."""

from __future__ import annotations

import csv
import math

import cv2
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from tests.support.bags import Frame, write_bag
from tests.support.cli import run
from tests.support.images import nadir_view
from viscompass.data import DEFAULT_AERIAL, data_path
from viscompass.ros import bag_writer, heading_sources
from viscompass.ros.rosmsg import yaw_from_quaternion

YAWS = [3.0 * k for k in range(12)]


@pytest.fixture(scope="module")
def photo():
    return cv2.imread(str(data_path(DEFAULT_AERIAL)))


@pytest.fixture(scope="module")
def uav_bag(tmp_path_factory, photo):
    frames = [Frame(k / 30, nadir_view(photo, yaw, dx=3.0 * k), math.radians(yaw)) for k, yaw in enumerate(YAWS)]
    frames.insert(6, Frame(5.5 / 30, np.zeros_like(frames[0].image), 0.0))  # a black frame: no increment
    return write_bag(tmp_path_factory.mktemp("rel") / "rel", frames, None, fmt="mcap", tf=False, odom=False)


def test_adapter_reads_the_real_tracker(photo) -> None:
    source = heading_sources.relative_source("pl")
    readings = [source.read(nadir_view(photo, yaw), k / 30) for k, yaw in enumerate(YAWS[:4])]
    assert all(r.relative and r.p_opponent_half is None for r in readings)
    assert [math.degrees(r.yaw) for r in readings] == pytest.approx(YAWS[:4], abs=0.05)
    assert readings[0].method == "keyframe" and readings[1].confidence > 0.5 and 0 < readings[1].yaw_std < 0.01
    black = source.read(np.zeros((480, 640, 3), np.uint8), 0.2)
    assert black.confidence == 0.0 and black.yaw == readings[-1].yaw  # no increment, no jump


def test_bag_run_relative_publishes_the_tracked_yaw(capsys, uav_bag, tmp_path) -> None:
    out = tmp_path / "rel_out.mcap"
    code, _, err = run(capsys, "bag", "run", str(uav_bag), "--image-topic", "/camera/image_raw", "--relative", "-o", str(out))
    assert code == 0, err
    with AnyReader([out]) as reader:
        assert bag_writer.FIELD_SIDE_TOPIC not in reader.topics  # no field side for a relative yaw
        conns = [c for c in reader.connections if c.topic == bag_writer.POSE_TOPIC]
        poses = [reader.deserialize(raw, c.msgtype) for c, _t, raw in reader.messages(connections=conns)]
    assert [p.header.frame_id for p in poses] == ["odom"] * 13
    yaws = [
        math.degrees(
            yaw_from_quaternion(
                p.pose.pose.orientation.x, p.pose.pose.orientation.y, p.pose.pose.orientation.z, p.pose.pose.orientation.w
            )
        )
        for p in poses
    ]
    del yaws[6]  # the black frame repeats the previous yaw
    assert yaws == pytest.approx(YAWS, abs=0.1)
    table = tmp_path / "rel.csv"
    code, _, err = run(
        capsys,
        "bag",
        "run",
        str(uav_bag),
        "--image-topic",
        "/camera/image_raw",
        "--relative",
        "--relative-method",
        "affine",
        "-o",
        str(table),
    )
    assert code == 0, err
    rows = list(csv.DictReader(table.open()))
    assert list(rows[0]) == ["frame", "t", "yaw_deg", "confidence", "yaw_std_deg"]
    assert float(rows[6]["confidence"]) == 0.0 and rows[6]["yaw_deg"] == rows[5]["yaw_deg"]
    assert float(rows[-1]["yaw_deg"]) == pytest.approx(YAWS[-1], abs=0.2)


def test_node_with_the_relative_source(photo) -> None:
    from tests.support.messages import image_message_of
    from viscompass.ros.node import CompassNode
    from viscompass.ros.params import NodeParams

    def message(image, k):
        return image_message_of(image, (100 + k, 0))

    node = CompassNode(heading_sources.relative_source(), NodeParams(relative=True, second_half=True))
    outputs = []
    for k in range(3):
        node.offer(message(nadir_view(photo, 5.0 * k), k))
        outputs.append(node.process(node.take(0.0)))
    assert [o.pose.frame_id for o in outputs] == ["odom"] * 3 and all(o.p_opponent_half is None for o in outputs)
    assert math.degrees(outputs[2].reading.yaw) == pytest.approx(10.0, abs=0.05)  # not flipped: no field frame
