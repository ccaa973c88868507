"""Where the multi-position compass misses, and whether a denser map or another detector helps.

The issue-5 protocol: a hall rendered with ``viscompass dataset render-hall DIR --map-positions
five`` (map at the centre and halfway to the corners, 16 headings each; test views at random
headings on the whole 10 x 7 grid). Per detector and map, the test views are split in three
zones:

* ``goal mouth``: on a goal line between the posts, where the net fills the view;
* ``lines``: elsewhere on the goal and touch lines, boards 1 m away;
* ``inside``: one metre or more inside the lines.

Per zone: views, share within 45 degrees (no answer is a miss), median error, and the median
number of matches voting within 10 degrees of the truth (what the estimator has to work with).
``--extra "X,Y X,Y ..."`` adds map images at more positions (same scene, camera and 16 headings),
e.g. in front of both goal mouths and at the touch lines, to test whether map coverage is what
the misses lack.

    viscompass dataset render-hall hall5r --map-positions five
    python benchmarks/hall_miss_zones.py hall5r --detectors orb sift --extra "4,0 -4,0 0,2.5 0,-2.5" \\
        -o benchmarks/results/hall_miss_zones.json
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from viscompass.absolute import AbsoluteCompass, CompassSettings, MapView, build_feature_map, finished_map
from viscompass.camera import CameraModel
from viscompass.features import create_detector
from viscompass.geometry import angle_diff
from viscompass.images import read_image
from viscompass.io import DatasetEntry, load_dataset, map_views
from viscompass.synthetic.hall import HallConfig, HallScene

ZONES = ("goal mouth", "lines", "inside")


def zone(x: float, y: float, config: HallConfig) -> str:
    on_goal_line = abs(abs(x) - config.field_length / 2) < 1e-6
    on_touch_line = abs(abs(y) - config.field_width / 2) < 1e-6
    if on_goal_line and abs(y) < config.goal_width / 2:
        return "goal mouth"
    return "lines" if on_goal_line or on_touch_line else "inside"


def extra_views(scene: HallScene, camera: CameraModel, extra: list[tuple[float, float]]) -> list[MapView]:
    """16 map views at each extra position, rendered from the hall's scene."""
    views = []
    for x, y in extra:
        for k in range(16):
            h = math.radians(22.5 * k)
            views.append(MapView(f"extra_{x}_{y}_{k}", h, (lambda x=x, y=y, h=h: scene.render(camera, x, y, h)), x, y))
    return views


def evaluate(compass: AbsoluteCompass, tests: list[DatasetEntry], config: HallConfig) -> dict:
    rows, seconds = [], 0.0
    for e in tests:
        image = read_image(e.path)
        t0 = time.perf_counter()
        p = compass.predict(image)
        seconds += time.perf_counter() - t0
        truth = math.radians(e.heading_deg)
        error = 180.0 if p.heading is None else abs(math.degrees(float(angle_diff(p.heading, truth))))
        near_truth = int(np.sum(np.abs(angle_diff(p.votes, truth)) < math.radians(10.0)))
        rows.append((zone(e.x, e.y, config), error, near_truth))
    out: dict = {"fps": round(len(rows) / seconds, 1)}
    for name in ("all", *ZONES):
        sel = [r for r in rows if name == "all" or r[0] == name]
        errors = np.array([r[1] for r in sel])
        out[name] = {
            "views": len(sel),
            "within_45": round(float(np.mean(errors <= 45.0)), 4),
            "misses": int(np.sum(errors > 45.0)),
            "median_error_deg": round(float(np.median(errors)), 3),
            "median_matches_near_truth": float(np.median([r[2] for r in sel])),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", type=Path, help="a render-hall folder with map/ and test/")
    parser.add_argument("--seed", type=int, default=0, help="the --seed the hall was rendered with (default 0)")
    parser.add_argument("--detectors", nargs="+", default=["orb"], choices=["orb", "akaze", "sift"])
    parser.add_argument("--extra", default="", metavar="'X,Y X,Y ...'", help="more map positions (m), one quoted list")
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args()
    maps, tests = load_dataset(args.dataset / "map"), load_dataset(args.dataset / "test")
    camera = CameraModel.from_camera_info(maps.camera_file)
    scene = HallScene(seed=args.seed)
    first = maps.entries[0]
    rendered = scene.render(camera, first.x, first.y, math.radians(first.heading_deg))
    if float(np.abs(rendered.astype(np.float32) - read_image(first.path).astype(np.float32)).mean()) > 1.0:
        raise SystemExit(f"{args.dataset} was not rendered with --seed {args.seed}; give the seed it was made with")
    extra = [tuple(float(v) for v in p.split(",")) for p in args.extra.split()]
    variants = {"five positions": []} | ({f"five + {len(extra)} positions": extra} if extra else {})
    results: dict = {"dataset": str(args.dataset), "extra_positions": extra, "runs": {}}
    for detector in args.detectors:
        for label, positions in variants.items():
            views = map_views(maps) + extra_views(scene, camera, positions)
            fmap = finished_map(build_feature_map(views, create_detector(detector, 1000), camera))
            compass = AbsoluteCompass(fmap, CompassSettings(calibrated=False), camera=camera)
            run = evaluate(compass, tests.entries, scene.config)
            results["runs"][f"{detector}, {label}"] = run
            print(f"{detector:5s} {label:22s} fps {run['fps']:6.1f}")
            for name in ("all", *ZONES):
                z = run[name]
                print(
                    f"    {name:10s} {z['views']:5d} views  within 45: {100 * z['within_45']:5.1f}% ({z['misses']} misses)  "
                    f"median {z['median_error_deg']:7.3f} deg  matches near the truth: {z['median_matches_near_truth']:.0f}"
                )
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
