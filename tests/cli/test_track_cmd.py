"""``viscompass track`` and ``eval-track`` end to end on frames of the shipped aerial photo."""

from __future__ import annotations

import csv
import json
import math

import cv2
import numpy as np
import pytest

from tests.support.cli import assert_user_error, assert_warned, run
from tests.support.images import nadir_view
from viscompass.data import DEFAULT_AERIAL, data_path

YAWS = [12.0 * math.sin(k / 6.0) + 0.5 * k for k in range(24)]


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    photo = cv2.imread(str(data_path(DEFAULT_AERIAL)))
    root = tmp_path_factory.mktemp("seq")
    frames = root / "frames"
    frames.mkdir()
    lines = ["frame,t,yaw_deg"]
    for k, yaw in enumerate(YAWS):
        cv2.imwrite(str(frames / f"{k:05d}.png"), nadir_view(photo, yaw, dx=2.0 * k))
        lines.append(f"{k},{k / 30:.6f},{yaw:.6f}")
    (root / "truth.csv").write_text("\n".join(lines) + "\n")
    return root


def read(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_track_writes_the_design_csv_and_follows_the_truth(sequence, tmp_path, capsys):
    out = tmp_path / "track.csv"
    code, _, err = run(capsys, "track", str(sequence / "frames"), "-o", str(out), "--initial-heading", "350")
    assert code == 0, err
    rows = read(out)
    assert list(rows[0]) == ["frame", "t", "yaw_deg", "confidence", "heading_deg"] and len(rows) == len(YAWS)
    errors = [float(r["yaw_deg"]) - y for r, y in zip(rows, YAWS)]
    assert max(abs(e) for e in errors) < 0.1
    assert float(rows[5]["heading_deg"]) == pytest.approx((350 + float(rows[5]["yaw_deg"])) % 360, abs=1e-3)
    assert float(rows[1]["t"]) == pytest.approx(1 / 30, abs=1e-6)

    code, out_text, err = run(capsys, "eval-track", str(out), "--truth", str(sequence / "truth.csv"), "-o", str(tmp_path / "ev"))
    assert code == 0, err
    metrics = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert metrics["frames"] == len(YAWS) and metrics["mean_abs_deg"] < 0.05 and "mean |error|" in out_text
    assert (tmp_path / "ev" / "yaw_error.png").stat().st_size > 10_000


@pytest.mark.parametrize("method", ["affine", "phase"])
def test_baselines_run_through_the_same_command(sequence, capsys, method):
    code, out, err = run(capsys, "track", str(sequence / "frames"), "--method", method)
    assert code == 0, err
    yaws = [float(line.split(",")[2]) for line in out.splitlines()[1:]]
    assert np.max(np.abs(np.array(yaws) - YAWS)) < 0.3


def test_debug_video_has_every_frame(sequence, tmp_path, capsys):
    video = tmp_path / "debug.avi"
    code, _, err = run(capsys, "track", str(sequence / "frames"), "-o", str(tmp_path / "t.csv"), "--debug-video", str(video))
    assert code == 0, err
    capture = cv2.VideoCapture(str(video))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == len(YAWS)
    assert not list(tmp_path.glob(".*tmp*"))


def test_bad_frames_are_reported_and_the_run_goes_on(sequence, tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    for src in sorted((sequence / "frames").iterdir())[:8]:
        (frames / src.name).write_bytes(src.read_bytes())
    (frames / "00003.png").write_bytes(b"broken")
    cv2.imwrite(str(frames / "00005.png"), np.zeros((100, 100, 3), np.uint8))
    out = tmp_path / "t.csv"
    code, _, err = run(capsys, "track", str(frames), "-o", str(out))
    assert_warned(code, err, "00003.png", "cannot be decoded")
    assert_warned(code, err, "00005.png", "100x100")
    rows = read(out)
    assert len(rows) == 8 and float(rows[3]["confidence"]) == 0.0 and rows[3]["yaw_deg"] == rows[2]["yaw_deg"]
    assert float(rows[7]["yaw_deg"]) == pytest.approx(YAWS[7], abs=0.1)


def test_unusable_inputs_are_one_line_errors(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert_user_error(*run(capsys, "track", str(tmp_path / "empty"))[::2], "holds no frames")
    (tmp_path / "v.mp4").write_bytes(b"\x00" * 100)
    assert_user_error(*run(capsys, "track", str(tmp_path / "v.mp4"))[::2], "video")
    assert_user_error(*run(capsys, "track", str(tmp_path / "nope"))[::2], "does not exist")


def test_eval_track_refuses_a_non_monotonic_truth(sequence, tmp_path, capsys):
    (tmp_path / "gt.csv").write_text("frame,t,yaw_deg\n0,0,0\n1,0.5,1\n2,0.4,2\n")
    (tmp_path / "p.csv").write_text("frame,t,yaw_deg,confidence\n0,0,0,1\n1,0.1,1,1\n2,0.2,2,1\n")
    assert_user_error(
        *run(capsys, "eval-track", str(tmp_path / "p.csv"), "--truth", str(tmp_path / "gt.csv"))[::2], "does not increase", "sort"
    )


SURVEY_YAWS = [0.0, 28.0, 61.0, 90.0, 118.0]  # counter-clockwise, seconds apart: far beyond the flow


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    """DJI-style survey photos: big jumps, the gimbal yaw (clockwise from north) in the XMP."""
    from tests.support.photos import photo_jpeg

    photo = cv2.imread(str(data_path(DEFAULT_AERIAL)), cv2.IMREAD_GRAYSCALE)
    root = tmp_path_factory.mktemp("survey")
    for k, yaw in enumerate(SURVEY_YAWS):
        tags = {
            "drone-dji:GimbalYawDegree": f"{(30.0 - yaw + 180.0) % 360.0 - 180.0:+.2f}",
            "drone-dji:GimbalPitchDegree": "-90.0",
        }
        view = nadir_view(photo, yaw, dx=70.0 * k, dy=-30.0 * k)
        photo_jpeg(root / f"DJI_{k:04d}.JPG", tags, pixels=view, taken=f"2024:05:01 10:00:{6 * k:02d}")
    return root


def test_survey_photos_tracked_with_their_metadata_heading_and_truth(survey, tmp_path, capsys):
    out = tmp_path / "track.csv"
    code, _, err = run(capsys, "track", str(survey), "--sparse", "on", "--initial-heading-from-metadata", "-o", str(out))
    assert code == 0, err
    rows = read(out)
    assert [float(r["yaw_deg"]) for r in rows] == pytest.approx(SURVEY_YAWS, abs=0.5)
    assert float(rows[0]["heading_deg"]) == pytest.approx(60.0, abs=1e-3)  # 90 - compass 30
    assert min(float(r["confidence"]) for r in rows[1:]) > 0.3
    code, text, err = run(capsys, "eval-track", str(out), "--truth-from-metadata", str(survey))
    assert code == 0, err
    assert "5 (0 truth frames without a prediction" in text
    assert float(text.split("mean |error|")[1].split()[0]) < 0.5


def test_metadata_options_refuse_what_has_none(sequence, tmp_path, capsys):
    frames = str(sequence / "frames")  # PNG frames: no XMP, no EXIF
    assert_user_error(
        *run(capsys, "track", frames, "--initial-heading-from-metadata")[::2], "carries no attitude", "--initial-heading"
    )
    (tmp_path / "p.csv").write_text("frame,t,yaw_deg,confidence\n0,0,0,1\n1,0.1,1,1\n")
    code, _, err = run(capsys, "eval-track", str(tmp_path / "p.csv"), "--truth-from-metadata", frames)
    assert_user_error(code, err, "no photograph", "--truth")


def test_track_of_one_image_is_an_error_not_zero_frames(sequence, tmp_path, capsys):
    out = tmp_path / "t.csv"
    code, _, err = run(capsys, "track", str(sequence / "frames" / "00000.png"), "-o", str(out))
    assert_user_error(code, err, "is a single image", str(sequence / "frames"))
    assert not out.exists()


def test_eval_track_writes_metrics_without_matplotlib(sequence, tmp_path, capsys, monkeypatch):
    truth = sequence / "truth.csv"
    monkeypatch.setitem(__import__("sys").modules, "matplotlib", None)  # as if the [eval] extra were not installed
    code, out_text, err = run(capsys, "eval-track", str(truth), "--truth", str(truth), "-o", str(tmp_path / "ev"))
    assert code == 0, err
    assert json.loads((tmp_path / "ev" / "metrics.json").read_text())["frames"] == len(YAWS)
    assert "no yaw_error.png: the plot needs matplotlib" in err and not (tmp_path / "ev" / "yaw_error.png").exists()


def test_opencv_and_ffmpeg_logs_stay_out_of_a_clean_error(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    junk = tmp_path / "v.mp4"
    junk.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    src = str(Path(__file__).resolve().parents[2] / "src")
    env = {k: v for k, v in __import__("os").environ.items() if not k.startswith(("OPENCV_LOG", "OPENCV_FFMPEG"))}
    env["PYTHONPATH"] = src
    proc = subprocess.run([sys.executable, "-m", "viscompass.cli", "track", str(junk)], capture_output=True, text=True, env=env)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [proc.stderr.strip()] and proc.stderr.startswith("viscompass: error: cannot open video")


def test_several_sequences_on_a_cluster_write_one_track_each(sequence, tmp_path, capsys, dask_cluster):
    address, _ = dask_cluster
    alone = tmp_path / "alone.csv"
    assert run(capsys, "track", str(sequence / "frames"), "--method", "phase", "-o", str(alone))[0] == 0
    short = tmp_path / "short"
    short.mkdir()
    for name in sorted(p.name for p in (sequence / "frames").iterdir())[:6]:
        (short / name).write_bytes((sequence / "frames" / name).read_bytes())
    (tmp_path / "empty").mkdir()
    out = tmp_path / "tracks" / "{name}.csv"
    code, _, err = run(
        capsys, "track", str(sequence / "frames"), str(tmp_path / "empty"), str(short), "--method", "phase",
        "-o", str(out), "--scheduler", address,
    )  # fmt: skip
    assert code == 2 and "Traceback" not in err
    assert f"{tmp_path / 'empty'} failed:" in err and "1 of 3 sequences failed; the others were written" in err
    assert (tmp_path / "tracks" / "frames.csv").read_bytes() == alone.read_bytes()
    assert len(read(tmp_path / "tracks" / "short.csv")) == 6
    assert_user_error(*run(capsys, "track", str(short), str(sequence / "frames"))[::2], "give -o")
