"""The command line on rendered data: build, info, append, merge, predict, debug images, live, bench."""

import csv
import io
import json
import math

import cv2
import numpy as np
import pytest

from tests.support.datasets import write_dataset
from viscompass.absolute.mapfile import load_map
from viscompass.cli import main
from viscompass.synthetic.panorama.views import render_view

BETWEEN = [22.5 * i + 11.25 for i in range(0, 16, 3)]


@pytest.fixture(scope="module")
def built_map(tmp_path_factory, small_map_dataset):
    out = tmp_path_factory.mktemp("maps") / "orb.vcmap"
    assert main(["-q", "map", "build", str(small_map_dataset), "-o", str(out), "--features", "400"]) == 0
    return out


@pytest.fixture(scope="module")
def between_dataset(tmp_path_factory, panorama, small_camera):
    images = [render_view(panorama, small_camera, math.radians(h)) for h in BETWEEN]
    return write_dataset(tmp_path_factory.mktemp("test"), images, BETWEEN)


def read_csv(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_map_build_uses_the_folder_camera_and_compacts(built_map):
    fmap = load_map(built_map)
    assert fmap.detector_name == "orb" and fmap.detector["params"]["max_features"] == 400
    assert fmap.cameras[0].source == "camera_info" and fmap.cameras[0].width == 320
    assert fmap.build_options["compacted"] and fmap.build_options["duplicates_removed"] > 0
    assert len(fmap.images) == 16


def test_map_info_text_and_json(built_map, capsys):
    assert main(["map", "info", str(built_map)]) == 0
    text = capsys.readouterr().out
    assert "detector:    orb" in text and "images:      16" in text
    assert main(["map", "info", str(built_map), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["images"] == 16 and info["detector"]["name"] == "orb"


def test_predict_dataset_folder_writes_the_design_csv(built_map, between_dataset, tmp_path):
    out = tmp_path / "pred.csv"
    assert main(["-q", "predict", "--map", str(built_map), str(between_dataset), "-o", str(out)]) == 0
    rows = read_csv(out)
    assert list(rows[0]) == ["file", "heading_deg", "confidence", "matches"]
    assert [r["file"] for r in rows] == [f"{i:04d}.png" for i in range(len(BETWEEN))]
    errors = [abs((float(r["heading_deg"]) - h + 180) % 360 - 180) for r, h in zip(rows, BETWEEN)]
    assert np.median(errors) < 1.0
    assert all(0.0 <= float(r["confidence"]) <= 1.0 and int(r["matches"]) >= 2 for r in rows)


def test_predict_images_to_stdout_with_details_and_seed(built_map, between_dataset, capsys):
    image = str(between_dataset / "0001.png")
    assert main(["-q", "predict", "--map", str(built_map), image, "--estimator", "seed", "--details"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert rows[0]["file"] == image and rows[0]["estimator"] == "seed"
    assert 0.0 <= float(rows[0]["p_opponent_half"]) <= 1.0


def test_predict_debug_images(built_map, between_dataset, tmp_path):
    debug = tmp_path / "debug"
    assert main(["-q", "predict", "--map", str(built_map), str(between_dataset), "--debug-dir", str(debug)]) == 0
    files = sorted(p.name for p in debug.iterdir())
    assert files == [f"{i:04d}.png" for i in range(len(BETWEEN))]
    drawn = cv2.imread(str(debug / files[0]))
    original = cv2.imread(str(between_dataset / "0000.png"))
    assert drawn.shape == original.shape and np.mean(drawn != original) > 0.01


def test_predict_with_horizon_and_hfov_override(built_map, between_dataset, capsys):
    assert main(["-q", "predict", "--map", str(built_map), str(between_dataset), "--horizon", "--hfov", "70"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert all(r["heading_deg"] for r in rows)


def test_append_and_merge(built_map, between_dataset, small_map_dataset, tmp_path, capsys):
    appended = tmp_path / "appended.vcmap"
    assert main(["-q", "map", "append", str(built_map), str(between_dataset), "-o", str(appended)]) == 0
    a = load_map(appended)
    assert len(a.images) == 16 + len(BETWEEN) and a.cameras[0] == load_map(built_map).cameras[0]
    other = tmp_path / "other.vcmap"
    assert (
        main(
            [
                "-q",
                "map",
                "build",
                str(between_dataset),
                "-o",
                str(other),
                "--features",
                "400",
                "--camera",
                str(small_map_dataset / "camera.yaml"),
            ]
        )
        == 0
    )
    merged = tmp_path / "merged.vcmap"
    assert main(["-q", "map", "merge", str(built_map), str(other), "-o", str(merged), "--keep-duplicates"]) == 0
    m = load_map(merged)
    assert len(m) == len(load_map(built_map)) + len(load_map(other))
    assert len(m.provenance) == 2


@pytest.fixture(scope="module")
def video(tmp_path_factory, panorama, small_camera):
    path = tmp_path_factory.mktemp("video") / "walk.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (320, 240))
    assert writer.isOpened()
    for h in (30.0, 120.0, 250.0, 300.0):
        writer.write(render_view(panorama, small_camera, math.radians(h)))
    writer.release()
    return path


def test_live_prints_heading_per_frame(built_map, video, capsys):
    assert main(["-q", "live", "--source", str(video), "--map", str(built_map), "--max-frames", "3"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "frame,t,heading_deg,confidence,p_opponent_half,matches"
    rows = list(csv.DictReader(lines))
    assert [r["frame"] for r in rows] == ["0", "1", "2"]
    assert float(rows[1]["t"]) == pytest.approx(0.1)
    for r, truth in zip(rows, (30.0, 120.0, 250.0)):
        assert abs((float(r["heading_deg"]) - truth + 180) % 360 - 180) < 3.0  # MJPG-compressed frames


def test_live_record_mode_builds_a_dataset(video, tmp_path, monkeypatch, small_map_dataset, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO("30\nnot a heading\n120 1.5 -2\n\nq\n250\n"))
    out = tmp_path / "rec"
    cam = small_map_dataset / "camera.yaml"
    assert main(["live", "--source", str(video), "--record", str(out), "--camera", str(cam)]) == 0
    rows = read_csv(out / "index.csv")
    assert [(r["file"], float(r["heading_deg"])) for r in rows] == [("0000.png", 30.0), ("0001.png", 120.0)]
    assert rows[1]["x"] == "1.5" and rows[1]["y"] == "-2"
    assert (out / "camera.yaml").read_text() == cam.read_text()
    assert "not 'HEADING_DEG [X Y]'" in capsys.readouterr().err
    # The recorded folder is a valid map dataset.
    assert main(["-q", "map", "build", str(out), "-o", str(tmp_path / "rec.vcmap")]) == 0


def test_bench_runs_and_reports_all_stages(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert (
        main(["-q", "bench", "--detectors", "orb", "--frames", "2", "--repeats", "1", "--features", "300", "-o", str(out)]) == 0
    )
    table = capsys.readouterr().out
    assert "orb" in table and "speedup" in table
    result = json.loads(out.read_text())["results"][0]
    for key in ("detect_ms", "match_ms", "estimate_ms", "seed_loop_ms", "speedup", "median_error_default_deg"):
        assert result[key] > 0


def test_predict_uses_the_folder_camera_of_another_robot(built_map, panorama, tmp_path, capsys):
    from tests.support.datasets import camera_yaml
    from viscompass.camera import CameraModel

    wide = CameraModel.from_fov(400, 300, 90.0)  # another lens than the map's 70 degrees
    images = [render_view(panorama, wide, math.radians(h)) for h in BETWEEN]
    folder = write_dataset(tmp_path / "wide", images, BETWEEN, camera_yaml(wide))
    assert main(["-q", "predict", "--map", str(built_map), str(folder)]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    errors = [abs((float(r["heading_deg"]) - h + 180) % 360 - 180) for r, h in zip(rows, BETWEEN)]
    assert np.median(errors) < 1.0  # with the map camera instead: ~6 degrees


def test_mount_option_alone_changes_the_map_camera(built_map, between_dataset, capsys):
    image = str(between_dataset / "0000.png")
    assert main(["predict", "--map", str(built_map), image, "-q"]) == 0  # -q after the subcommand
    plain = float(list(csv.DictReader(io.StringIO(capsys.readouterr().out)))[0]["heading_deg"])
    assert main(["-q", "predict", "--map", str(built_map), image, "--mount", "30,0,0"]) == 0
    turned = float(list(csv.DictReader(io.StringIO(capsys.readouterr().out)))[0]["heading_deg"])
    assert (plain - turned) % 360 == pytest.approx(30.0, abs=1e-3)  # camera turned left: robot 30 deg to the right


def test_detector_parameters_out_of_range(small_map_dataset, tmp_path, capsys):
    code = main(["map", "build", str(small_map_dataset), "-o", str(tmp_path / "m.vcmap"), "--param", "n_levels=0"])
    assert code == 2 and "n_levels=0 is out of range" in capsys.readouterr().err


def test_written_files_get_normal_permissions(built_map):
    assert built_map.stat().st_mode & 0o777 == 0o666 & ~_umask()


def _umask():
    import os

    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_heading_never_prints_as_360():
    from viscompass.io.predictions import PredictionRow, format_rows, heading_cell

    assert heading_cell(359.99999) == "0.0000" and heading_cell(359.5, 0) == "0"
    assert format_rows([PredictionRow("a", 359.999999, 0.5, 3)]).splitlines()[1] == "a,0.0000,0.5000,3"
