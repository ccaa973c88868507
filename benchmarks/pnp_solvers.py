"""Absolute-pose solvers on the same 2D-3D matches of real photographs (issue 13, part 2).

For every test view of each set the compass detects and matches once; the matches to the map's
3-D points (one per point) go to every candidate:

* ``p2p+lm``: the package's gravity-aware two-point RANSAC + Cauchy LM (numpy; attitude known);
* ``cv-magsac+lm``, ``cv-ap3p+lm``, ``cv-sqpnp+lm``: OpenCV ``solvePnPRansac`` (USAC MAGSAC++,
  classic RANSAC with AP3P or SQPnP samples) then the package's 6-DOF Cauchy LM
  (:func:`viscompass.absolute.pose6d.solve_pose6d`);
* ``cv-magsac``: OpenCV's USAC MAGSAC++ alone (its own final polish, no LM);
* ``poselib``, ``pycolmap``: ``poselib.estimate_absolute_pose`` and
  ``pycolmap.estimate_and_refine_absolute_pose`` (LO-RANSAC + their refinement), when importable.

Two cases: ``known`` (rays levelled with the view's recorded attitude: the 6-DOF solvers get the
levelled rays and solve a tilt that should be zero) and ``unknown`` (rays of a level camera, the
attitude withheld: ``p2p+lm`` then assumes level, as the compass did before the 6-DOF path).
Per set, detector, case and solver: median heading error (degrees), the share of views within
2 x heading_std (the package's solvers), median inliers, views answered and CPU time per query
(``time.process_time``) as a ratio to ``p2p+lm``.

    PYTHONPATH=src python benchmarks/pnp_solvers.py --sets ../shared/data/strecha/* ../shared/data/fountain-P11 \\
        -o benchmarks/results/pnp_solvers.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from viscompass.absolute import AbsoluteCompass, finished_map
from viscompass.absolute.pose3d import INLIER_PX, MIN_INLIERS, solve_pose3d
from viscompass.absolute.pose6d import OPTICAL_TO_BODY, body_rays, heading_of, solve_pose6d
from viscompass.camera import CameraModel
from viscompass.features import create_detector
from viscompass.geometry import angle_diff
from viscompass.images import read_image
from viscompass.io import load_dataset
from viscompass.io.map_build import dataset_map

try:
    import poselib
except ImportError:  # an optional candidate
    poselib = None
try:
    import pycolmap
except ImportError:
    pycolmap = None

Answer = tuple[float, float | None, int] | None  # heading (rad), heading std (rad) or None, inliers
Solver = Callable[[np.ndarray, np.ndarray, np.ndarray, float], Answer]


def _projected(rays: np.ndarray, focal: float) -> tuple[np.ndarray, np.ndarray]:
    optical = rays @ OPTICAL_TO_BODY
    front = optical[:, 2] > 1e-6
    return front, focal * optical[front, :2] / optical[front, 2:3]


def _p2p(xyz: np.ndarray, sigma: np.ndarray, rays: np.ndarray, focal: float) -> Answer:
    pose = solve_pose3d(xyz, sigma, rays, focal)
    return None if pose is None else (pose.heading, pose.heading_std, int(pose.inliers.sum()))


def _ours6(solver: str) -> Solver:
    def run(xyz: np.ndarray, sigma: np.ndarray, rays: np.ndarray, focal: float) -> Answer:
        pose = solve_pose6d(xyz, sigma, rays, focal, solver=solver)
        return None if pose is None else (pose.heading, pose.heading_std, int(pose.inliers.sum()))

    return run


def _cv_magsac(xyz: np.ndarray, sigma: np.ndarray, rays: np.ndarray, focal: float) -> Answer:
    import cv2

    front, img = _projected(rays, focal)
    if img.shape[0] < MIN_INLIERS:
        return None
    cv2.setRNGSeed(0)
    k = np.diag([focal, focal, 1.0])
    ok, rvec, tvec, idx = cv2.solvePnPRansac(
        xyz[front], img, k, None, iterationsCount=1000, reprojectionError=INLIER_PX, flags=cv2.USAC_MAGSAC
    )
    if not ok or idx is None or len(idx) < MIN_INLIERS:
        return None
    r_cv = cv2.Rodrigues(rvec)[0]
    return heading_of(r_cv.T @ OPTICAL_TO_BODY.T), None, len(idx)


def _poselib(xyz: np.ndarray, sigma: np.ndarray, rays: np.ndarray, focal: float) -> Answer:
    front, img = _projected(rays, focal)
    if img.shape[0] < MIN_INLIERS:
        return None
    camera = {"model": "SIMPLE_PINHOLE", "width": 2, "height": 2, "params": [focal, 0.0, 0.0]}
    pose, info = poselib.estimate_absolute_pose(img, xyz[front], camera, {"max_reproj_error": INLIER_PX}, {})
    if int(info["num_inliers"]) < MIN_INLIERS:
        return None
    return heading_of(np.asarray(pose.R).T @ OPTICAL_TO_BODY.T), None, int(info["num_inliers"])


def _pycolmap(xyz: np.ndarray, sigma: np.ndarray, rays: np.ndarray, focal: float) -> Answer:
    front, img = _projected(rays, focal)
    if img.shape[0] < MIN_INLIERS:
        return None
    camera = pycolmap.Camera(model="SIMPLE_PINHOLE", width=2, height=2, params=[focal, 0.0, 0.0])
    options = pycolmap.AbsolutePoseEstimationOptions()
    options.ransac.max_error = INLIER_PX
    out = pycolmap.estimate_and_refine_absolute_pose(img, xyz[front], camera, options)
    if out is None or int(np.sum(out["inlier_mask"])) < MIN_INLIERS:
        return None
    rotation = np.asarray(out["cam_from_world"].rotation.matrix())
    return heading_of(rotation.T @ OPTICAL_TO_BODY.T), None, int(np.sum(out["inlier_mask"]))


def solvers() -> dict[str, Solver]:
    out: dict[str, Solver] = {"p2p+lm": _p2p, "cv-magsac+lm": _ours6("magsac"), "cv-ap3p+lm": _ours6("ap3p")}
    out.update({"cv-sqpnp+lm": _ours6("sqpnp"), "cv-magsac": _cv_magsac})
    if poselib is not None:
        out["poselib"] = _poselib
    if pycolmap is not None:
        out["pycolmap"] = _pycolmap
    return out


def correspondences(folder: Path, detector: str, features: int) -> list[dict[str, Any]]:
    """Per test view: matched 3-D points, their sigmas, the rays levelled with the recorded
    attitude (``known``) and those of a level camera (``unknown``), focal length, true heading."""
    fmap, _ = dataset_map(folder / "map", create_detector(detector, features))
    test = load_dataset(folder / "test")
    camera = CameraModel.from_camera_info(test.camera_file) if test.camera_file else None
    compass = AbsoluteCompass(finished_map(fmap), camera=camera)
    points = compass._points3d
    out = []
    for entry in test.entries:
        image = read_image(entry.path)
        det = compass.detect(image, attitude=entry.attitude)
        pred = compass.predict_features(det)
        if points is None:
            continue
        ids = points.ids[pred.matched_map_rows]
        on = np.flatnonzero(ids >= 0)
        _, first = np.unique(ids[on], return_index=True)
        pick = on[np.sort(first)]
        rows = pred.matched_features[pick]
        assert det.rays is not None
        known = det.rays[rows]
        unknown = body_rays(known, det.mount)  # the camera body frame: a level camera's rays
        cases = {"known": known, "unknown": unknown} if entry.attitude is not None else {"unknown": unknown}
        xyz, sig = points.xyz[ids[pick]], points.sigma[ids[pick]]
        out.append({"xyz": xyz, "sigma": sig, "cases": cases, "focal": det.focal_px, "heading": math.radians(entry.heading_deg)})
    return out


def measure(views: list[dict[str, Any]], repeats: int = 3) -> dict[str, dict[str, Any]]:
    results: dict[str, dict[str, Any]] = {}
    for case in ("known", "unknown"):
        for name, solve in solvers().items():
            errs, covered, inliers, cpu, answered = [], [], [], 0.0, 0
            present = [v for v in views if case in v["cases"]]
            if not present:
                continue
            for v in present:
                t0 = time.process_time()
                for _ in range(repeats):
                    ans = solve(v["xyz"], v["sigma"], v["cases"][case], v["focal"])
                cpu += (time.process_time() - t0) / repeats
                if ans is None:
                    errs.append(180.0)
                    continue
                answered += 1
                err = abs(float(angle_diff(ans[0], v["heading"])))
                errs.append(math.degrees(err))
                inliers.append(ans[2])
                if ans[1] is not None:
                    covered.append(err <= 2 * ans[1])
            results[f"{case} {name}"] = {
                "views": len(present),
                "answered": answered,
                "median_deg": float(np.median(errs)),
                "max_deg": float(np.max(errs)),
                "coverage_2sigma": float(np.mean(covered)) if covered else None,
                "median_inliers": float(np.median(inliers)) if inliers else 0.0,
                "cpu_ms": 1000.0 * cpu / len(present),
                "points": float(np.median([len(v["xyz"]) for v in present])),
            }
        base = results.get(f"{case} p2p+lm")
        for key, r in results.items():
            if key.startswith(case) and base:
                r["cpu_ratio"] = r["cpu_ms"] / base["cpu_ms"]
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", nargs="+", type=Path, required=True, help="dataset pairs SET/map, SET/test")
    parser.add_argument("--detectors", nargs="+", default=["orb", "sift"])
    parser.add_argument("--features", type=int, default=1000)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    everything: dict[str, Any] = {}
    cols = "answered/views | median_deg | max_deg | coverage_2sigma | median_inliers | cpu_ms | cpu_ratio"
    lines = [f"set detector case solver | {cols}"]
    for folder in args.sets:
        for det in args.detectors:
            res = measure(correspondences(folder, det, args.features))
            for key, r in res.items():
                name = f"{folder.parent.name}/{folder.name} {det} {key}"
                everything[name] = r
                cov = "" if r["coverage_2sigma"] is None else f"{r['coverage_2sigma']:.2f}"
                lines.append(
                    f"{name} | {r['answered']}/{r['views']} | {r['median_deg']:.3f} | {r['max_deg']:.2f} | {cov} | "
                    f"{r['median_inliers']:.0f} | {r['cpu_ms']:.2f} | x{r.get('cpu_ratio', float('nan')):.2f}"
                )
            print(lines[-1], file=sys.stderr, flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output is not None:
        args.output.write_text(json.dumps(everything, indent=1) + "\n")
        args.output.with_suffix(".txt").write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
