"""bag run in the library: the run loop, its counts, the CSV and TUM sinks, the refusals."""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path

import pytest

from tests.support.bags import T0, Frame, headings_deg, rendered_frames, write_bag
from viscompass.absolute import AbsoluteCompass
from viscompass.camera import CameraModel, CameraMount
from viscompass.errors import BagError, ViscompassError
from viscompass.features import create_detector
from viscompass.geometry import angle_diff
from viscompass.ros import MapHeadingSource, MapOptions, bags, build_bag_map, relative_source
from viscompass.ros.bag_run import RunOptions, check_run, output_kind, run_bag
from viscompass.synthetic.imu import GyroSpec
from viscompass.synthetic.panorama import render_view

TOPIC = "/camera/image_raw"
HEADINGS = headings_deg(8, step=45.0)


@pytest.fixture(scope="module")
def camera() -> CameraModel:
    return CameraModel.from_fov(320, 240, 70.0)


@pytest.fixture(scope="module")
def frames(panorama, camera) -> list[Frame]:
    return rendered_frames(panorama, camera, HEADINGS, dt=0.5)


@pytest.fixture(scope="module")
def bag(tmp_path_factory, frames, camera) -> Path:
    """The frames with one corrupt frame (index 3) in the middle."""
    frames = [replace(f, corrupt=True) if i == 3 else f for i, f in enumerate(frames)]
    return write_bag(tmp_path_factory.mktemp("run") / "rec.mcap", frames, camera, fmt="mcap")


@pytest.fixture(scope="module")
def source(tmp_path_factory, frames, camera) -> MapHeadingSource:
    bag = write_bag(tmp_path_factory.mktemp("map") / "map.mcap", frames, camera, fmt="mcap")
    fmap = build_bag_map(bag, create_detector("orb", 1000), options=MapOptions(TOPIC, "tf", step_deg=0)).fmap
    return MapHeadingSource(AbsoluteCompass(fmap))


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_output_kind_by_suffix() -> None:
    assert [output_kind(Path(p)) for p in ("a.csv", "b.TUM", "c", "d.mcap")] == ["csv", "tum", "bag", "bag"]


def test_csv_run_counts_frames_and_reports_the_bad_one(tmp_path, bag, source) -> None:
    warnings: list[str] = []
    infos: list[str] = []
    seen: list[int] = []

    def progress(items, desc, total):
        assert desc == "bag run" and total == len(HEADINGS)
        for item in items:
            seen.append(item)
            yield item

    out = tmp_path / "run.csv"
    stats = run_bag(bag, out, source, options=RunOptions(TOPIC), progress=progress, warn=warnings.append, info=infos.append)
    assert (stats.frames, stats.bad, stats.answered, stats.skipped_messages) == (8, 1, 7, 0)
    assert len(seen) == 8 and len(warnings) == 1 and infos[0].startswith("camera from /camera/camera_info: 320x240")
    assert 0 < stats.compass_s <= stats.total_s
    rows = read_csv(out)
    assert [int(r["frame"]) for r in rows] == list(range(8))
    assert rows[3]["heading_deg"] == "" and rows[3]["confidence"] == "0.000"
    for row, truth in zip(rows, HEADINGS):
        if row["heading_deg"]:
            assert abs(math.degrees(float(angle_diff(math.radians(float(row["heading_deg"])), math.radians(truth))))) < 3.0
    assert float(rows[0]["t"]) == pytest.approx(T0, abs=1e-3)


def test_fused_csv_has_the_fused_columns_and_tum_one_line_per_answer(tmp_path, bag, source) -> None:
    stats = run_bag(bag, tmp_path / "fused.csv", source, options=RunOptions(TOPIC, fuse=True))
    rows = read_csv(tmp_path / "fused.csv")
    assert stats.frames == 8 and "flip_probability" in rows[0]
    assert all(r["fused_heading_deg"] != "" for r in rows[1:])
    stats = run_bag(bag, tmp_path / "run.tum", source, options=RunOptions(TOPIC))
    lines = (tmp_path / "run.tum").read_text().splitlines()
    assert len(lines) == stats.answered == 7 and len(lines[0].split()) == 8


def test_bag_output_has_the_compass_topics(tmp_path, bag, source) -> None:
    out = tmp_path / "out_bag"
    stats = run_bag(bag, out, source, options=RunOptions(TOPIC, compass_topics_only=True, frame_id="world"))
    assert stats.frames == 8
    with bags.open_bag(out) as reader:
        topics = set(reader.topics)
    assert TOPIC not in topics and any("visual_compass" in t for t in topics)


def test_refusals_before_the_run(tmp_path) -> None:
    (tmp_path / "exists").mkdir()
    with pytest.raises(BagError, match="exists already"):
        check_run(tmp_path / "exists", RunOptions(TOPIC), relative=False)
    with pytest.raises(ViscompassError, match="--fuse needs absolute fixes"):
        check_run(tmp_path / "x.csv", RunOptions(TOPIC, imu_topic="/imu"), relative=True)
    with pytest.raises(ViscompassError, match="--prior-topic needs --map"):
        check_run(tmp_path / "x.csv", RunOptions(TOPIC, prior_topic="/p"), relative=True)


def test_relative_run_writes_the_yaw_columns(tmp_path, bag) -> None:
    stats = run_bag(bag, tmp_path / "rel.csv", relative_source("phase"), options=RunOptions(TOPIC))
    rows = read_csv(tmp_path / "rel.csv")
    assert stats.frames == 8 and stats.bad == 1 and list(rows[0]) == ["frame", "t", "yaw_deg", "confidence", "yaw_std_deg"]


#: The base's heading (deg) at the frames of ``head_bag``, every 0.5 s.
HEAD_BASE = [10.0, 60.0, 100.0, 150.0, 200.0, 250.0, 300.0, 340.0]


@pytest.fixture(scope="module")
def head_bag(tmp_path_factory, panorama, camera) -> Path:
    """Frames from a head panning +-40 and tilting 0-15 degrees, its transforms in /tf (none
    around frame 6, at 3.0 s), and a base IMU: a 200 Hz gyro with 0.2 deg/s of bias and noise."""
    head = [(math.radians(p), math.radians(t)) for p, t in zip([40, -40, 25, -25, 0, 40, -30, 15], [0, 15, 5, 10, 15, 0, 8, 12])]
    frames = [
        Frame(0.5 * i, render_view(panorama, camera.with_mount(CameraMount(pan, tilt)), math.radians(h)), math.radians(h))
        for i, (h, (pan, tilt)) in enumerate(zip(HEAD_BASE, head))
    ]
    imu = GyroSpec(rate_hz=200.0, bias_deg_s=0.2, noise_density=0.02, bias_walk=0.002)
    path = tmp_path_factory.mktemp("head") / "head.mcap"
    return write_bag(path, frames, camera, fmt="mcap", head=head, head_gap=(2.6, 3.4), imu=imu)


def test_a_moving_head_publishes_the_base_heading_and_skips_frames_without_tf(tmp_path, head_bag, source) -> None:
    bag, base = head_bag, HEAD_BASE
    warnings: list[str] = []
    options = RunOptions(TOPIC, mount_from_tf=True, base_frame="base_link")
    stats = run_bag(bag, tmp_path / "head.csv", source, options=options, warn=warnings.append)
    assert (stats.frames, stats.no_tf, stats.bad) == (8, 1, 1)
    assert "no tf base_link <- camera_optical_frame within 0.1 s" in warnings[0]
    rows = read_csv(tmp_path / "head.csv")
    assert rows[6]["heading_deg"] == ""
    errors = [
        abs(math.degrees(float(angle_diff(math.radians(float(r["heading_deg"])), math.radians(h)))))
        for r, h in zip(rows, base)
        if r["heading_deg"]
    ]
    assert len(errors) == 7 and max(errors) < 3.0
    static = run_bag(bag, tmp_path / "static.csv", source, options=RunOptions(TOPIC))  # the one static mount: off by the pan
    rows = read_csv(tmp_path / "static.csv")
    assert static.no_tf == 0
    off = [
        abs(math.degrees(float(angle_diff(math.radians(float(rows[i]["heading_deg"])), math.radians(base[i]))))) for i in (0, 1)
    ]
    assert min(off) > 30.0


def test_a_moving_head_fused_with_the_base_imu_gives_the_base_heading_at_every_frame(tmp_path, head_bag, source) -> None:
    """``--mount-from-tf --imu-topic``: the fused base heading is published at every frame, the
    one without its transform (frame 6) carried by the gyro, and within 2 of its std."""
    options = RunOptions(TOPIC, mount_from_tf=True, base_frame="base_link", imu_topic="/imu/data")
    stats = run_bag(head_bag, tmp_path / "fused.csv", source, options=options)
    rows = read_csv(tmp_path / "fused.csv")
    assert (stats.frames, stats.no_tf) == (8, 1) and rows[6]["heading_deg"] == ""
    fused = [math.radians(float(r["fused_heading_deg"])) for r in rows]
    errors = [abs(math.degrees(float(angle_diff(f, math.radians(h))))) for f, h in zip(fused, HEAD_BASE)]
    assert max(errors) < 1.0
    assert all(e <= 2.0 * float(r["fused_std_deg"]) for e, r in zip(errors, rows))
    assert float(rows[-1]["flip_probability"]) < 0.05
