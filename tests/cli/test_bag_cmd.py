"""Bags end to end: real bags written with rosbags in the test, read back through the CLI."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from tests.support.bags import (
    T0,
    Frame,
    damaged_copy,
    headings_deg,
    rendered_frames,
    storage_file,
    write_bag,
    write_small_bag,
)
from tests.support.cli import assert_user_error, assert_warned, read_csv, run
from tests.support.images import nadir_view
from viscompass.absolute import load_map
from viscompass.camera import CameraModel
from viscompass.data import DEFAULT_AERIAL, data_path
from viscompass.ros import bag_writer
from viscompass.ros.pose import UNKNOWN_VARIANCE
from viscompass.ros.rosmsg import yaw_from_quaternion

TOPIC = "/camera/image_raw"
HEADINGS = headings_deg(16)


def map_bag(capsys, bag, source, out, *extra: str) -> tuple[int, str, str]:
    """``viscompass bag map BAG --image-topic TOPIC --heading-from SOURCE -o OUT [extra]``."""
    return run(capsys, "bag", "map", str(bag), "--image-topic", TOPIC, "--heading-from", str(source), "-o", str(out), *extra)


def run_bag(capsys, bag, map_path, out, *extra: str, topic: str = TOPIC) -> tuple[int, str, str]:
    """``viscompass bag run BAG --image-topic TOPIC --map MAP -o OUT [extra]``."""
    return run(capsys, "bag", "run", str(bag), "--image-topic", topic, "--map", str(map_path), "-o", str(out), *extra)


@pytest.fixture(scope="module")
def camera() -> CameraModel:
    return CameraModel.from_fov(320, 240, 70.0)


@pytest.fixture(scope="module")
def frames(panorama, camera) -> list[Frame]:
    return rendered_frames(panorama, camera, HEADINGS)


@pytest.fixture(scope="module")
def bagdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("bags")


@pytest.fixture(scope="module")
def bag_files(bagdir, frames, camera) -> dict[str, Path]:
    return {
        "sqlite3": write_bag(bagdir / "rec_sqlite3", frames, camera, fmt="sqlite3"),
        "mcap": write_bag(bagdir / "rec_mcap", frames, camera, fmt="mcap"),
        "ros1": write_bag(bagdir / "rec.bag", frames, camera, fmt="ros1"),
    }


@pytest.fixture(scope="module")
def bag_map(bag_files, bagdir) -> Path:
    out = bagdir / "from_tf.vcmap"
    from viscompass.cli import main

    assert (
        main(["-q", "bag", "map", str(bag_files["sqlite3"]), "--image-topic", TOPIC, "--heading-from", "tf", "-o", str(out)]) == 0
    )
    return out


def _map_headings(path: Path) -> list[float]:
    return sorted(round(math.degrees(img.heading) % 360.0, 3) for img in load_map(path).images)


# --------------------------------------------------------------------------- info
@pytest.mark.parametrize("fmt", ["sqlite3", "mcap", "ros1"])
def test_info_lists_topics_types_counts_and_image_sizes(capsys, bag_files, fmt) -> None:
    code, out, err = run(capsys, "bag", "info", str(bag_files[fmt]))
    assert code == 0, err
    line = next(line for line in out.splitlines() if line.startswith(TOPIC))
    assert line.split()[1:] == ["sensor_msgs/msg/Image", "16", "320x240", "bgr8"]
    assert "/camera/camera_info" in out and "/tf" in out and "/odom" in out
    assert ("ROS 1" in out) == (fmt == "ros1") and (fmt in out if fmt != "ros1" else True)
    code, out, _ = run(capsys, "bag", "info", str(bag_files[fmt]), "--json")
    topics = {t["topic"]: t for t in json.loads(out)["topics"]}
    assert topics[TOPIC]["count"] == 16 and topics[TOPIC]["image_size"] == [320, 240]


# --------------------------------------------------------------------------- map
@pytest.mark.parametrize("fmt", ["sqlite3", "mcap", "ros1"])
def test_map_headings_from_tf_in_every_format(capsys, bag_files, bagdir, fmt) -> None:
    out = bagdir / f"tf_{fmt}.vcmap"
    code, _, err = map_bag(capsys, str(bag_files[fmt]), "tf", str(out))
    assert code == 0, err
    assert _map_headings(out) == pytest.approx(sorted(HEADINGS), abs=0.01)
    fmap = load_map(out)
    assert fmap.cameras[0].source == "camera_info" and fmap.cameras[0].width == 320


def test_map_headings_from_odometry_and_csv(capsys, bag_files, bagdir) -> None:
    out = bagdir / "odom.vcmap"
    code, _, err = map_bag(capsys, str(bag_files["mcap"]), "/odom", str(out))
    assert code == 0, err
    assert _map_headings(out) == pytest.approx(sorted(HEADINGS), abs=0.01)
    table = bagdir / "headings.csv"  # every second frame, 45 degrees apart: t on the header clock
    # with a byte-order mark, as spreadsheet programs write it
    table.write_text("\ufefft,heading_deg\n" + "".join(f"{T0 + i / 30:.6f},{h + 1.0}\n" for i, h in enumerate(HEADINGS)))
    out = bagdir / "csv.vcmap"
    code, _, err = map_bag(capsys, str(bag_files["sqlite3"]), str(table), str(out), "--step-deg", "40")
    assert code == 0, err
    assert _map_headings(out) == pytest.approx(sorted((h + 1.0) % 360 for h in HEADINGS[::2]), abs=1e-3)


def test_map_without_a_heading_for_some_frames_warns_and_exits_2(capsys, bag_files, bagdir) -> None:
    table = bagdir / "half.csv"  # headings for the first half of the frames only
    table.write_text("t,heading_deg\n" + "".join(f"{T0 + i / 30:.6f},{h}\n" for i, h in enumerate(HEADINGS[:8])))
    out = bagdir / "half.vcmap"
    code, _, err = map_bag(capsys, str(bag_files["sqlite3"]), str(table), str(out), "--max-gap", "0.01")
    assert_warned(code, err, "frame 8", "no heading from CSV")
    assert len(load_map(out).images) == 8


# --------------------------------------------------------------------------- run
def _read_topic(path: Path, topic: str) -> list[tuple[int, object]]:
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(connections=conns)]


@pytest.mark.parametrize(("fmt", "out_name"), [("ros1", "out_sqlite"), ("mcap", "out.mcap")])
def test_run_writes_a_bag_with_inputs_pose_and_confidence(capsys, bag_files, bag_map, bagdir, fmt, out_name) -> None:
    out = bagdir / f"{fmt}_{out_name}"
    code, _, err = run_bag(capsys, str(bag_files[fmt]), str(bag_map), str(out))
    assert code == 0, err
    assert any(out.glob("*.mcap" if out_name.endswith(".mcap") else "*.db3"))
    with AnyReader([out]) as reader:
        counts = {n: i.msgcount for n, i in reader.topics.items()}
        types = {n: i.msgtype for n, i in reader.topics.items()}
    assert counts[TOPIC] == 16 and counts["/tf"] > 0 and counts["/odom"] > 0 and counts["/camera/camera_info"] == 16
    assert types[bag_writer.POSE_TOPIC] == "geometry_msgs/msg/PoseWithCovarianceStamped"
    poses = _read_topic(out, bag_writer.POSE_TOPIC)
    images = _read_topic(out, TOPIC)
    assert len(poses) == 16
    for (t_pose, pose), (t_img, image), heading in zip(poses, images, HEADINGS):
        assert t_pose == t_img and pose.header.stamp.sec == image.header.stamp.sec  # stamped as the frame
        assert pose.header.stamp.nanosec == image.header.stamp.nanosec and pose.header.frame_id == "map"
        q = pose.pose.pose.orientation
        assert q.x == 0.0 and q.y == 0.0
        err_deg = math.degrees(math.remainder(yaw_from_quaternion(q.x, q.y, q.z, q.w) - math.radians(heading), 2 * math.pi))
        assert abs(err_deg) < 1.0
        cov = np.asarray(pose.pose.covariance).reshape(6, 6)
        assert 0 < cov[5, 5] < math.radians(3) ** 2  # yaw variance from the estimate's spread
        assert np.all(np.diag(cov)[:5] == UNKNOWN_VARIANCE) and np.count_nonzero(cov - np.diag(np.diag(cov))) == 0
    confidences = [m.data for _, m in _read_topic(out, bag_writer.CONFIDENCE_TOPIC)]
    # the map's own views: confident (the raw confidence counts only the votes beyond chance, so a
    # view with few features is not certain)
    assert len(confidences) == 16 and min(confidences) > 0.75 and np.median(confidences) > 0.95
    sides = [m.data for _, m in _read_topic(out, bag_writer.FIELD_SIDE_TOPIC)]
    clear = [i for i, h in enumerate(HEADINGS) if abs(math.cos(math.radians(h))) > 0.1]  # not side-on
    assert [sides[i] > 0.5 for i in clear] == [math.cos(math.radians(HEADINGS[i])) > 0 for i in clear]


def test_run_csv_and_tum(capsys, bag_files, bag_map, bagdir) -> None:
    out = bagdir / "run.csv"
    code, _, err = run_bag(capsys, str(bag_files["mcap"]), str(bag_map), str(out))
    assert code == 0, err
    rows = list(csv.DictReader(out.open()))
    assert [int(r["frame"]) for r in rows] == list(range(16))
    assert float(rows[3]["t"]) == pytest.approx(T0 + 3 / 30, abs=1e-6)
    errors = [math.remainder(float(r["heading_deg"]) - h, 360.0) for r, h in zip(rows, HEADINGS)]
    assert max(abs(e) for e in errors) < 1.0
    tum = bagdir / "run.tum"
    code, _, err = run_bag(capsys, str(bag_files["mcap"]), str(bag_map), str(tum))
    assert code == 0, err
    lines = [line.split() for line in tum.read_text().splitlines()]
    assert len(lines) == 16 and all(len(v) == 8 for v in lines)
    t, _x, _y, _z, qx, qy, qz, qw = (float(v) for v in lines[5])
    assert t == pytest.approx(T0 + 5 / 30, abs=1e-6)
    assert math.degrees(yaw_from_quaternion(qx, qy, qz, qw)) % 360 == pytest.approx(HEADINGS[5], abs=1.0)


def test_run_keeps_going_past_bad_frames(capsys, frames, camera, bag_map, bagdir) -> None:
    mixed = [
        Frame(f.t, f.image, f.heading, encoding=enc, corrupt=(i == 2))
        for i, (f, enc) in enumerate(zip(frames[:6], ["rgb8", "mono8", "bgr8", "bgra8", "bgr8", "rgba8"]))
    ]
    bag = write_bag(bagdir / "mixed", mixed, camera, fmt="mcap")
    compressed = write_bag(
        bagdir / "jpeg",
        [Frame(f.t, f.image, f.heading, compressed=True, corrupt=(i == 1)) for i, f in enumerate(frames[:4])],
        camera,
        fmt="sqlite3",
    )
    out = bagdir / "mixed.csv"
    code, _, err = run_bag(capsys, str(bag), str(bag_map), str(out))
    assert_warned(code, err, "frame 2", "needs")
    rows = list(csv.DictReader(out.open()))
    assert [r["heading_deg"] != "" for r in rows] == [True, True, False, True, True, True]
    assert abs(math.remainder(float(rows[1]["heading_deg"]) - HEADINGS[1], 360)) < 2.0  # mono8 works too
    out = bagdir / "jpeg.csv"
    code, _, err = run_bag(capsys, str(compressed), str(bag_map), str(out))
    assert_warned(code, err, "frame 1", "cannot be decoded")
    rows = list(csv.DictReader(out.open()))
    assert [r["heading_deg"] != "" for r in rows] == [True, False, True, True]


def test_failed_run_leaves_no_bag(capsys, monkeypatch, bag_files, bag_map, bagdir) -> None:
    out = bagdir / "never"
    calls = []

    def boom(self, *a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("disk on fire")

    monkeypatch.setattr(bag_writer.CompassTopics, "write", boom)
    with pytest.raises(RuntimeError):
        run_bag(capsys, str(bag_files["sqlite3"]), str(bag_map), str(out))
    assert not out.exists() and not [p for p in bagdir.iterdir() if p.name.startswith(".never")]


# --------------------------------------------------------------------------- bad input
def test_bad_input_is_one_line_with_the_fix(capsys, bag_files, bag_map, bagdir, frames) -> None:
    code, _, err = run(capsys, "bag", "info", str(bagdir / "nope"))
    assert_user_error(code, err, "does not exist", "rosbag2 folder")
    (bagdir / "empty_dir").mkdir()
    code, _, err = run(capsys, "bag", "info", str(bagdir / "empty_dir"))
    assert_user_error(code, err, "without metadata.yaml")
    code, _, err = run_bag(capsys, str(bag_files["sqlite3"]), str(bag_map), str(bagdir / "x.csv"), topic="/cam/nope")
    assert_user_error(code, err, "no topic /cam/nope", TOPIC)  # lists the image topics there are
    code, _, err = run(
        capsys,
        "bag",
        "map",
        str(bag_files["sqlite3"]),
        "--image-topic",
        "/odom",
        "--heading-from",
        "tf",
        "-o",
        str(bagdir / "x.vcmap"),
    )
    assert_user_error(code, err, "nav_msgs/msg/Odometry", TOPIC)
    no_tf = write_bag(bagdir / "no_tf", frames[:2], None, tf=False, odom=False)
    code, _, err = map_bag(capsys, str(no_tf), "tf", str(bagdir / "x.vcmap"))
    assert_user_error(code, err, "no /tf topic")
    code, _, err = map_bag(capsys, str(bag_files["mcap"]), "tf:map:base_link", str(bagdir / "x.vcmap"))
    assert_user_error(code, err, "no chain from 'map'", "odom")
    bad_csv = bagdir / "bad.csv"
    bad_csv.write_text("time,yaw\n1,2\n")
    code, _, err = map_bag(capsys, str(no_tf), str(bad_csv), str(bagdir / "x.vcmap"))
    assert_user_error(code, err, "t,heading_deg")
    table = bagdir / "ok.csv"
    table.write_text(f"t,heading_deg\n{T0},0\n{T0 + 1},0\n")
    code, _, err = map_bag(capsys, str(no_tf), str(table), str(bagdir / "x.vcmap"))
    assert_user_error(code, err, "no camera", "--hfov")
    code, _, err = run_bag(capsys, str(bag_files["sqlite3"]), str(bag_map), str(bag_files["mcap"]))
    assert_user_error(code, err, "exists already")
    assert not (bagdir / "x.vcmap").exists()


@pytest.fixture(scope="module")
def turning_imu_bag(bagdir, panorama, camera) -> Path:
    """30 frames turning 3 degrees per frame at 30 Hz (90 deg/s), one of them mirrored, and an
    IMU whose z rate is the true rate + 0.5 deg/s of bias."""
    headings = [3.0 * k for k in range(30)]
    frames = rendered_frames(panorama, camera, headings)
    frames[15] = Frame(frames[15].t, rendered_frames(panorama, camera, [headings[15] + 180.0])[0].image, frames[15].heading)
    return write_bag(bagdir / "turn_imu.mcap", frames, camera, fmt="mcap", tf=False, odom=False, imu_bias=math.radians(0.5))


def test_run_fuses_the_compass_with_the_imu(capsys, turning_imu_bag, bag_map, bagdir) -> None:
    table = bagdir / "fused.csv"
    code, _, err = run_bag(capsys, turning_imu_bag, bag_map, table, "--imu-topic", "/imu/data")
    assert code == 0, err
    rows = list(csv.DictReader(table.open()))
    assert list(rows[0])[-3:] == ["fused_heading_deg", "fused_std_deg", "flip_probability"]
    fused = np.array([float(r["fused_heading_deg"]) for r in rows])
    truth = np.array([3.0 * k for k in range(30)])
    errors = np.abs((fused - truth + 180) % 360 - 180)
    assert errors[15] < 5.0  # the mirrored view does not flip the fused heading
    assert np.median(errors) < 1.0
    out = bagdir / "fused_out.mcap"
    code, _, err = run_bag(capsys, turning_imu_bag, bag_map, out, "--imu-topic", "/imu/data", "--compass-topics-only")
    assert code == 0, err
    poses = _read_topic(out, bag_writer.FUSED_POSE_TOPIC)
    flips = _read_topic(out, bag_writer.FLIP_TOPIC)
    assert len(poses) == len(flips) == 30
    assert poses[-1][1].pose.covariance[35] < math.radians(3.0) ** 2 and flips[-1][1].data < 0.05


def test_fuse_needs_a_map_and_an_imu_topic_of_the_right_type(capsys, turning_imu_bag, bag_map, bagdir) -> None:
    code, _, err = run(
        capsys, "bag", "run", str(turning_imu_bag), "--image-topic", TOPIC, "--relative", "--fuse", "-o", str(bagdir / "r.csv")
    )
    assert_user_error(code, err, "--fuse needs absolute fixes")
    code, _, err = run_bag(capsys, turning_imu_bag, bag_map, bagdir / "x.csv", "--imu-topic", TOPIC)
    assert_user_error(code, err, "not sensor_msgs/msg/Imu")


def test_run_takes_a_localisation_estimate_as_the_position_prior(capsys, panorama, camera, bag_map, bagdir) -> None:
    """--prior-topic: the newest estimate within --max-prior-age of a frame is its prior; an
    estimate without a variance is skipped with a warning (the map here has no landmarks, so the
    prior changes no heading: the count shows it reached the compass)."""
    from viscompass.cli import main

    frames = rendered_frames(panorama, camera, [10.0 * k for k in range(6)], dt=0.1)
    priors = [(frames[0].t - 0.05, 1.0, 0.5, 0.04), (frames[3].t - 0.01, 1.1, 0.5, 0.0)]
    bag = write_bag(bagdir / "with_prior.mcap", frames, camera, fmt="mcap", tf=False, odom=False, priors=priors)
    argv = ["bag", "run", str(bag), "--image-topic", TOPIC, "--map", str(bag_map), "-o", str(bagdir / "with_prior.csv")]
    capsys.readouterr()
    code = main([*argv, "--prior-topic", "/localization/pose", "--max-prior-age", "0.3"])  # not quiet: the summary
    err = capsys.readouterr().err
    assert code == 0, err
    assert "positive x/y variances" in err  # the second estimate, skipped
    assert "3 with a position prior" in err  # frames 0-2 are within 0.3 s of the first; 3-5 are not
    code, _, err = run_bag(capsys, bag, bag_map, bagdir / "x.csv", "--prior-topic", "/nope")
    assert code == 2 and "/localization/pose" in err  # the missing topic, with the ones that fit
    code = main(
        ["-q", "bag", "run", str(bag), "--image-topic", TOPIC, "--relative", "-o", str(bagdir / "r.csv"), "--prior-topic", "/p"]
    )
    assert code == 2 and "--prior-topic needs --map" in capsys.readouterr().err


def test_run_goes_past_a_malformed_message_of_another_topic(capsys, panorama, camera, bagdir) -> None:
    """A ROS 1 bag whose one /odom message is 3 bytes: the run copies the rest, warns, exits 2."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.typesys import Stores, get_typestore

    from viscompass.cli import main
    from viscompass.ros.rosmsg import image_fields

    store = get_typestore(Stores.ROS1_NOETIC)
    T = store.types
    path = bagdir / "odd.bag"
    with Writer1(path) as writer:
        images = writer.add_connection("/camera/image_raw", "sensor_msgs/msg/Image", typestore=store)
        odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
        for i, frame in enumerate(rendered_frames(panorama, camera, [0.0, 10.0, 20.0])):
            f = image_fields(frame.image)
            stamp = T["builtin_interfaces/msg/Time"](sec=1_700_000_000, nanosec=i * 100_000_000)
            msg = T["sensor_msgs/msg/Image"](
                header=T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="cam"),
                height=f.height, width=f.width, encoding=f.encoding, is_bigendian=0, step=f.step, data=f.data,
            )  # fmt: skip
            t_ns = 1_700_000_000_000_000_000 + i * 100_000_000
            writer.write(images, t_ns, store.serialize_ros1(msg, "sensor_msgs/msg/Image"))
            if i == 1:
                writer.write(odom, t_ns + 1, b"\x01\x02\x03")
    out = bagdir / "odd_out"
    capsys.readouterr()
    code = main(["-q", "bag", "run", str(path), "--image-topic", "/camera/image_raw", "--relative", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "/odom message cannot be converted" in err
    assert len(_read_topic(out, "/camera/image_raw")) == 3 and len(_read_topic(out, "/visual_compass/pose")) == 3
    argv = ["bag", "map", str(path), "--image-topic", "/camera/image_raw", "--heading-from", "/odom", "--hfov", "60"]
    code = main(["-q", *argv, "-o", str(bagdir / "odd.vcmap")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "/odom holds no usable orientation (1 messages malformed" in err


# --------------------------------------------------------------------------- --relative
YAWS = [3.0 * k for k in range(12)]


@pytest.fixture(scope="module")
def photo():
    return cv2.imread(str(data_path(DEFAULT_AERIAL)))


@pytest.fixture(scope="module")
def uav_bag(tmp_path_factory, photo):
    frames = [Frame(k / 30, nadir_view(photo, yaw, dx=3.0 * k), math.radians(yaw)) for k, yaw in enumerate(YAWS)]
    frames.insert(6, Frame(5.5 / 30, np.zeros_like(frames[0].image), 0.0))  # a black frame: no increment
    return write_bag(tmp_path_factory.mktemp("rel") / "rel", frames, None, fmt="mcap", tf=False, odom=False)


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


def test_bag_run_on_a_damaged_bag_keeps_the_frames_before_the_damage(capsys, tmp_path) -> None:
    bag = damaged_copy(write_small_bag(tmp_path, "ros1"), tmp_path / "damaged", [("forge", 16898, 1)])
    out = tmp_path / "out.csv"
    code, _, err = run(capsys, "bag", "run", str(bag), "--image-topic", TOPIC, "--relative", "-o", str(out))
    assert_warned(code, err, str(bag), "damaged after", " message")
    assert "Traceback" not in err
    assert len(read_csv(out)) == 1  # the frame before the damaged record


def test_bag_info_on_a_damaged_bag_is_one_error_line(capsys, tmp_path) -> None:
    bag = damaged_copy(write_small_bag(tmp_path, "mcap"), tmp_path / "damaged", [("truncate", 300, 0)])
    code, _, err = run(capsys, "bag", "info", str(bag))
    assert_user_error(code, err, str(bag))


def test_bag_map_on_a_damaged_bag_saves_a_map_of_the_frames_before_the_damage(capsys, tmp_path, bag_files) -> None:
    """A recording whose database is damaged half-way: the views before the damage still make a map."""
    source = bag_files["sqlite3"]
    bag = damaged_copy(source, tmp_path / "damaged", [("flip", storage_file(source).stat().st_size // 2, 1)])
    out = tmp_path / "half.vcmap"
    code, _, err = map_bag(capsys, bag, "/odom", out)
    assert_warned(code, err, str(bag), "damaged after")
    assert "Traceback" not in err
    headings = _map_headings(out)
    assert 3 <= len(headings) < len(HEADINGS)  # some views before the damage, none after it
    assert headings == sorted(round(h % 360.0, 3) for h in HEADINGS[: len(headings)])


def test_run_with_the_mount_from_tf_skips_frames_whose_camera_is_not_in_the_tree(capsys, bag_files, bag_map, bagdir) -> None:
    out = bagdir / "head.csv"
    code, text, err = run_bag(
        capsys, str(bag_files["sqlite3"]), str(bag_map), str(out), "--mount-from-tf", "--tf-max-gap", "0.05"
    )
    assert code == 2
    assert "tf has no chain from 'base_link' to 'camera_optical_frame'" in err and "give --base-frame" in err
    assert f"{len(HEADINGS)} of {len(HEADINGS)} frames could not be used" in err
    assert all(row["heading_deg"] == "" for row in csv.DictReader(out.open()))


# --------------------------------------------------------------------------- several bags
def test_run_over_several_bags_on_two_local_workers(capsys, bag_files, bag_map, bagdir, tmp_path) -> None:
    alone = tmp_path / "alone.csv"
    assert run_bag(capsys, str(bag_files["mcap"]), str(bag_map), str(alone))[0] == 0
    missing = tmp_path / "missing.bag"
    out = tmp_path / "out" / "{name}.csv"
    code, _, err = run(
        capsys, "bag", "run", str(bag_files["mcap"]), str(missing), str(bag_files["ros1"]),
        "--image-topic", TOPIC, "--map", str(bag_map), "-o", str(out), "--workers", "2",
    )  # fmt: skip
    assert code == 2 and "Traceback" not in err
    assert f"{missing} failed:" in err and "1 of 3 bags failed; the others were written" in err
    assert (tmp_path / "out" / "rec_mcap.csv").read_bytes() == alone.read_bytes()
    assert len(read_csv(tmp_path / "out" / "rec.csv")) == 16
    code, _, err = run(
        capsys, "bag", "run", str(bag_files["mcap"]), str(bag_files["ros1"]),
        "--image-topic", TOPIC, "--map", str(bag_map), "-o", str(tmp_path / "x.csv"),
    )  # fmt: skip
    assert_user_error(code, err, "2 bags write one output each: put {name} in -o")
