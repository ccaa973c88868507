"""Bad input at the command line: every user error is one line, exit code 2, no traceback.

Covers unusable images, ``predict`` batches with a bad member, malformed dataset folders and
``index.csv``, missing or malformed camera files, damaged, foreign or mismatched map files,
and atomic writes (a failed build leaves no file, no temporary file and no changed output).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

import viscompass.absolute.mapfile as mapfile
from tests.support.cli import angle_diff_deg, assert_user_error, assert_warned, build_map_file, listing, read_csv, run
from tests.support.datasets import camera_yaml
from viscompass.absolute.calibration import ConfidenceCalibration
from viscompass.camera import CameraModel
from viscompass.errors import InvalidImageError, ViscompassError
from viscompass.images import to_gray
from viscompass.synthetic.panorama.views import render_view

# --------------------------------------------------------------------------- fixtures

CAMERA = CameraModel.from_fov(320, 240, 70.0)
QUERY_HEADINGS = (10.0, 100.0, 200.0)


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("bad_input")


@pytest.fixture(scope="module")
def queries(work: Path, panorama: np.ndarray) -> dict[float, Path]:
    """Good 320x240 query images at headings between the map's views."""
    folder = work / "queries"
    folder.mkdir()
    out = {}
    for heading in QUERY_HEADINGS:
        path = folder / f"q{int(heading):03d}.png"
        cv2.imwrite(str(path), render_view(panorama, CAMERA, math.radians(heading)))
        out[heading] = path
    return out


@pytest.fixture(scope="module")
def orb_map(work: Path, small_map_dataset: Path) -> Path:
    return build_map_file(small_map_dataset, work / "orb.vcmap", "orb")


@pytest.fixture(scope="module")
def akaze_map(work: Path, small_map_dataset: Path) -> Path:
    return build_map_file(small_map_dataset, work / "akaze.vcmap", "akaze")


@pytest.fixture(scope="module")
def bad_images(work: Path) -> dict[str, Path]:
    """Image files that cannot be used, by kind."""
    folder = work / "bad_images"
    folder.mkdir()
    rng = np.random.default_rng(0)
    paths = {
        "garbage": folder / "garbage.png",
        "empty": folder / "empty.png",
        "one_pixel": folder / "one_pixel.png",
        "black": folder / "black.png",
        "int32": folder / "int32.tif",
        "tiny": folder / "tiny.png",
    }
    paths["garbage"].write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    paths["empty"].write_bytes(b"")
    assert cv2.imwrite(str(paths["one_pixel"]), np.full((1, 1, 3), 128, np.uint8))
    assert cv2.imwrite(str(paths["black"]), np.zeros((240, 320, 3), np.uint8))
    int32 = rng.integers(0, 1_000_000, (240, 320), dtype=np.int32)
    assert cv2.imwrite(str(paths["int32"]), int32)
    check = cv2.imread(str(paths["int32"]), cv2.IMREAD_UNCHANGED)
    assert check is not None and check.dtype == np.int32  # the file really holds int32 pixels
    tiny = np.zeros((6, 8, 3), np.uint8)
    tiny[::2, ::2] = 255  # 8x6: the camera's 4:3 aspect ratio, but below the 16-pixel minimum
    assert cv2.imwrite(str(paths["tiny"]), tiny)
    return paths


def make_dataset(root: Path, source: Path, index_text: str | None, camera: bool = True, n: int = 3) -> Path:
    """A dataset folder with ``n`` images copied from ``source`` and the given ``index.csv``."""
    root.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        shutil.copyfile(source / f"{i:04d}.png", root / f"{i:04d}.png")
    if index_text is not None:
        (root / "index.csv").write_text(index_text)
    if camera:
        (root / "camera.yaml").write_text(camera_yaml(CAMERA))
    return root


GOOD_INDEX = "file,heading_deg\n0000.png,0\n0001.png,22.5\n0002.png,45\n"

# --------------------------------------------------------------------------- images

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


def test_map_build_one_pixel_image_reason(capsys, tmp_path, small_map_dataset, bad_images):
    root = make_dataset(tmp_path / "ds", small_map_dataset, None, n=2)
    shutil.copyfile(bad_images["one_pixel"], root / "dot.png")
    (root / "index.csv").write_text("file,heading_deg\n0000.png,0\ndot.png,10\n0001.png,22.5\n")
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(tmp_path / "m.vcmap"))
    assert_warned(code, err, "dot.png", "1x1 pixels", "16x16")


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


@pytest.mark.parametrize(
    "image, phrase",
    [
        (np.ones((240, 320), np.int32), "pixel type int32"),
        (np.eye(240, 320, dtype=np.bool_), "pixel type bool"),
        (np.ones((240, 320), np.int8), "pixel type int8"),
        (np.zeros((0, 320), np.uint8), "empty"),
        (np.zeros((240, 320, 2), np.uint8), "has shape"),
        (np.zeros((4, 240, 320, 3), np.uint8), "has shape"),
        (np.full((240, 320), 7, np.uint8), "blank"),
        (np.full((10, 320), 7, np.uint8), "320x10 pixels"),
        ([[1, 2], [3, 4]], "not a numpy image array"),
    ],
    ids=["int32", "bool", "int8", "zero_rows", "two_channels", "4d", "blank", "thin", "list"],
)
def test_to_gray_refuses(image, phrase):
    with pytest.raises(InvalidImageError) as info:
        to_gray(image, "frame")
    message = str(info.value)
    assert "\n" not in message
    assert phrase in message


# --------------------------------------------------------------------------- predict batch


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


# --------------------------------------------------------------------------- index.csv

INDEX_CASES = {
    "no_heading_column": ("file\n0000.png\n0001.png\n", ("missing column heading_deg",)),
    "no_file_column": ("name,heading_deg\n0000.png,0\n", ("missing column file",)),
    "non_numeric_heading": ("file,heading_deg\n0000.png,0\n0001.png,north\n", ("line 3", "heading_deg 'north' is not a number")),
    "nan_heading": ("file,heading_deg\n0000.png,nan\n", ("line 2", "not a finite number")),
    "empty_heading": ("file,heading_deg\n0000.png,0\n0001.png,\n", ("line 3", "heading_deg is empty")),
    "x_without_y": ("file,heading_deg,x,y\n0000.png,0,1.5,\n", ("line 2", "both x and y")),
    "non_numeric_x": ("file,heading_deg,x,y\n0000.png,0,one,2\n", ("line 2", "x 'one' is not a number")),
    "too_many_values": ("file,heading_deg\n0000.png,0,extra\n", ("line 2", "more values than header")),
    "empty_file_name": ("file,heading_deg\n,0\n", ("line 2", "empty file name")),
    "header_only": ("file,heading_deg\n", ("lists no images",)),
    "empty_index": ("", ("missing column",)),
    "binary_index": (None, ("cannot read",)),
}


@pytest.mark.parametrize("case", sorted(INDEX_CASES))
def test_map_build_malformed_index(case, capsys, tmp_path, small_map_dataset):
    text, phrases = INDEX_CASES[case]
    root = make_dataset(tmp_path / "ds", small_map_dataset, text)
    if text is None:
        (root / "index.csv").write_bytes(b"\xff\xfe\xfa\x00\x81 not utf-8 \xc3\x28")
    out = tmp_path / "out" / "m.vcmap"
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(out))
    assert_user_error(code, err, "index.csv", *phrases)
    assert not out.exists()


def test_map_build_goes_past_an_image_the_index_lists_but_the_folder_lacks(capsys, tmp_path, small_map_dataset):
    root = make_dataset(tmp_path / "ds", small_map_dataset, "file,heading_deg\n0000.png,0\nmissing.png,10\n")
    out = tmp_path / "out" / "m.vcmap"
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(out))
    assert_warned(code, err, "missing.png", "does not exist")
    assert out.exists() and len(mapfile.load_map(out).images) == 1


def test_map_build_without_index(capsys, tmp_path, small_map_dataset):
    root = make_dataset(tmp_path / "ds", small_map_dataset, None)
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(tmp_path / "m.vcmap"))
    assert_user_error(code, err, "has no index.csv", "file,heading_deg")


def test_map_build_dataset_is_a_file(capsys, tmp_path, small_map_dataset):
    code, _, err = run(capsys, "map", "build", str(small_map_dataset / "index.csv"), "-o", str(tmp_path / "m.vcmap"))
    assert_user_error(code, err, "is not a folder")


def test_map_build_dataset_does_not_exist(capsys, tmp_path):
    code, _, err = run(capsys, "map", "build", str(tmp_path / "nowhere"), "-o", str(tmp_path / "m.vcmap"))
    assert_user_error(code, err, "nowhere", "does not exist")


def test_predict_malformed_index(capsys, tmp_path, orb_map, small_map_dataset):
    root = make_dataset(tmp_path / "ds", small_map_dataset, "file,heading_deg\n0000.png,0\n0001.png,abc\n")
    code, out, err = run(capsys, "predict", str(root), "--map", str(orb_map))
    assert_user_error(code, err, "line 3", "not a number")
    assert out == ""


def test_map_append_malformed_index(capsys, tmp_path, orb_map, small_map_dataset):
    base = tmp_path / "base.vcmap"
    shutil.copyfile(orb_map, base)
    before = base.read_bytes()
    root = make_dataset(tmp_path / "ds", small_map_dataset, "file\n0000.png\n")
    code, _, err = run(capsys, "map", "append", str(base), str(root))
    assert_user_error(code, err, "missing column heading_deg")
    assert base.read_bytes() == before


# --------------------------------------------------------------------------- camera


def test_map_build_without_camera(capsys, tmp_path, small_map_dataset):
    root = make_dataset(tmp_path / "ds", small_map_dataset, GOOD_INDEX, camera=False)
    out = tmp_path / "m.vcmap"
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(out))
    assert_user_error(code, err, "no camera model", "--camera", "--hfov")
    assert not out.exists()


def test_map_build_with_hfov_instead_of_camera(capsys, tmp_path, small_map_dataset):
    """Control: --hfov alone is enough when there is no camera.yaml."""
    root = make_dataset(tmp_path / "ds", small_map_dataset, GOOD_INDEX, camera=False)
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(tmp_path / "m.vcmap"), "--hfov", "70")
    assert code == 0, err


CAMERA_CASES = {
    "bad_yaml": ("image_width: 320\ncamera_matrix: {data: [1, 2\n  rows: 3\n", ("not valid YAML",)),
    "tab_yaml": ("image_width: 320\n\timage_height: 240\n", ("not valid YAML",)),
    "not_a_mapping": ("- 1\n- 2\n", ("expected a camera_info mapping",)),
    "empty_yaml": ("", ("expected a camera_info mapping",)),
    "matrix_not_numbers": (
        camera_yaml(CAMERA).replace("data: [" + ", ".join(f"{v:.6f}" for v in CAMERA.matrix), "data: [a, b, c, d, e, f, g, h, i"),
        ("camera_matrix",),
    ),
}


@pytest.mark.parametrize("case", sorted(CAMERA_CASES))
def test_map_build_malformed_camera_yaml(case, capsys, tmp_path, small_map_dataset):
    text, phrases = CAMERA_CASES[case]
    root = make_dataset(tmp_path / "ds", small_map_dataset, GOOD_INDEX, camera=False)
    (root / "camera.yaml").write_text(text)
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(tmp_path / "m.vcmap"))
    assert_user_error(code, err, "camera.yaml", *phrases)


def test_map_build_camera_option_missing_file(capsys, tmp_path, small_map_dataset):
    missing = tmp_path / "nocam.yaml"
    code, _, err = run(capsys, "map", "build", str(small_map_dataset), "-o", str(tmp_path / "m.vcmap"), "--camera", str(missing))
    assert_user_error(code, err, "nocam.yaml", "does not exist")


def test_predict_camera_option_missing_file(capsys, tmp_path, orb_map, queries):
    missing = tmp_path / "nocam.yaml"
    code, out, err = run(capsys, "predict", str(queries[10.0]), "--map", str(orb_map), "--camera", str(missing))
    assert_user_error(code, err, "nocam.yaml", "does not exist")
    assert out == ""


def test_map_build_camera_option_malformed(capsys, tmp_path, small_map_dataset):
    cam = tmp_path / "cam.yaml"
    cam.write_text("camera_matrix: [unclosed\n")
    code, _, err = run(capsys, "map", "build", str(small_map_dataset), "-o", str(tmp_path / "m.vcmap"), "--camera", str(cam))
    assert_user_error(code, err, "cam.yaml", "not valid YAML")


# --------------------------------------------------------------------------- map files


def test_map_info_nonexistent_map(capsys, tmp_path):
    code, out, err = run(capsys, "map", "info", str(tmp_path / "none.vcmap"))
    assert_user_error(code, err, "none.vcmap", "does not exist")
    assert out == ""


def test_predict_nonexistent_map(capsys, tmp_path, queries):
    code, out, err = run(capsys, "predict", str(queries[10.0]), "--map", str(tmp_path / "none.vcmap"))
    assert_user_error(code, err, "none.vcmap", "does not exist")
    assert out == ""


def test_map_info_text_file(capsys, tmp_path):
    path = tmp_path / "notes.vcmap"
    path.write_text("this is a plain text file, not a map\n" * 3)
    code, _, err = run(capsys, "map", "info", str(path))
    assert_user_error(code, err, "notes.vcmap", "not a viscompass map")


def test_map_info_tiny_file(capsys, tmp_path):
    path = tmp_path / "tiny.vcmap"
    path.write_bytes(b"abc")
    code, _, err = run(capsys, "map", "info", str(path))
    assert_user_error(code, err, "tiny.vcmap", "too short")


def test_map_info_foreign_safetensors(capsys, tmp_path):
    from safetensors.numpy import save

    path = tmp_path / "model.safetensors"
    path.write_bytes(save({"weight": np.zeros((2, 2), np.float32)}))
    code, _, err = run(capsys, "map", "info", str(path))
    assert_user_error(code, err, "model.safetensors", "not a viscompass map")


def test_map_info_truncated_map(capsys, tmp_path, orb_map):
    data = orb_map.read_bytes()
    path = tmp_path / "half.vcmap"
    path.write_bytes(data[: len(data) // 2])
    code, _, err = run(capsys, "map", "info", str(path))
    assert_user_error(code, err, "half.vcmap", "truncated")


def test_map_info_truncated_header(capsys, tmp_path, orb_map):
    data = orb_map.read_bytes()
    path = tmp_path / "head.vcmap"
    path.write_bytes(data[:100])
    code, _, err = run(capsys, "map", "info", str(path))
    assert_user_error(code, err, "head.vcmap", "truncated")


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


def test_map_info_edited_metadata(capsys, tmp_path, orb_map):
    """A same-length edit of the JSON metadata (a heading's digit) fails the integrity check."""
    data = orb_map.read_bytes()
    target = b'\\"heading_deg\\": 22.5'
    assert target in data
    path = tmp_path / "edited.vcmap"
    path.write_bytes(data.replace(target, b'\\"heading_deg\\": 92.5', 1))
    code, _, err = run(capsys, "map", "info", str(path))
    assert_user_error(code, err, "edited.vcmap", "integrity check")


def test_map_from_future_format_version(capsys, tmp_path, orb_map, monkeypatch):
    fmap = mapfile.load_map(orb_map)
    path = tmp_path / "future.vcmap"
    with monkeypatch.context() as patch:
        patch.setattr(mapfile, "FORMAT_VERSION", 99)
        mapfile.save_map(fmap, path)
    assert mapfile.FORMAT_VERSION == 2
    code, _, err = run(capsys, "map", "info", str(path))
    message = assert_user_error(code, err, "future.vcmap", "format 99", "upgrade viscompass")
    assert "(2)" in message


def test_map_info_subprocess_truncated_no_traceback(tmp_path, orb_map):
    data = orb_map.read_bytes()
    path = tmp_path / "half.vcmap"
    path.write_bytes(data[: len(data) // 2])
    proc = subprocess.run(
        [sys.executable, "-m", "viscompass.cli", "map", "info", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("viscompass: error: ") and "truncated" in lines[0]
    assert proc.stdout == ""


def test_predict_detector_mismatch(capsys, orb_map, queries):
    code, out, err = run(capsys, "predict", str(queries[10.0]), "--map", str(orb_map), "--detector", "sift")
    assert_user_error(code, err, "built with orb, not sift")
    assert out == ""


def test_live_detector_mismatch(capsys, tmp_path, orb_map):
    video = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5, (320, 240))
    if not writer.isOpened():
        pytest.skip("OpenCV cannot write MJPG videos here")
    writer.write(np.full((240, 320, 3), 100, np.uint8))
    writer.release()
    code, out, err = run(capsys, "live", "--source", str(video), "--map", str(orb_map), "--detector", "akaze")
    assert_user_error(code, err, "built with orb, not akaze")


def test_map_merge_orb_with_akaze(capsys, tmp_path, orb_map, akaze_map):
    out = tmp_path / "merged.vcmap"
    code, _, err = run(capsys, "map", "merge", str(orb_map), str(akaze_map), "-o", str(out))
    assert_user_error(code, err, "cannot merge", "orb", "akaze")
    assert not out.exists()
    assert listing(tmp_path) == []


def test_map_merge_with_a_damaged_map(capsys, tmp_path, orb_map):
    bad = tmp_path / "bad.vcmap"
    bad.write_text("garbage")
    out = tmp_path / "merged.vcmap"
    code, _, err = run(capsys, "map", "merge", str(orb_map), str(bad), "-o", str(out))
    assert_user_error(code, err, "bad.vcmap")
    assert not out.exists()


def test_map_append_with_text_map(capsys, tmp_path, small_map_dataset):
    bad = tmp_path / "bad.vcmap"
    bad.write_text("not a map at all, just some words")
    code, _, err = run(capsys, "map", "append", str(bad), str(small_map_dataset))
    assert_user_error(code, err, "bad.vcmap", "not a viscompass map")
    assert bad.read_text() == "not a map at all, just some words"


def test_map_info_on_a_folder(capsys, tmp_path):
    (tmp_path / "dir.vcmap").mkdir()
    code, _, err = run(capsys, "map", "info", str(tmp_path / "dir.vcmap"))
    assert_user_error(code, err, "dir.vcmap")


def test_map_info_on_a_folder_says_folder(capsys, tmp_path):
    (tmp_path / "dir.vcmap").mkdir()
    code, _, err = run(capsys, "map", "info", str(tmp_path / "dir.vcmap"))
    message = assert_user_error(code, err, "dir.vcmap").replace(str(tmp_path), "<tmp>")
    assert "folder" in message or "directory" in message or "not a file" in message
    assert "does not exist" not in message


# --------------------------------------------------------------------------- live sources


def test_live_source_does_not_exist(capsys, tmp_path, orb_map):
    code, out, err = run(capsys, "live", "--source", str(tmp_path / "none.mp4"), "--map", str(orb_map))
    assert_user_error(code, err, "none.mp4", "does not exist")
    assert out == ""


def test_live_source_not_a_video(capsys, tmp_path, orb_map):
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(np.random.default_rng(1).integers(0, 256, 2048, dtype=np.uint8).tobytes())
    code, out, err = run(capsys, "live", "--source", str(junk), "--map", str(orb_map))
    assert_user_error(code, err, "junk.mp4", "cannot open")


# --------------------------------------------------------------------------- atomic writes


def _dataset_of_bad_images(root: Path, bad_images: dict[str, Path]) -> Path:
    root.mkdir(parents=True)
    lines = ["file,heading_deg"]
    for i, kind in enumerate(("garbage", "empty", "one_pixel", "tiny", "black", "int32")):
        name = f"{i:04d}{bad_images[kind].suffix}"
        shutil.copyfile(bad_images[kind], root / name)
        lines.append(f"{name},{i * 30}")
    (root / "index.csv").write_text("\n".join(lines) + "\n")
    (root / "camera.yaml").write_text(camera_yaml(CAMERA))
    return root


def test_map_build_all_images_bad_writes_nothing(capsys, tmp_path, bad_images):
    root = _dataset_of_bad_images(tmp_path / "ds", bad_images)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(out_dir / "m.vcmap"))
    assert_user_error(code, err, "no usable map image")
    assert err.count("viscompass: warning: skipping") == 6
    assert listing(out_dir) == []


def test_map_build_failed_rebuild_keeps_existing_map(capsys, tmp_path, orb_map, bad_images):
    root = _dataset_of_bad_images(tmp_path / "ds", bad_images)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    target = out_dir / "m.vcmap"
    shutil.copyfile(orb_map, target)
    before = target.read_bytes()
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(target))
    assert_user_error(code, err, "no usable map image")
    assert target.read_bytes() == before
    assert listing(out_dir) == ["m.vcmap"]


def test_map_build_some_images_bad_writes_map_and_exits_2(capsys, tmp_path, small_map_dataset, bad_images):
    root = make_dataset(tmp_path / "ds", small_map_dataset, None, n=4)
    shutil.copyfile(bad_images["garbage"], root / "bad.png")
    (root / "index.csv").write_text("file,heading_deg\n0000.png,0\nbad.png,10\n0001.png,22.5\n0002.png,45\n0003.png,67.5\n")
    out = tmp_path / "out" / "m.vcmap"
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(out))
    assert code == 2 and "Traceback" not in err
    assert "viscompass: warning: skipping bad.png" in err and "cannot be decoded" in err
    assert mapfile.load_map(out).summary()["images"] == 4
    assert listing(out.parent) == ["m.vcmap"]


def test_write_failure_midway_leaves_no_temp_and_keeps_old_map(capsys, tmp_path, orb_map, small_map_dataset, monkeypatch):
    """A write that fails after the temporary file was opened (disk full at fsync)."""
    import viscompass.atomic as atomic

    target = tmp_path / "m.vcmap"
    shutil.copyfile(orb_map, target)
    before = target.read_bytes()

    def disk_full(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", disk_full)
    with pytest.raises(ViscompassError, match="cannot write .*m.vcmap: No space left"):
        mapfile.save_map(mapfile.load_map(orb_map), target)
    assert target.read_bytes() == before
    assert listing(tmp_path) == ["m.vcmap"]


def test_cli_write_failure_is_a_user_error(capsys, tmp_path, orb_map, small_map_dataset, monkeypatch):
    import viscompass.atomic as atomic

    target = tmp_path / "m.vcmap"
    shutil.copyfile(orb_map, target)
    before = target.read_bytes()

    def disk_full(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", disk_full)
    try:
        code, _, err = run(capsys, "map", "build", str(small_map_dataset), "-o", str(target))
    finally:
        assert target.read_bytes() == before
        assert listing(tmp_path) == ["m.vcmap"]
    assert_user_error(code, err, "m.vcmap", "No space left")


def test_map_build_output_is_a_folder(capsys, tmp_path, small_map_dataset):
    out = tmp_path / "out"
    out.mkdir()
    try:
        code, _, err = run(capsys, "map", "build", str(small_map_dataset), "-o", str(out))
    finally:
        assert listing(tmp_path) == ["out"]  # no temporary file left beside it
        assert listing(out) == []
    message = assert_user_error(code, err, str(out))
    assert ".tmp" not in message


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


# --------------------------------------------------------------------------- review fixes
def test_map_build_param_that_is_an_option_of_its_own(capsys, tmp_path, small_map_dataset):
    out = tmp_path / "p.vcmap"
    code, _, err = run(capsys, "map", "build", str(small_map_dataset), "-o", str(out), "--param", "max_features=5")
    assert_user_error(code, err, "max_features", "use --features")
    code, _, err = run(capsys, "map", "build", str(small_map_dataset), "-o", str(out), "--param", "n_levels=2.5")
    assert_user_error(code, err, "n_levels", "whole number")
    assert not out.exists()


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


def test_map_append_says_the_calibration_is_dropped(capsys, tmp_path, orb_map, small_map_dataset):
    fmap = mapfile.load_map(orb_map)
    calibrated = tmp_path / "cal.vcmap"
    mapfile.save_map(
        dataclasses.replace(fmap, calibration={"default": ConfidenceCalibration((0.0, 1.0), (0.0, 1.0), 45.0, 10).to_dict()}),
        calibrated,
    )
    code, _, err = run(capsys, "map", "append", str(calibrated), str(small_map_dataset), "-o", str(tmp_path / "more.vcmap"))
    assert code == 0 and "calibration" in err and "rerun eval --calibrate" in err
    assert mapfile.load_map(tmp_path / "more.vcmap").calibration == {}


def test_a_calibration_that_does_not_invert_at_the_edges_gives_a_usable_map(capsys, tmp_path, small_map_dataset, queries):
    """Rational-polynomial coefficients whose undistortion fails at the corners: those features
    are dropped, the map loads and predicts."""
    k = ", ".join(f"{v:.6f}" for v in np.asarray(CAMERA.camera_matrix).ravel())
    yaml = (
        f"image_width: {CAMERA.width}\nimage_height: {CAMERA.height}\ncamera_name: weird\n"
        f"camera_matrix:\n  rows: 3\n  cols: 3\n  data: [{k}]\ndistortion_model: rational_polynomial\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 8\n  data: [0, 0, 0, 0, 0, 5, 0, 0]\n"
    )
    weird = tmp_path / "weird.yaml"
    weird.write_text(yaml)
    out = tmp_path / "weird.vcmap"
    code, _, err = run(capsys, "map", "build", str(small_map_dataset), "-o", str(out), "--camera", str(weird))
    assert code == 0, err
    fmap = mapfile.load_map(out)  # all bearings finite, or the loader would refuse it
    assert len(fmap) > 100  # about half the image does not invert with k6 = 5
    code, stdout, err = run(capsys, "predict", str(queries[10.0]), "--map", str(out), "--camera", str(weird))
    assert code == 0 and "RuntimeWarning" not in err and stdout.splitlines()[1].split(",")[1] != ""
