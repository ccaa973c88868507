"""Where should votes come from? Horizon mask vs elevation prior vs nothing, on three kinds of data.

* panoramas (``--panoramas DIR``): one standpoint, no parallax; a level camera and one
  pitched 15 degrees down. Tells what a selection costs when every feature is good.
* the rendered RoboCup hall (``--hall DIR``, a folder written by ``viscompass demo`` or
  ``dataset render-hall``: DIR/map, DIR/test): a map from the centre, test views all over the
  field, so near features (boards, goals) shift with parallax.
* any map/test dataset pair (``--dataset MAP TEST``), e.g. the real fountain-P11 views.

    python benchmarks/feature_selection.py --panoramas ../shared/data/panoramas --hall viscompass-demo/data \\
        --dataset ../shared/data/fountain-P11/map ../shared/data/fountain-P11/test

Per setting: share within 45 and 10 degrees, median error, ROC AUC of the confidence for
"within 45", the largest share of true positives with at most 0.5% false positives over all
thresholds (what a calibrated threshold can reach), and the share without an answer.
No answer counts as a 180-degree error.
"""

from __future__ import annotations

import argparse
import math
import zlib
from pathlib import Path

import numpy as np

from viscompass.absolute import AbsoluteCompass, CompassSettings, FeatureMap, MapView, build_feature_map, compact_map
from viscompass.camera import CameraModel, CameraMount
from viscompass.errors import ViscompassError
from viscompass.evaluation import roc_auc
from viscompass.features import create_detector
from viscompass.geometry import angle_diff
from viscompass.images import read_image
from viscompass.io import load_dataset
from viscompass.synthetic.panorama import random_jitter, render_view

SETTINGS: dict[str, dict] = {
    "all votes alike": {"elevation_prior": None},
    "horizon mask 0°": {"elevation_prior": None, "min_elevation": 0.0},
    "horizon mask +5°": {"elevation_prior": None, "min_elevation": math.radians(5.0)},
    "prior 0..10°, floor 0.1": {"elevation_prior": (0.0, 10.0, 0.1)},
    "prior 0..15°, floor 0.05 (default)": {"elevation_prior": (0.0, 15.0, 0.05)},
    "prior 2..15°, floor 0": {"elevation_prior": (2.0, 15.0, 0.0)},
    "prior -5..15°, floor 0.05": {"elevation_prior": (-5.0, 15.0, 0.05)},
}

Case = tuple[FeatureMap, CameraModel, list[tuple[np.ndarray, float]]]


def panorama_cases(folder: Path, pitch_deg: float, frames: int, detector: str) -> list[Case]:
    cases = []
    for path in sorted(p for p in folder.iterdir() if p.suffix.lower() in (".png", ".jpg")):
        pano = read_image(path)
        camera = CameraModel.from_fov(640, 480, 70.0, CameraMount(pitch=math.radians(pitch_deg)))
        views = [
            MapView(str(i), math.radians(22.5 * i), (lambda h=math.radians(22.5 * i), p=pano, c=camera: render_view(p, c, h)))
            for i in range(16)
        ]
        try:
            fmap = compact_map(build_feature_map(views, create_detector(detector), camera))
        except ViscompassError:
            continue
        rng = np.random.default_rng(zlib.crc32(f"{path.name}:{pitch_deg}".encode()))
        tests = []
        for _ in range(frames):
            h = float(rng.uniform(0, 2 * math.pi))
            tests.append((render_view(pano, camera, h, random_jitter(rng), rng), h))
        cases.append((fmap, camera, tests))
    return cases


def dataset_case(map_dir: Path, test_dir: Path, detector: str, stride: int = 1) -> Case:
    map_set, test_set = load_dataset(map_dir), load_dataset(test_dir)
    camera = CameraModel.from_camera_info(map_set.camera_file)
    views = [MapView(e.file, math.radians(e.heading_deg), (lambda p=e.path: read_image(p)), e.x, e.y) for e in map_set.entries]
    fmap = compact_map(build_feature_map(views, create_detector(detector), camera))
    tests = [(read_image(e.path), math.radians(e.heading_deg)) for e in test_set.entries[::stride]]
    return fmap, camera, tests


def score(cases: list[Case]) -> dict[str, str]:
    out = {}
    for name, kwargs in SETTINGS.items():
        errors, confidences = [], []
        for fmap, camera, tests in cases:
            compass = AbsoluteCompass(fmap, CompassSettings(**kwargs), camera=camera)
            for image, heading in tests:
                p = compass.predict(image)
                errors.append(180.0 if p.heading is None else abs(math.degrees(float(angle_diff(p.heading, heading)))))
                confidences.append(p.confidence)
        err, conf = np.array(errors), np.array(confidences)
        ok = err <= 45.0
        order = np.argsort(-conf)
        tp, fp = np.cumsum(ok[order]), np.cumsum(~ok[order])
        feasible = fp <= 0.005 * err.size
        best_tp = float(tp[feasible].max()) / err.size if feasible.any() else 0.0
        out[name] = (
            f"{np.mean(ok):7.1%} {np.mean(err <= 10):7.1%} {np.median(err):8.2f}° {roc_auc(conf, ok):6.3f} "
            f"{best_tp:9.1%} {np.mean(err >= 180):9.1%}"
        )
    return out


def report(title: str, cases: list[Case]) -> None:
    n = sum(len(t) for _, _, t in cases)
    print(f"\n{title} ({n} views)")
    print(f"{'setting':36} {'≤45°':>7} {'≤10°':>7} {'median':>9} {'AUC':>6} {'TP@FP≤.5%':>9} {'no answer':>9}")
    for name, line in score(cases).items():
        print(f"{name:36} {line}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--panoramas", type=Path)
    parser.add_argument("--hall", type=Path, help="folder with map/ and test/ (from viscompass demo: DIR/data)")
    parser.add_argument("--hall-stride", type=int, default=2, help="use every N-th hall test view (default 2)")
    parser.add_argument("--dataset", type=Path, nargs=2, metavar=("MAP", "TEST"))
    parser.add_argument("--detector", default="orb")
    parser.add_argument("--frames", type=int, default=15)
    args = parser.parse_args()
    if args.panoramas:
        for pitch in (0.0, 15.0):
            report(
                f"{args.detector}, panoramas, camera pitched {pitch:+.0f}°",
                panorama_cases(args.panoramas, pitch, args.frames, args.detector),
            )
    if args.hall:
        report(
            f"{args.detector}, RoboCup hall, map from the centre",
            [dataset_case(args.hall / "map", args.hall / "test", args.detector, args.hall_stride)],
        )
    if args.dataset:
        report(f"{args.detector}, {args.dataset[1]}", [dataset_case(args.dataset[0], args.dataset[1], args.detector)])


if __name__ == "__main__":
    main()
