"""Which votes choose the heading: all of them, or each observation once?

The default estimator counts each observation once (colocated detections, matches of one map
feature: ``compass.colocation_weights``, ``compass.shared_match_weights``) so that copies do not
pass for agreeing evidence. This benchmark measures, on one detection pass per test view, the
compass as it is (the shares scale the confidence and std only: ``evidence_weights`` of
``estimators.vote_estimate``) against the same compass with the shares also steering the vote
(how they were applied before), and against no shares at all. Per variant: median error, share
within 10 and 45 degrees, 2 x heading_std coverage, raw confidence of the views, and the views
each variant gets right (within 45 degrees) that the first one misses.

    viscompass demo --grid 10x7 --headings 16 --keep-images -o DEMO   # or render-hall DIR
    python benchmarks/vote_sharing.py DEMO/data --detectors orb -o benchmarks/results/vote_sharing.json
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

import viscompass.absolute.compass as compass_module
from viscompass.absolute import AbsoluteCompass, CompassSettings, finished_map
from viscompass.absolute.estimators import vote_estimate
from viscompass.absolute.feature_map import build_feature_map
from viscompass.camera import CameraModel
from viscompass.features import create_detector
from viscompass.geometry import angle_diff
from viscompass.images import read_image
from viscompass.io import load_dataset, map_views

VARIANTS = ("shares count, all votes steer", "shares also steer", "no shares")


def _steered_by_shares(votes: Any, *, weights: Any = None, evidence_weights: Any = None, **kwargs: Any) -> Any:
    v = np.asarray(votes).ravel()
    prior = np.ones(v.size) if weights is None else np.asarray(weights, dtype=np.float64)
    share = np.ones(v.size) if evidence_weights is None else np.asarray(evidence_weights, dtype=np.float64)
    return vote_estimate(votes, weights=prior * share, **kwargs)


def _without_shares(votes: Any, *, evidence_weights: Any = None, **kwargs: Any) -> Any:
    return vote_estimate(votes, **kwargs)


@contextmanager
def variant(name: str) -> Iterator[None]:
    """The compass module's vote estimator replaced for one variant."""
    estimators: dict[str, Callable[..., Any]] = {
        VARIANTS[0]: vote_estimate,
        VARIANTS[1]: _steered_by_shares,
        VARIANTS[2]: _without_shares,
    }
    compass_module.vote_estimate = estimators[name]  # type: ignore[assignment]
    try:
        yield
    finally:
        compass_module.vote_estimate = vote_estimate


def run(folder: Path, detector: str, every: int) -> dict[str, Any]:
    maps, tests = load_dataset(folder / "map"), load_dataset(folder / "test")
    camera = CameraModel.from_camera_info(maps.camera_file) if maps.camera_file else CameraModel.from_fov(640, 480, 70.0)
    fmap = finished_map(build_feature_map(map_views(maps), create_detector(detector, 1000), camera))
    compass = AbsoluteCompass(fmap, CompassSettings(calibrated=False), camera=camera)
    rows: dict[str, list[tuple[float, float, float | None]]] = {v: [] for v in VARIANTS}
    t0 = time.process_time()
    for entry in tests.entries[::every]:
        detections = compass.detect(read_image(entry.path))
        truth = math.radians(float(entry.heading_deg or 0.0))
        for name in VARIANTS:
            with variant(name):
                p = compass.predict_features(detections)
            error = 180.0 if p.heading is None else abs(math.degrees(float(angle_diff(p.heading, truth))))
            std = None if p.heading is None else math.degrees(p.estimate.heading_std)
            rows[name].append((error, p.raw_confidence, std))
    out: dict[str, Any] = {"views": len(rows[VARIANTS[0]]), "cpu_s": round(time.process_time() - t0, 1)}
    first = np.array([r[0] for r in rows[VARIANTS[0]]]) <= 45.0
    for name in VARIANTS:
        err = np.array([r[0] for r in rows[name]])
        covered = [r[0] <= 2.0 * r[2] for r in rows[name] if r[2] is not None]
        out[name] = {
            "median_deg": round(float(np.median(err)), 3),
            "within_10": round(float(np.mean(err <= 10.0)), 4),
            "within_45": round(float(np.mean(err <= 45.0)), 4),
            "n_within_45": int(np.sum(err <= 45.0)),
            "coverage_2sigma": round(float(np.mean(covered)), 4) if covered else None,
            "median_raw_confidence": round(float(np.median([r[1] for r in rows[name]])), 4),
            "right_where_first_misses": int(np.sum((err <= 45.0) & ~first)),
            "misses_where_first_is_right": int(np.sum((err > 45.0) & first)),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", type=Path, help="a folder with map/ and test/ (a rendered hall)")
    parser.add_argument("--detectors", nargs="+", default=["orb"])
    parser.add_argument("--every", type=int, default=1, help="every N-th test view")
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args()
    results = {"dataset": str(args.dataset), "runs": {d: run(args.dataset, d, args.every) for d in args.detectors}}
    text = json.dumps(results, indent=2)
    print(text)
    if args.output:
        args.output.write_text(text + "\n")


if __name__ == "__main__":
    main()
