"""Is the compass honest? Out-of-map confidence and 2-sigma coverage of heading_std, before and after.

Issue 13, parts 3 and 4. Two checkouts are measured in the same run, each in its own process
(``--baseline SRC``: the ``src`` folder of the baseline checkout, e.g. commit 61e7722):

* **Out of map.** A hall map is calibrated twice: by ``eval --calibrate``
  (:func:`viscompass.evaluation.evaluate_folders` on a rendered five-position hall) and by the
  demo's path (:func:`viscompass.evaluation.run_demo`). Then images of *other* scenes are
  predicted with each calibrated map: views rendered from the shared panoramas (all but the
  shipped courtyard, which the calibration may have used, and those the hall's wall and board
  textures are cropped from), the shared aerial photos (not the
  shipped one), the real strecha photographs, and noise frames of another seed than the
  calibration's. None of them is an image the calibration saw. Reported: the share with raw and
  with calibrated confidence <= 0.1 (target: >= 99%) and the highest.
* **Honest std.** The share of answered views whose heading error lies within 2 x heading_std
  (target: >= 85%), on the real multi-view sets (map = every 3rd view, as in ``map build`` +
  ``predict --details``) and on the rendered hall's test set.
* **No regression.** The hall's median error and share within 45 degrees (ORB).

    viscompass dataset render-hall HALL --map-positions five --grid 5x4 --headings 8
    python benchmarks/confidence.py --hall HALL --demo DEMO_DIR --shared ../shared/data \\
        --baseline ../conf-base/src -o benchmarks/results/confidence.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

REAL_SETS = ("strecha/fountain-P11", "strecha/Herz-Jesus-P8", "fountain-P11")
LOW = 0.1


def other_scene_images(shared: Path, width: int, height: int, extended: bool = False) -> list[tuple[str, Any]]:
    """Held-out images of scenes not in the hall map, at the map camera's size.

    ``extended``: 12 views per panorama instead of 4, every seneca frame instead of every 4th,
    and each photograph also mirrored and as a rotated, zoomed crop (the set the confidence
    target is measured on; ~380 images)."""
    import cv2
    import numpy as np

    from viscompass.camera import CameraModel
    from viscompass.synthetic.panorama import random_jitter, render_view

    rng = np.random.default_rng(1234)
    camera = CameraModel.from_fov(width, height, 70.0)
    out: list[tuple[str, Any]] = []
    in_hall = hall_texture_sources()
    for pano in sorted((shared / "panoramas").glob("*")):
        if pano.stem == "blender-courtyard" or pano.stem in in_hall:  # shipped, or the hall's own walls and boards
            continue
        image = cv2.imread(str(pano))
        for k in range(12 if extended else 4):
            heading = float(rng.uniform(0, 2 * math.pi))
            out.append((f"{pano.stem}#{k}", render_view(image, camera, heading, random_jitter(rng), rng)))
    photos = (
        sorted((shared / "aerial").glob("*.jpg"))
        + sorted((shared / "aerial" / "seneca" / "frames").glob("*.jpg"))[:: 1 if extended else 4]
    )
    photos += sorted((shared / "strecha").glob("*/*/*.png"))
    for path in photos:
        image = cv2.imread(str(path))
        h, w = image.shape[:2]
        scale = max(width / w, height / h)
        image = cv2.resize(image, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
        y0, x0 = (image.shape[0] - height) // 2, (image.shape[1] - width) // 2
        name = path.relative_to(shared).as_posix()
        out.append((name, image[y0 : y0 + height, x0 : x0 + width]))
        if extended and "seneca" not in name:
            out.append((name + "#flip", np.ascontiguousarray(image[y0 : y0 + height, x0 : x0 + width][:, ::-1])))
            centre = (image.shape[1] / 2.0, image.shape[0] / 2.0)
            affine = cv2.getRotationMatrix2D(centre, float(rng.uniform(-30, 30)), float(rng.uniform(1.2, 2.0)))
            affine[:, 2] += np.array([width / 2.0, height / 2.0]) - np.array(centre)
            out.append((name + "#zoom", cv2.warpAffine(image, affine, (width, height), borderMode=cv2.BORDER_REFLECT)))
    for k in range(40 if extended else 20):
        noise = rng.normal(128, 50, (height, width, 3))
        if k % 2:
            noise = cv2.GaussianBlur(noise, (0, 0), 1.0 + k / 4)
            noise = 128 + 50 * (noise - noise.mean()) / max(noise.std(), 1e-6)
        out.append((f"noise#{k}", np.clip(noise, 0, 255).astype(np.uint8)))
    return out


def hall_texture_sources() -> set[str]:
    """The panoramas the hall's wall and board textures are cropped from (not other scenes for a hall map)."""
    import re

    text = (Path(__file__).resolve().parents[1] / "src" / "viscompass" / "data" / "hall" / "SOURCES.md").read_text()
    return set(re.findall(r"`((?:pmndrs|blender)-[a-z]+)\.png`", text))


def out_of_map(map_path: Path, images: list[tuple[str, Any]]) -> dict[str, Any]:
    import numpy as np

    from viscompass.absolute import AbsoluteCompass
    from viscompass.absolute.mapfile import load_map

    compass = AbsoluteCompass(load_map(map_path))
    raw, cal = [], []
    for _, image in images:
        p = compass.predict(image)
        raw.append(p.raw_confidence if p.heading is not None else 0.0)
        cal.append(p.confidence if p.heading is not None else 0.0)
    r, c = np.array(raw), np.array(cal)
    worst = [images[i][0] for i in np.argsort(-c)[:3]]
    return {
        "n": len(images),
        "share_raw_le_0.1": float(np.mean(r <= LOW)),
        "share_calibrated_le_0.1": float(np.mean(c <= LOW)),
        "max_raw": float(r.max()),
        "max_calibrated": float(c.max()),
        "median_calibrated": float(np.median(c)),
        "highest_calibrated": worst,
    }


def coverage(errors: list[float], stds: list[float]) -> dict[str, float]:
    import numpy as np

    e, s = np.array(errors), np.array(stds)
    return {
        "answered": int(e.size),
        "within_2std": float(np.mean(e <= 2 * s)) if e.size else math.nan,
        "median_error_deg": float(np.median(e)) if e.size else math.nan,
        "median_std_deg": float(np.median(s)) if e.size else math.nan,
    }


def real_coverage(shared: Path) -> dict[str, Any]:
    from viscompass.camera import camera_from_options
    from viscompass.evaluation.runner import build_map, run_detector
    from viscompass.io.dataset import load_dataset

    out: dict[str, Any] = {}
    pooled: tuple[list[float], list[float]] = ([], [])
    for name in REAL_SETS:
        m, t = load_dataset(shared / name / "map"), load_dataset(shared / name / "test")
        camera = camera_from_options(None, None, None, fallback_yaml=m.camera_file)
        assert camera is not None
        for detector in ("orb", "sift"):
            fmap = build_map(m, detector, camera, 1000, lambda f, r: None)
            run = run_detector(fmap, t, ["default"], camera)[0]
            errors, stds = answered(run.records)
            out[f"{name}/{detector}"] = coverage(errors, stds)
            pooled[0].extend(errors)
            pooled[1].extend(stds)
    out["pooled"] = coverage(*pooled)
    return out


def answered(records: list[Any]) -> tuple[list[float], list[float]]:
    errors, stds = [], []
    for r in records:
        if r.heading_deg is not None and r.heading_std_deg is not None:
            errors.append(abs((r.heading_deg - r.truth_deg + 180.0) % 360.0 - 180.0))
            stds.append(r.heading_std_deg)
    return errors, stds


def in_map(run: Any) -> dict[str, Any]:
    """TP/FP at the 0.5 threshold (out-of-fold calibrated confidences) and the in-map ECE."""
    from viscompass.evaluation.metrics import expected_calibration_error
    from viscompass.evaluation.runner import correct_mask

    scores = run.scores
    confidences = [r.confidence for r in run.records]
    return {
        "n": scores.n,
        "tp": scores.tp,
        "fp": scores.fp,
        "ece": expected_calibration_error(confidences, correct_mask(run.records, 45.0)),
        "median_error_deg": scores.median_error_deg,
        "within_45": scores.within_45,
    }


def measure(
    hall: Path, demo: Path, shared: Path, work: Path, extended: bool = False, coverage_sets: bool = True
) -> dict[str, Any]:
    """Everything, with whichever viscompass is on the path."""
    import viscompass
    from viscompass.evaluation import EvalOptions, evaluate_folders, run_demo

    options = EvalOptions(detectors=("orb",), estimators=("default",), calibrate=True)
    result = evaluate_folders(hall / "map", hall / "test", work / "eval", options=options)
    run = result.runs[0]
    assert run.scores is not None
    demo_run = run_demo(demo, grid=(5, 4), headings=8, detectors=("orb",))
    images = other_scene_images(shared, 640, 480, extended)
    demo_default = next(r for r in demo_run.runs if r.estimator == "default")
    return {
        "viscompass": str(Path(viscompass.__file__).parent),
        "out_of_map": {
            "eval --calibrate": out_of_map(work / "eval" / "map_orb.vcmap", images),
            "demo": out_of_map(demo_run.report / "map_orb.vcmap", images),
        },
        "in_map": {"eval --calibrate": in_map(run), "demo": in_map(demo_default)},
        "coverage": {"hall": coverage(*answered(run.records)), **(real_coverage(shared) if coverage_sets else {})},
        "hall": {"median_error_deg": run.scores.median_error_deg, "within_45": run.scores.within_45, "n": run.scores.n},
    }


def run_with(src: Path, args: argparse.Namespace) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        cmd = [sys.executable, __file__, "--worker", str(out), "--hall", str(args.hall), "--demo", str(args.demo)]
        cmd += (
            ["--shared", str(args.shared)]
            + (["--extended"] if args.extended else [])
            + (["--no-real-sets"] if args.no_real_sets else [])
        )
        env = {**os.environ, "PYTHONPATH": str(src)}
        subprocess.run(cmd, check=True, env=env)
        result: dict[str, Any] = json.loads(out.read_text())
        return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--hall", type=Path, required=True, help="a rendered five-position hall (map/, test/)")
    parser.add_argument("--demo", type=Path, required=True, help="the demo output folder (rendered once, reused)")
    parser.add_argument("--shared", type=Path, required=True, help="the shared real data (panoramas/, aerial/, strecha/)")
    parser.add_argument("--baseline", type=Path, help="src folder of the baseline checkout")
    parser.add_argument("--extended", action="store_true", help="the larger held-out set (~380 images, see other_scene_images)")
    parser.add_argument("--no-real-sets", action="store_true", help="skip the 2-sigma coverage on the real sets")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args()
    if args.worker:
        with tempfile.TemporaryDirectory() as tmp:
            result = measure(args.hall, args.demo, args.shared, Path(tmp), args.extended, not args.no_real_sets)
            args.worker.write_text(json.dumps(result))
        return
    here = Path(__file__).resolve().parents[1] / "src"
    results = {"after": run_with(here, args)}
    if args.baseline:
        results = {"before": run_with(args.baseline, args), **results}
    text = json.dumps(results, indent=2)
    print(text)
    if args.output:
        args.output.write_text(text + "\n")


if __name__ == "__main__":
    main()
