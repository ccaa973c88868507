"""``viscompass predict`` on rendered data (design CSV, details, debug images, cameras, mounts)
and its bad input: unusable images, batches with a bad member, damaged maps, outputs."""

from __future__ import annotations

import csv
import io
import math
import os
import shutil
import signal
import subprocess
import sys

import cv2
import numpy as np
import pytest

from tests.support.cli import (
    BETWEEN,
    CAMERA,
    angle_diff_deg,
    assert_user_error,
    assert_warned,
    listing,
    make_dataset,
    read_csv,
    run,
)
from tests.support.datasets import camera_yaml, write_dataset
from viscompass.camera import CameraModel
from viscompass.cli import main
from viscompass.synthetic.panorama import render_view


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


def test_predict_uses_the_folder_camera_of_another_robot(built_map, panorama, tmp_path, capsys):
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


IMAGE_CASES = {
    "garbage": ("cannot be decoded",),
    "empty": ("empty file",),
    "tiny": ("8x6 pixels", "16x16"),
    "black": ("blank", "every pixel is 0"),
    "int32": ("pixel type int32",),
}


@pytest.mark.parametrize("kind", sorted(IMAGE_CASES))
def test_predict_single_bad_image(kind, capsys, tmp_path, orb_map, bad_images):
    path = bad_images[kind]
    out_csv = tmp_path / "out.csv"
    code, _, err = run(capsys, "predict", str(path), "--map", str(orb_map), "-o", str(out_csv))
    assert_warned(code, err, path.name, *IMAGE_CASES[kind])
    rows = read_csv(out_csv)
    assert len(rows) == 1
    assert rows[0]["file"] == str(path)
    assert rows[0]["heading_deg"] == ""
    assert float(rows[0]["confidence"]) == 0.0
    assert int(rows[0]["matches"]) == 0


def test_predict_one_pixel_image(capsys, tmp_path, orb_map, bad_images):
    path = bad_images["one_pixel"]
    out_csv = tmp_path / "out.csv"
    code, _, err = run(capsys, "predict", str(path), "--map", str(orb_map), "-o", str(out_csv))
    assert_warned(code, err, path.name, "1x1 pixels", "16x16")


def test_predict_folder_input_without_index_is_an_error(capsys, tmp_path, orb_map):
    folder = tmp_path / "a_folder.png"
    folder.mkdir()
    code, out, err = run(capsys, "predict", str(folder), "--map", str(orb_map))
    assert_user_error(code, err, "a_folder.png", "is a folder without index.csv")
    assert out == ""


def test_predict_nonexistent_image_is_a_bad_item_of_the_batch(capsys, tmp_path, orb_map, queries):
    missing = tmp_path / "nope.png"
    code, out, err = run(capsys, "predict", str(missing), str(queries[10.0]), "--map", str(orb_map))
    assert_warned(code, err, "nope.png", "does not exist")
    rows = out.strip().splitlines()
    assert len(rows) == 3 and rows[1].startswith(str(missing) + ",,") and rows[2].split(",")[1] != ""  # the other answered


def test_predict_image_of_other_aspect_ratio(capsys, tmp_path, orb_map, panorama):
    square = tmp_path / "square.png"
    cv2.imwrite(str(square), render_view(panorama, CameraModel.from_fov(240, 240, 70.0), 0.0))
    code, _, err = run(capsys, "predict", str(square), "--map", str(orb_map))
    assert_warned(code, err, "square.png", "240x240", "does not match the camera calibration")


def test_predict_accepts_16_bit_image(capsys, tmp_path, orb_map, panorama):
    """Control: 16-bit images are supported (converted to 8 bit), so they must not be refused."""
    path = tmp_path / "deep.png"
    view = render_view(panorama, CAMERA, math.radians(100.0)).astype(np.uint16) * 257
    assert cv2.imwrite(str(path), view)
    code, out, err = run(capsys, "predict", str(path), "--map", str(orb_map))
    assert code == 0, err
    row = list(csv.DictReader(out.splitlines()))[0]
    assert angle_diff_deg(float(row["heading_deg"]), 100.0) < 10.0


def test_predict_batch_keeps_going_past_a_bad_image(capsys, tmp_path, orb_map, queries, bad_images):
    first, last = queries[10.0], queries[200.0]
    bad = bad_images["garbage"]
    out_csv = tmp_path / "out.csv"
    code, out, err = run(capsys, "predict", str(first), str(bad), str(last), "--map", str(orb_map), "-o", str(out_csv))
    assert_warned(code, err, bad.name, "cannot be decoded")
    assert "1 of 3 inputs" in err
    assert out == ""
    rows = read_csv(out_csv)
    assert [r["file"] for r in rows] == [str(first), str(bad), str(last)]
    assert rows[1]["heading_deg"] == ""
    assert float(rows[1]["confidence"]) == 0.0
    assert rows[1]["matches"] == "0"
    for row, truth in ((rows[0], 10.0), (rows[2], 200.0)):
        assert row["heading_deg"] != ""
        assert angle_diff_deg(float(row["heading_deg"]), truth) < 10.0
        assert float(row["confidence"]) > 0.0
        assert int(row["matches"]) > 0


def test_predict_batch_to_stdout_with_several_bad_images(capsys, orb_map, queries, bad_images):
    inputs = [queries[10.0], bad_images["empty"], queries[100.0], bad_images["black"]]
    code, out, err = run(capsys, "predict", *map(str, inputs), "--map", str(orb_map))
    assert_warned(code, err, "empty.png", "empty file")
    assert_warned(code, err, "black.png", "blank")
    assert "2 of 4 inputs" in err
    rows = list(csv.DictReader(out.splitlines()))
    assert [r["heading_deg"] == "" for r in rows] == [False, True, False, True]


def test_predict_subprocess_bad_image_no_traceback(tmp_path, orb_map, queries, bad_images):
    out_csv = tmp_path / "out.csv"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "viscompass.cli",
            "-q",
            "predict",
            str(queries[10.0]),
            str(bad_images["int32"]),
            "--map",
            str(orb_map),
            "-o",
            str(out_csv),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "int32.tif" in proc.stderr and "pixel type int32" in proc.stderr
    assert len(read_csv(out_csv)) == 2


def test_predict_dataset_folder_with_a_bad_image(capsys, tmp_path, orb_map, small_map_dataset, bad_images):
    root = make_dataset(tmp_path / "ds", small_map_dataset, None, n=2)
    shutil.copyfile(bad_images["garbage"], root / "bad.png")
    (root / "index.csv").write_text("file\n0000.png\nbad.png\n0001.png\n")
    code, out, err = run(capsys, "predict", str(root), "--map", str(orb_map))
    assert_warned(code, err, "bad.png", "cannot be decoded")
    rows = list(csv.DictReader(out.splitlines()))
    assert [r["file"] for r in rows] == ["0000.png", "bad.png", "0001.png"]
    assert [r["heading_deg"] == "" for r in rows] == [False, True, False]


def test_predict_folder_without_index(capsys, tmp_path, orb_map):
    (tmp_path / "empty_folder").mkdir()
    code, _, err = run(capsys, "predict", str(tmp_path / "empty_folder"), "--map", str(orb_map))
    assert_user_error(code, err, "without index.csv")


def test_predict_malformed_index(capsys, tmp_path, orb_map, small_map_dataset):
    root = make_dataset(tmp_path / "ds", small_map_dataset, "file,heading_deg\n0000.png,0\n0001.png,abc\n")
    code, out, err = run(capsys, "predict", str(root), "--map", str(orb_map))
    assert_user_error(code, err, "line 3", "not a number")
    assert out == ""


def test_predict_camera_option_missing_file(capsys, tmp_path, orb_map, queries):
    missing = tmp_path / "nocam.yaml"
    code, out, err = run(capsys, "predict", str(queries[10.0]), "--map", str(orb_map), "--camera", str(missing))
    assert_user_error(code, err, "nocam.yaml", "does not exist")
    assert out == ""


def test_predict_nonexistent_map(capsys, tmp_path, queries):
    code, out, err = run(capsys, "predict", str(queries[10.0]), "--map", str(tmp_path / "none.vcmap"))
    assert_user_error(code, err, "none.vcmap", "does not exist")
    assert out == ""


def test_predict_map_with_flipped_byte(capsys, tmp_path, orb_map, queries):
    data = bytearray(orb_map.read_bytes())
    data[-200] ^= 0xFF  # inside the array data, past the JSON header
    (header_len,) = np.frombuffer(bytes(data[:8]), "<u8")
    assert len(data) - 200 > 8 + int(header_len)
    path = tmp_path / "flipped.vcmap"
    path.write_bytes(bytes(data))
    code, out, err = run(capsys, "predict", str(queries[10.0]), "--map", str(path))
    assert_user_error(code, err, "flipped.vcmap", "integrity check")
    assert out == ""


def test_predict_detector_mismatch(capsys, orb_map, queries):
    code, out, err = run(capsys, "predict", str(queries[10.0]), "--map", str(orb_map), "--detector", "sift")
    assert_user_error(code, err, "built with orb, not sift")
    assert out == ""


def test_predict_output_is_a_folder(capsys, tmp_path, orb_map, queries):
    out = tmp_path / "out"
    out.mkdir()
    try:
        code, _, err = run(capsys, "predict", str(queries[10.0]), "--map", str(orb_map), "-o", str(out))
    finally:
        assert listing(tmp_path) == ["out"]
    message = assert_user_error(code, err, str(out))
    assert ".tmp" not in message


def test_predict_failed_run_keeps_existing_csv(capsys, tmp_path, queries):
    """A predict that cannot start (no map) leaves an existing CSV untouched."""
    out_csv = tmp_path / "out.csv"
    out_csv.write_text("file,heading_deg,confidence,matches\nold.png,1.0,0.5,10\n")
    code, _, err = run(capsys, "predict", str(queries[10.0]), "--map", str(tmp_path / "none.vcmap"), "-o", str(out_csv))
    assert_user_error(code, err, "does not exist")
    assert out_csv.read_text() == "file,heading_deg,confidence,matches\nold.png,1.0,0.5,10\n"
    assert listing(tmp_path) == ["out.csv"]


def test_predict_goes_on_when_a_debug_image_cannot_be_written(capsys, tmp_path, orb_map, queries):
    debug = tmp_path / "dbg"
    (debug / f"{queries[10.0].stem}.png").mkdir(parents=True)  # a folder where the debug image should go
    out = tmp_path / "p.csv"
    code, _, err = run(
        capsys,
        "predict",
        str(queries[10.0]),
        str(queries[100.0]),
        "--map",
        str(orb_map),
        "-o",
        str(out),
        "--debug-dir",
        str(debug),
    )
    assert_warned(code, err, queries[10.0].name, "no debug image")
    rows = read_csv(out)
    assert len(rows) == 2 and all(r["heading_deg"] for r in rows)  # both predicted
    assert (debug / f"{queries[100.0].stem}.png").is_file()


def test_predict_interrupted_keeps_the_finished_rows(built_map, between_dataset, tmp_path, capsys, monkeypatch):
    from viscompass.cli.common import CliContext

    def interrupt_after_two(self, items, desc, total):
        for k, item in enumerate(items):
            if k == 2:
                raise KeyboardInterrupt
            yield item

    monkeypatch.setattr(CliContext, "progress_fn", interrupt_after_two)
    out = tmp_path / "pred.csv"
    code, _, err = run(capsys, "predict", "--map", str(built_map), str(between_dataset), "-o", str(out))
    assert code == 130 and "Traceback" not in err
    assert err.splitlines()[-1] == "viscompass: interrupted"
    assert f"wrote the 2 finished rows of {len(BETWEEN)} inputs to {out}; to continue" in err
    rows = read_csv(out)
    assert list(rows[0]) == ["file", "heading_deg", "confidence", "matches"]
    assert [r["file"] for r in rows] == ["0000.png", "0001.png"]
    assert listing(tmp_path) == ["pred.csv"]


def test_predict_takes_the_attitude_of_image_files_and_of_a_folders_rows(built_map, panorama, small_camera, tmp_path, capsys):
    from viscompass.synthetic.panorama import ViewJitter

    headings = BETWEEN[:4]
    images = [render_view(panorama, small_camera, math.radians(h), ViewJitter(pitch_deg=10.0, roll_deg=8.0)) for h in headings]
    folder = write_dataset(tmp_path / "tilted", images, headings)
    assert main(["-q", "predict", "--map", str(built_map), *(str(folder / f"{i:04d}.png") for i in range(4))]) == 0
    untold = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    files = [str(folder / f"{i:04d}.png") for i in range(4)]
    assert main(["-q", "predict", "--map", str(built_map), *files, "--attitude", "10,8"]) == 0
    told = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    index = folder / "index.csv"
    lines = index.read_text().splitlines()
    index.write_text("\n".join([lines[0] + ",pitch_deg,roll_deg"] + [line + ",10,8" for line in lines[1:]]) + "\n")
    assert main(["-q", "predict", "--map", str(built_map), str(folder)]) == 0
    columns = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))

    def errors(rows):
        return [abs(angle_diff_deg(float(r["heading_deg"]), h)) for r, h in zip(rows, headings)]

    assert max(errors(told)) < 0.5 and errors(columns) == pytest.approx(errors(told), abs=1e-9)
    assert np.median(errors(untold)) > np.median(errors(told))


@pytest.mark.parametrize("value", ["10", "10,2,3", "91,0", "0,200", "a,b"])
def test_predict_refuses_an_impossible_attitude(built_map, between_dataset, value, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["predict", "--map", str(built_map), str(between_dataset / "0000.png"), "--attitude", value])
    assert stop.value.code == 2 and "--attitude" in capsys.readouterr().err


def test_ctrl_c_during_predict_on_workers_writes_the_finished_tasks_rows(tmp_path, orb_map, queries):
    """A real Ctrl-C (SIGINT to the process group: the command and its local Dask worker) once
    the first task of 200 rows is back: those rows are written, exit 130."""
    pytest.importorskip("distributed")
    inputs = [str(queries[h]) for h in sorted(queries)] * 200  # 3 tasks of 200 images at least
    out = tmp_path / "pred.csv"
    for _attempt in range(3):  # on a starved machine the run may end before this test reads its first line
        out.unlink(missing_ok=True)
        finished_first = False
        proc = subprocess.Popen(
            [sys.executable, "-m", "viscompass.cli", "predict", "--map", str(orb_map), *inputs[:600], "-o", str(out),
             "--workers", "1"],
            stderr=subprocess.PIPE, text=True, start_new_session=True,
        )  # fmt: skip
        try:
            assert proc.stderr is not None
            for line in proc.stderr:
                if line.startswith("predict: "):  # the first task's rows are counted
                    finished_first = proc.poll() is not None
                    if not finished_first:
                        os.killpg(proc.pid, signal.SIGINT)
                    break
            err = line + proc.stderr.read()
            code = proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        if not finished_first:
            break
    assert code == 130 and "Traceback" not in err, err
    assert err.splitlines()[-1] == "viscompass: interrupted"
    rows = read_csv(out)
    assert len(rows) in (200, 400) and f"wrote the {len(rows)} finished rows of 600 inputs to {out}; to continue" in err
    assert [r["file"] for r in rows] == inputs[: len(rows)]
    assert listing(tmp_path) == ["pred.csv"]
