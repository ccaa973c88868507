"""``viscompass map build/append/info/merge`` on rendered data, and its bad input: every user
error is one line, exit code 2, no traceback.

Covers the folder camera and compaction, info as text and JSON, append and merge, malformed
dataset folders and ``index.csv``, missing or malformed camera files, damaged, foreign or
mismatched map files, and atomic writes (a failed build leaves no file, no temporary file and
no changed output).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import viscompass.absolute.mapfile as mapfile
from tests.support.cli import BETWEEN, CAMERA, GOOD_INDEX, assert_user_error, assert_warned, listing, make_dataset, run
from tests.support.datasets import camera_yaml
from viscompass.absolute import ConfidenceCalibration, load_map
from viscompass.cli import main

# --------------------------------------------------------------------------- fixtures


# --------------------------------------------------------------------------- images


def test_map_build_one_pixel_image_reason(capsys, tmp_path, small_map_dataset, bad_images):
    root = make_dataset(tmp_path / "ds", small_map_dataset, None, n=2)
    shutil.copyfile(bad_images["one_pixel"], root / "dot.png")
    (root / "index.csv").write_text("file,heading_deg\n0000.png,0\ndot.png,10\n0001.png,22.5\n")
    code, _, err = run(capsys, "map", "build", str(root), "-o", str(tmp_path / "m.vcmap"))
    assert_warned(code, err, "dot.png", "1x1 pixels", "16x16")


# --------------------------------------------------------------------------- predict batch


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


def test_map_merge_orb_with_akaze(capsys, tmp_path, orb_map, akaze_map):
    out = tmp_path / "merged.vcmap"
    code, _, err = run(capsys, "map", "merge", str(orb_map), str(akaze_map), "-o", str(out))
    assert_user_error(code, err, "cannot merge", "orb", "akaze")
    assert not out.exists()
    assert listing(tmp_path) == []


def test_map_merge_of_other_detectors_fails_before_warning_about_the_calibration(capsys, tmp_path, orb_map, akaze_map):
    calibrated = tmp_path / "calibrated.vcmap"
    calibration = {"default": ConfidenceCalibration((0.0, 1.0), (0.0, 1.0), 45.0, 10).to_dict()}
    mapfile.save_map(dataclasses.replace(load_map(orb_map), calibration=calibration), calibrated)
    code, _, err = run(capsys, "map", "merge", str(calibrated), str(akaze_map), "-o", str(tmp_path / "merged.vcmap"))
    assert_user_error(code, err, "cannot merge", "orb", "akaze")
    assert "warning" not in err  # the calibration warning only for a merge that happens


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


# --------------------------------------------------------------------------- review fixes
def test_map_build_param_that_is_an_option_of_its_own(capsys, tmp_path, small_map_dataset):
    out = tmp_path / "p.vcmap"
    code, _, err = run(capsys, "map", "build", str(small_map_dataset), "-o", str(out), "--param", "max_features=5")
    assert_user_error(code, err, "max_features", "use --features")
    code, _, err = run(capsys, "map", "build", str(small_map_dataset), "-o", str(out), "--param", "n_levels=2.5")
    assert_user_error(code, err, "n_levels", "whole number")
    assert not out.exists()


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


def test_keygen_and_sign_make_a_map_that_a_keyed_machine_loads(capsys, tmp_path, orb_map, monkeypatch):
    key = tmp_path / "team.key"
    assert run(capsys, "map", "keygen", str(key))[0] == 0
    signed = tmp_path / "signed.vcmap"
    assert run(capsys, "map", "sign", str(orb_map), "--key", str(key), "-o", str(signed))[0] == 0
    monkeypatch.setenv("VISCOMPASS_MAP_KEY", str(key))
    assert run(capsys, "map", "info", str(signed))[0] == 0
    code, _, err = run(capsys, "map", "info", str(orb_map))
    assert_user_error(code, err, "is not signed", "viscompass map sign")


def test_sign_without_a_key(capsys, orb_map, monkeypatch):
    monkeypatch.delenv("VISCOMPASS_MAP_KEY", raising=False)
    code, _, err = run(capsys, "map", "sign", str(orb_map))
    assert_user_error(code, err, "no key to sign with", "map keygen")
