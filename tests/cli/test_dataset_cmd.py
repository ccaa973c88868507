"""``viscompass dataset render-uav`` (files written, truth CSV, video, bad input) and ``render-hall``."""

from __future__ import annotations

import csv
import json

import cv2
import pytest

from tests.support.cli import assert_user_error, run
from viscompass.cli import main
from viscompass.data import DEFAULT_AERIAL, data_path
from viscompass.io import load_dataset


@pytest.fixture(scope="module")
def photo_path():
    return data_path(DEFAULT_AERIAL)  # the shipped CC0 NEON orthophoto, 0.10 m per pixel


def short(out, photo, *extra: str) -> list[str]:
    """A 1 s, 10 fps, 160x120 render-uav command line."""
    return [
        "-q",
        "dataset",
        "render-uav",
        str(out),
        "--photo",
        str(photo),
        "--gsd",
        "0.1",
        "--seconds",
        "1",
        "--fps",
        "10",
        "--size",
        "160x120",
        *extra,
    ]


def test_render_uav_writes_frames_truth_and_metadata(tmp_path, photo_path):
    assert main(short(tmp_path, photo_path, "--scenario", "RcDe", "--light", "dark")) == 0
    root = tmp_path / "RcDe-dark"
    frames = sorted(p.name for p in (root / "frames").iterdir())
    assert frames == [f"{i:06d}.png" for i in range(10)]
    image = cv2.imread(str(root / "frames" / frames[3]))
    assert image.shape == (120, 160, 3)
    with open(root / "truth.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0])[:3] == ["frame", "t", "yaw_deg"] and len(rows) == 10
    t = [float(r["t"]) for r in rows]
    assert t[0] == 0.0 and all(b > a for a, b in zip(t, t[1:])) and t[-1] == pytest.approx(0.9)
    assert float(rows[0]["yaw_deg"]) == 0.0 and [int(r["frame"]) for r in rows] == list(range(10))
    assert b"\r" not in (root / "truth.csv").read_bytes()  # LF line ends, as every CSV viscompass writes
    meta = json.loads((root / "sequence.json").read_text())
    assert meta["spec"]["scenario"] == "RcDe" and meta["frames"] == 10 and meta["gsd_m_per_px"] == 0.1
    assert meta["photo"]["name"] == "neon-yellowstone-road.jpg" and meta["altitude_m"] > 0
    assert not [p for p in root.rglob(".*")]  # no temporary files left


def test_render_uav_all_sequences_and_a_video(tmp_path, photo_path):
    assert main(short(tmp_path, photo_path, "--seconds", "0.2")) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"{s}-{light}" for s in ("ScSe", "ScDe", "RcSe", "RcDe") for light in ("bright", "medium", "dark")
    )
    assert main(short(tmp_path / "v", photo_path, "--scenario", "ScSe", "--light", "bright", "--video")) == 0
    capture = cv2.VideoCapture(str(tmp_path / "v" / "ScSe-bright" / "sequence.mkv"))
    count = 0
    while capture.read()[0]:
        count += 1
    assert count == 10
    assert not (tmp_path / "v" / "ScSe-bright" / "frames").exists()


def test_render_uav_uses_the_shipped_photo_by_default(tmp_path, photo_path):
    argv = short(tmp_path, photo_path, "--scenario", "ScSe", "--light", "medium", "--seconds", "0.2")
    argv = [a for a in argv if a not in ("--photo", str(photo_path), "--gsd", "0.1")]
    assert main(argv) == 0
    assert len(list((tmp_path / "ScSe-medium" / "frames").iterdir())) == 2


@pytest.mark.parametrize(
    ("change", "phrases"),
    [
        ({"--gsd": None}, ("give --gsd",)),
        ({"--seconds": "0"}, ("not positive",)),
        ({"--seconds": "-2"}, ("not positive",)),
        ({"--fps": "0"}, ("frame rate",)),
        ({"--size": "640by480"}, ("WIDTHxHEIGHT",)),
        ({"--altitude": "400"}, ("leaves the photo", "--altitude")),
        ({"--altitude": "-5"}, ("altitude",)),
        ({"--gsd": "0"}, ("--gsd",)),
        ({"--gsd": "0.005"}, ("too small",)),
    ],
)
def test_render_uav_bad_input_is_one_line_exit_2(tmp_path, photo_path, capsys, change, phrases):
    options = dict(zip(*[iter(short(tmp_path, photo_path, "--scenario", "RcSe", "--light", "bright")[4:])] * 2))
    options.update(change)  # None drops the option
    argv = ["dataset", "render-uav", str(tmp_path)] + [v for k, x in options.items() if x is not None for v in (k, x)]
    code, _, err = run(capsys, *argv)
    assert_user_error(code, err, *phrases)
    assert not any(tmp_path.iterdir())  # nothing written


def test_render_uav_unreadable_photo(tmp_path, capsys):
    bad = tmp_path / "photo.jpg"
    bad.write_bytes(b"not a jpeg")
    code, _, err = run(capsys, "dataset", "render-uav", str(tmp_path / "out"), "--photo", str(bad), "--gsd", "0.1")
    assert_user_error(code, err, "cannot be decoded")
    code, _, err = run(
        capsys, "dataset", "render-uav", str(tmp_path / "out"), "--photo", str(tmp_path / "nope.jpg"), "--gsd", "0.1"
    )
    assert_user_error(code, err, "does not exist")
    assert not (tmp_path / "out").exists()


def test_cli_render_hall(tmp_path):
    out = tmp_path / "cli"
    args = ["-q", "dataset", "render-hall", str(out), "--grid", "2x2", "--headings", "4", "--size", "96x72", "--pitch", "10"]
    assert main(args) == 0
    assert len(load_dataset(out / "map")) == 4 and len(load_dataset(out / "test")) == 16
    assert b"\r" not in (out / "test" / "index.csv").read_bytes()
    assert main(["-q", "dataset", "render-hall", str(out), "--grid", "two"]) == 2
    with pytest.raises(SystemExit) as stop:
        main(["-q", "dataset", "render-hall", str(out), "--test-headings", "sorted"])
    assert stop.value.code == 2


def test_render_uav_with_the_agile_motion_and_consumer_sensor(tmp_path, photo_path):
    argv = short(tmp_path, photo_path, "--scenario", "RcSe", "--light", "bright", "--motion", "agile", "--sensor", "consumer")
    assert main(argv) == 0
    root = tmp_path / "RcSe-bright-agile-consumer"
    meta = json.loads((root / "sequence.json").read_text())
    assert meta["spec"]["motion"] == "agile" and meta["spec"]["sensor"] == "consumer"
    assert len(list((root / "frames").iterdir())) == 10
