"""``viscompass live``: headings per frame of a video, record mode, and bad sources."""

from __future__ import annotations

import csv
import io

import cv2
import numpy as np
import pytest

from tests.support.cli import assert_user_error, read_csv, run
from viscompass.cli import main


def test_live_detector_mismatch(capsys, tmp_path, orb_map):
    video = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5, (320, 240))
    if not writer.isOpened():
        pytest.skip("OpenCV cannot write MJPG videos here")
    writer.write(np.full((240, 320, 3), 100, np.uint8))
    writer.release()
    code, out, err = run(capsys, "live", "--source", str(video), "--map", str(orb_map), "--detector", "akaze")
    assert_user_error(code, err, "built with orb, not akaze")


def test_live_source_does_not_exist(capsys, tmp_path, orb_map):
    code, out, err = run(capsys, "live", "--source", str(tmp_path / "none.mp4"), "--map", str(orb_map))
    assert_user_error(code, err, "none.mp4", "does not exist")
    assert out == ""


def test_live_source_not_a_video(capsys, tmp_path, orb_map):
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(np.random.default_rng(1).integers(0, 256, 2048, dtype=np.uint8).tobytes())
    code, out, err = run(capsys, "live", "--source", str(junk), "--map", str(orb_map))
    assert_user_error(code, err, "junk.mp4", "cannot open")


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


def test_live_record_with_hfov_writes_the_camera_and_refuses_both(video, tmp_path, monkeypatch, small_map_dataset, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO("30\nq\n"))
    out = tmp_path / "rec"
    assert main(["-q", "live", "--source", str(video), "--record", str(out), "--hfov", "70"]) == 0
    assert "image_width: 320" in (out / "camera.yaml").read_text()
    cam = small_map_dataset / "camera.yaml"
    code, _, err = run(capsys, "live", "--source", str(video), "--record", str(out), "--hfov", "70", "--camera", str(cam))
    assert_user_error(code, err, "--camera YAML or --hfov DEG, not both")


def test_live_web_serves_while_the_video_plays_and_refuses_a_bad_port(built_map, video, capsys, tmp_path):
    assert main(["live", "--source", str(video), "--map", str(built_map), "--web", "0"]) == 0
    captured = capsys.readouterr()
    assert "live view: http://127.0.0.1:" in captured.err and len(captured.out.strip().splitlines()) == 5
    code, _, err = run(capsys, "live", "--source", str(video), "--map", str(built_map), "--web", "70000")
    assert_user_error(code, err, "--web 70000 is not a port")
    code, _, err = run(capsys, "live", "--source", str(video), "--record", str(tmp_path / "r"), "--web")
    assert_user_error(code, err, "--web shows the compass", "--map")
