"""`viscompass eval` end to end on views rendered from the shipped panorama."""

import csv
import json
import math
import re

import numpy as np
import pytest

from viscompass.absolute import load_map
from viscompass.cli import main
from viscompass.synthetic.panorama import random_jitter, render_view


@pytest.fixture(scope="module")
def positioned_test_set(tmp_path_factory, panorama, small_camera):
    """16 views at 4 'positions' (the panorama has one standpoint; positions only label them)."""
    root = tmp_path_factory.mktemp("evaltest")
    rng = np.random.default_rng(5)
    lines = ["file,heading_deg,x,y"]
    import cv2

    for i in range(16):
        heading = float(rng.uniform(0, 360))
        image = render_view(panorama, small_camera, math.radians(heading), random_jitter(rng), rng)
        if i == 5:
            image = np.zeros_like(image)  # a bad test image: an empty row, a warning, the run goes on
        cv2.imwrite(str(root / f"t{i:02d}.png"), image)
        lines.append(f"t{i:02d}.png,{heading:.3f},{(i % 2) * 2.0 - 1.0},{(i // 2 % 2) * 2.0 - 1.0}")
    (root / "index.csv").write_text("\n".join(lines) + "\n")
    return root


@pytest.fixture(scope="module")
def report(tmp_path_factory, small_map_dataset, positioned_test_set):
    out = tmp_path_factory.mktemp("report")
    code = main(
        ["-q", "eval", "--map-set", str(small_map_dataset), "--test-set", str(positioned_test_set), "-o", str(out),
         "--detector", "orb", "akaze", "--features", "400", "--calibrate"]
    )  # fmt: skip
    return out, code


def test_eval_writes_every_output(report):
    out, code = report
    assert code == 2  # one unusable test image
    names = {p.name for p in out.iterdir()}
    expected_plots = {"roc.png", "confusion.png", "error_vs_confidence.png", "reliability.png", "rate.png"}
    expected_plots |= {f"arrows_{d}_{e}.png" for d in ("orb", "akaze") for e in ("default", "seed")}
    assert expected_plots <= names
    assert {"metrics.json", "report.html", "map_orb.vcmap", "map_akaze.vcmap"} <= names
    assert {f"predictions_{d}_{e}.csv" for d in ("orb", "akaze") for e in ("default", "seed")} <= names
    html = (out / "report.html").read_text()
    assert len(re.findall(r"<img [^>]*src='data:image/png;base64,", html)) == len(expected_plots)


def test_metrics_json_has_the_issue_fields(report):
    out, _ = report
    metrics = json.loads((out / "metrics.json").read_text())
    r = metrics["results"]["orb_default"]
    for key in ("n", "tp", "fp", "tn", "fn", "roc_auc", "median_error_deg", "p90_error_deg", "within_10", "within_45",
                "field_side_accuracy", "fps", "detect_ms", "match_ms", "estimate_ms"):  # fmt: skip
        assert key in r
    assert r["n"] == 16 and r["tp"] + r["fp"] + r["tn"] + r["fn"] == 16
    assert r["median_error_deg"] < 1.0 and r["tp"] >= 14 and r["fp"] == 0
    assert metrics["results"]["orb_seed"]["median_error_deg"] > r["median_error_deg"]
    assert r["calibration"]["window_deg"] == 45.0
    assert [p["threshold"] for p in r["operating_points"]] == [0.5, 0.7, 0.8, 0.9, 0.95]
    # reliability in and out of the map; the courtyard is the map's own scene, so it is no negative
    assert metrics["setup"]["other_scenes_in_the_map"] == ["panorama:blender-courtyard"]
    outside = r["reliability"]["out_of_map"]
    assert outside["n"] > 0 and outside["share_low_reported"] >= 0.99 and outside["share_low_raw"] >= 0.99
    assert r["reliability"]["in_map"]["n"] == 16 and "Reliability in and out of the map" in (out / "report.html").read_text()


def test_predictions_csv_and_calibrated_map(report, positioned_test_set, capsys):
    out, _ = report
    with open(out / "predictions_orb_default.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 16 and rows[5]["heading_deg"] == "" and rows[5]["confidence"] == "0.0000"
    fmap = load_map(out / "map_orb.vcmap")
    assert set(fmap.calibration) == {"default", "seed"}
    assert main(["-q", "predict", "--map", str(out / "map_orb.vcmap"), str(positioned_test_set / "t00.png"), "--details"]) == 0
    row = list(csv.DictReader(capsys.readouterr().out.splitlines()))[0]
    assert 0.0 <= float(row["confidence"]) <= 1.0


def test_eval_bad_options(small_map_dataset, tmp_path, capsys):
    assert main(["eval", "--map-set", str(small_map_dataset), "--test-set", str(tmp_path), "-o", str(tmp_path / "r")]) == 2
    assert "index.csv" in capsys.readouterr().err
    code = main(
        ["eval", "--map-set", str(small_map_dataset), "--test-set", str(small_map_dataset), "-o", str(tmp_path), "--window", "0"]
    )
    assert code == 2 and "window" in capsys.readouterr().err
    for folder in (tmp_path / "missing", small_map_dataset / "camera.yaml"):
        argv = ["eval", "--map-set", str(small_map_dataset), "--test-set", str(small_map_dataset), "-o", str(tmp_path / "r")]
        code = main([*argv, "--calibrate", "--negatives", str(folder)])
        err = capsys.readouterr().err
        assert code == 2 and "negatives folder" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_eval_with_hfov_and_a_test_set_too_small_to_calibrate(small_map_dataset, positioned_test_set, tmp_path, capsys):
    """--hfov sizes the camera from the first map image; --calibrate on one test image warns
    and keeps the raw confidences instead of stopping."""
    import shutil

    maps, tests = tmp_path / "maps", tmp_path / "one"
    shutil.copytree(small_map_dataset, maps)
    (maps / "camera.yaml").unlink()
    tests.mkdir()
    shutil.copyfile(positioned_test_set / "t00.png", tests / "t00.png")
    heading = (positioned_test_set / "index.csv").read_text().splitlines()[1].split(",")[1]
    (tests / "index.csv").write_text(f"file,heading_deg\nt00.png,{heading}\n")
    argv = ["-q", "eval", "--map-set", str(maps), "--test-set", str(tests), "-o", str(tmp_path / "r"), "--hfov", "70"]
    code = main([*argv, "--detector", "orb", "--estimator", "default", "--calibrate"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "not calibrated" in err and "larger test set" in err
    rows = list(csv.DictReader((tmp_path / "r" / "predictions_orb_default.csv").open()))
    assert len(rows) == 1 and abs(float(rows[0]["heading_deg"]) - float(heading)) < 2.0


def test_eval_without_the_extra_names_only_matplotlib(tmp_path, capsys, monkeypatch):
    import sys

    from tests.support.cli import assert_user_error, run

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # as if the [eval] extra were not installed
    code, _, err = run(capsys, "eval", "--map-set", str(tmp_path), "--test-set", str(tmp_path), "-o", str(tmp_path / "r"))
    message = assert_user_error(code, err, "matplotlib", "pip install 'viscompass[eval]'")
    assert "scikit-learn" not in message


def test_eval_features_has_help(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    assert "features per image (default 1000)" in capsys.readouterr().out
