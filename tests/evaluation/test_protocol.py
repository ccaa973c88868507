"""``viscompass.evaluation.protocol``: the evaluation over two dataset folders, without the CLI."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace

import cv2
import numpy as np
import pytest

from tests.support.datasets import write_dataset
from viscompass.errors import ViscompassError
from viscompass.evaluation import EvalOptions, evaluate_folders
from viscompass.synthetic.panorama import render_view

OPTIONS = EvalOptions(detectors=("orb",), estimators=("default",), features=300)


@pytest.fixture(scope="module")
def views6(tmp_path_factory, panorama, small_camera):
    """Six views at known headings, the last one black (unusable: one warning); no camera.yaml."""
    headings = [10.0, 70.0, 130.0, 200.0, 260.0, 320.0]
    images = [render_view(panorama, small_camera, math.radians(h)) for h in headings]
    images[-1] = np.zeros_like(images[-1])
    return write_dataset(tmp_path_factory.mktemp("test6"), images, headings)


def test_evaluate_folders_uses_the_map_camera_and_counts_warnings(tmp_path, small_map_dataset, views6):
    warnings: list[str] = []
    result = evaluate_folders(small_map_dataset, views6, tmp_path / "report", options=OPTIONS, warn=warnings.append)
    assert result.warnings == len(warnings) == 1 and "test image" in warnings[0]
    assert [(run.detector, run.estimator) for run in result.runs] == [("orb", "default")]
    assert result.files["report.html"].is_file() and result.files["map_orb.vcmap"].is_file()
    metrics = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert metrics["setup"]["camera"] == "320x240, hfov 70.0 deg"  # the test set has no camera.yaml: the map's
    assert metrics["results"]["orb_default"]["n"] == 6


def test_evaluate_folders_hfov_and_missing_camera(tmp_path, small_map_dataset, views6):
    bare = tmp_path / "bare"
    shutil.copytree(small_map_dataset, bare)
    (bare / "camera.yaml").unlink()
    with pytest.raises(ViscompassError, match="no camera model: add .*bare/camera.yaml"):
        evaluate_folders(bare, views6, tmp_path / "none", options=OPTIONS)
    assert not (tmp_path / "none").exists()
    result = evaluate_folders(bare, views6, tmp_path / "report", options=OPTIONS, hfov_deg=60.0)
    assert result.warnings == 1
    metrics = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert metrics["setup"]["camera"] == "320x240, hfov 60.0 deg"


def test_a_folder_of_negatives_joins_the_calibration(tmp_path, small_map_dataset, views6, panorama, small_camera):
    """Images in ``negatives`` are taught as wrong answers: views of the mapped scene itself put
    there (what the docs warn against) pull the curve down, so the folder is used; an unreadable
    image is a warning, a missing folder an error before any work."""
    folder = tmp_path / "negatives"
    folder.mkdir()
    for k, heading in enumerate((40.0, 160.0, 280.0)):
        cv2.imwrite(str(folder / f"n{k}.png"), render_view(panorama, small_camera, math.radians(heading)))
    (folder / "broken.jpg").write_bytes(b"not an image")
    options = replace(OPTIONS, calibrate=True)
    plain = evaluate_folders(small_map_dataset, views6, tmp_path / "a", options=options)
    warnings: list[str] = []
    mixed = evaluate_folders(
        small_map_dataset, views6, tmp_path / "b", options=replace(options, negatives=folder), warn=warnings.append
    )
    before, after = plain.runs[0].calibration, mixed.runs[0].calibration
    assert before is not None and after is not None
    grid = np.linspace(0.0, 1.0, 201)
    assert (after.raw, after.calibrated) != (before.raw, before.calibrated)
    assert float(np.mean(after(grid))) < float(np.mean(before(grid)))
    assert len(mixed.runs[0].other_scenes) == len(plain.runs[0].other_scenes) + 12  # 4 views of each readable image
    assert any("negative image" in w and "broken.jpg" in w for w in warnings)
    setup = json.loads((tmp_path / "b" / "metrics.json").read_text())["setup"]
    assert setup["negatives"] == str(folder) and setup["negative_images"] == 3
    with pytest.raises(ViscompassError, match="negatives folder .*missing is not a folder"):
        evaluate_folders(small_map_dataset, views6, tmp_path / "c", options=replace(options, negatives=tmp_path / "missing"))
    assert not (tmp_path / "c").exists()
