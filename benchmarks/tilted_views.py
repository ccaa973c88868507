"""Why a tilted camera's heading is worse than a level one's on a level map (issue 14, part 4).

Rendered hall views (320x240, 70 deg) at the moving-head benchmark's robot poses, the camera
tilted by each ``--tilts`` angle with the attitude known, against the five-position hall map
recorded with a level camera:

1. *Descriptors under a pure rotation*: ORB features of a view turned by the angle about the
   camera centre, projected into the unturned view; the share that the unturned view detects
   again within 2 px (repeatability) and the Hamming distance of their descriptors, for a tilt
   and for a pan of the same angle (a pan is what the map's 16 headings already cover).
2. *What the view holds*: per band of elevation (levelled, degrees), the features detected,
   matched (ratio test) and matched with a vote within 5 degrees of the truth.
3. *The 3-D pose*: matches to the map's 3-D points, the inliers at the *true* pose (what a
   perfect outlier rejection keeps) beside RANSAC's, the depth of those inliers, and the
   heading error and std of the gravity-aware pose.

    python benchmarks/tilted_views.py -o benchmarks/results/tilted_views.json
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

from viscompass.absolute import AbsoluteCompass
from viscompass.absolute import pose3d as p3
from viscompass.camera import CameraModel, CameraMount
from viscompass.evaluation.walk import hall_map
from viscompass.features import create_detector
from viscompass.matching import consistent_ratio_test
from viscompass.synthetic.hall.scene import FIVE_MAP_POSITIONS, HallScene

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import report_json  # noqa: E402

BANDS = (-60, -20, -10, -5, 0, 5, 10, 20, 30)


def poses(n: int, seed: int) -> list[tuple[float, float, float]]:
    """The moving-head benchmark's robot poses (x, y, heading)."""
    rng = np.random.default_rng(seed)
    times = np.arange(120) * 0.2
    base = (rng.uniform(0, 2 * math.pi) + np.radians(20.0) * times) % (2 * math.pi)
    xy = rng.uniform([-2.0, -1.5], [2.0, 1.5], (120, 2))
    return [(float(xy[i, 0]), float(xy[i, 1]), float(base[i])) for i in range(n)]


def rotation_stats(scene: HallScene, camera: CameraModel, angle: float, pan: bool, views: list) -> dict[str, float]:  # type: ignore[type-arg]
    detector = create_detector("orb")
    turned = camera.with_mount(CameraMount(angle, 0.0) if pan else CameraMount(0.0, angle))
    repeat, distances, found, inside = [], [], 0, 0
    for x, y, h in views:
        a, b = detector.detect(scene.render(camera, x, y, h)), detector.detect(scene.render(turned, x, y, h))
        p = camera.project(turned.rays(b.points))
        ok = np.isfinite(p).all(1) & (p[:, 0] > 5) & (p[:, 0] < camera.width - 5) & (p[:, 1] > 5) & (p[:, 1] < camera.height - 5)
        found, inside = found + len(b), inside + int(ok.sum())
        if not ok.any() or len(a) == 0:
            continue
        d = np.linalg.norm(p[ok][:, None, :] - a.points[None, :, :], axis=2)
        j = d.argmin(1)
        close = d[np.arange(len(j)), j] < 2.0
        repeat.append(float(close.mean()))
        bits = np.unpackbits(b.descriptors[np.flatnonzero(ok)[close]] ^ a.descriptors[j[close]], axis=1).sum(1)
        distances.extend(bits.tolist())
    return {
        "features": round(found / len(views), 1),
        "in_the_unturned_view": round(inside / len(views), 1),
        "repeatability": round(float(np.mean(repeat)), 3),
        "hamming_median": float(np.median(distances)),
    }


def view_stats(scene: HallScene, camera: CameraModel, compass: AbsoluteCompass, tilt: float, views: list) -> dict[str, object]:  # type: ignore[type-arg]
    points = compass._points3d
    assert points is not None
    z = compass.map.images[0].z or 0.0
    detected, matched, right = (np.zeros(len(BANDS) - 1, int) for _ in range(3))
    rows = []
    for x, y, h in views:
        cam = camera.with_mount(CameraMount(0.0, tilt))
        det = compass.detect(scene.render(cam, x, y, h), cam, attitude=(tilt, 0.0))
        nb = compass.index.knn(det.features.descriptors, k=3)
        good = consistent_ratio_test(nb, compass._map_bearings, ratio=compass.settings.ratio)
        vote = compass._map_bearings[nb.indices[:, 0]] - det.bearings
        ok = np.abs(np.remainder(vote - h + math.pi, 2 * math.pi) - math.pi) < math.radians(5.0)
        band = np.digitize(np.degrees(det.elevations), BANDS) - 1
        for k in range(len(BANDS) - 1):
            detected[k] += int(np.sum(band == k))
            matched[k] += int(np.sum((band == k) & good))
            right[k] += int(np.sum((band == k) & good & ok))
        q = np.flatnonzero(good)
        ids = points.ids[compass._map_rows[nb.indices[q, 0]]]
        on = np.flatnonzero(ids >= 0)
        _, first = np.unique(ids[on], return_index=True)
        pick = on[np.sort(first)]
        xyz, sigma, rays = points.xyz[ids[pick]], points.sigma[ids[pick]], det.rays[q][pick]
        centre = np.array([[x, y, z]])
        angle = p3._angles(p3._predicted(xyz, np.array([h]), centre), rays)[0]
        true_inliers = angle < p3.INLIER_PX / det.focal_px
        pose = p3.solve_pose3d(xyz, sigma, rays, det.focal_px)
        depth = np.linalg.norm(xyz[true_inliers] - centre, axis=1)
        rows.append(
            {
                "true_inliers": int(true_inliers.sum()),
                "ransac_inliers": None if pose is None else int(pose.inliers.sum()),
                "depth_max_m": round(float(depth.max()), 1) if depth.size else None,
                "error_deg": None if pose is None else abs(math.degrees(math.remainder(pose.heading - h, 2 * math.pi))),
                "std_deg": None if pose is None else math.degrees(pose.heading_std),
            }
        )
    solved = [r for r in rows if r["error_deg"] is not None]
    return {
        "bands_detected_matched_right": {
            f"[{BANDS[k]},{BANDS[k + 1]})": [int(detected[k]), int(matched[k]), int(right[k])] for k in range(len(BANDS) - 1)
        },
        "pose3d_solved": len(solved),
        "pose3d_true_inliers_median": float(np.median([r["true_inliers"] for r in rows])),
        "pose3d_ransac_misses_median": float(np.median([r["true_inliers"] - r["ransac_inliers"] for r in solved]))
        if solved
        else None,
        "pose3d_inlier_depth_max_median_m": float(np.median([r["depth_max_m"] for r in rows if r["depth_max_m"] is not None])),
        "pose3d_error_median_deg": round(float(np.median([r["error_deg"] for r in solved])), 2) if solved else None,
        "pose3d_std_median_deg": round(float(np.median([r["std_deg"] for r in solved])), 2) if solved else None,
        "pose3d_within_2_std": round(float(np.mean([r["error_deg"] <= 2 * r["std_deg"] for r in solved])), 3) if solved else None,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=12)
    parser.add_argument("--tilts", type=float, nargs="+", default=[0.0, 10.0, 15.0, 20.0, 30.0])
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    scene = HallScene()
    camera = CameraModel.from_fov(320, 240, 70.0)
    compass = AbsoluteCompass(hall_map(scene, camera, FIVE_MAP_POSITIONS), camera=camera)
    views = poses(args.views, args.seed)
    result: dict[str, object] = {"views": args.views, "size": "320x240, 70 deg", "map": "hall, five positions, level camera"}
    for tilt in args.tilts:
        a = math.radians(tilt)
        result[f"tilt {tilt:g}"] = {
            "tilt_rotation": rotation_stats(scene, camera, a, False, views[:6]),
            "pan_rotation": rotation_stats(scene, camera, a, True, views[:6]),
            **view_stats(scene, camera, compass, a, views),
        }
        print(f"tilt {tilt:g} done", file=sys.stderr)
    result["load_average_1_5_15"] = [round(v, 2) for v in os.getloadavg()]
    report_json(result, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
