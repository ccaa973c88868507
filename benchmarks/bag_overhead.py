"""Bag processing against the compass alone: does ``bag run`` keep up with a 30 Hz camera?

Renders a 640x480 camera stream (70-degree field of view, random headings, light, blur, noise)
from the shipped CC0 panorama, writes it as a real bag with ``rosbags`` (with camera_info and
tf), builds a 16-view ORB map, then times, interleaved and repeated:

- **baseline**: the compass itself: load the map, build the compass (its search index), and
  ``AbsoluteCompass.predict`` over the same frames, already decoded in memory;
- **bag run**: ``viscompass bag run`` reading, decoding, running and writing (bag and CSV out).

The ratio ``bag run / baseline`` is the overhead of bag I/O and decoding (target < 1.2).

    python benchmarks/bag_overhead.py [--frames 150] [--repeats 3] [-o results/bag_overhead.json]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.bag_helpers import Frame, write_bag  # noqa: E402  (the tests' bag writer: real rosbags bags)
from viscompass.absolute.compaction import compact_map  # noqa: E402
from viscompass.absolute.compass import AbsoluteCompass  # noqa: E402
from viscompass.absolute.feature_map import MapView, build_feature_map  # noqa: E402
from viscompass.absolute.mapfile import load_map, save_map  # noqa: E402
from viscompass.camera import CameraModel  # noqa: E402
from viscompass.cli import main  # noqa: E402
from viscompass.data import DEFAULT_PANORAMA, data_path  # noqa: E402
from viscompass.features import create_detector  # noqa: E402
from viscompass.synthetic.panorama import random_jitter, render_view  # noqa: E402


def main_(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150, help="frames in the bag (default 150 = 5 s at 30 Hz)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    pano = cv2.imread(str(data_path(DEFAULT_PANORAMA)))
    camera = CameraModel.from_fov(640, 480, 70.0)
    rng = np.random.default_rng(7)
    views = [MapView(f"m{i}", math.radians(22.5 * i), (lambda i=i: render_view(pano, camera, math.radians(22.5 * i)))) for i in range(16)]
    fmap = compact_map(build_feature_map(views, create_detector("orb", 1000), camera))
    headings = rng.uniform(0, 360, args.frames)
    images = [render_view(pano, camera, math.radians(h), random_jitter(rng), rng) for h in headings]
    frames = [Frame(i / 30, img, math.radians(h)) for i, (img, h) in enumerate(zip(images, headings))]
    work = Path(tempfile.mkdtemp(prefix="vc_bag_bench_"))
    try:
        map_path = work / "map.vcmap"
        save_map(fmap, map_path)
        bags = {
            "sqlite3 raw bgr8": write_bag(work / "raw_sqlite3", frames, camera, fmt="sqlite3"),
            "mcap raw bgr8": write_bag(work / "raw_mcap", frames, camera, fmt="mcap"),
            "mcap jpeg": write_bag(work / "jpeg_mcap", [Frame(f.t, f.image, f.heading, compressed=True) for f in frames], camera, fmt="mcap"),
        }
        AbsoluteCompass(load_map(map_path)).predict(images[0])  # warm up
        base: list[float] = []
        runs: dict[str, list[float]] = {}
        for rep in range(args.repeats):
            t0 = time.perf_counter()
            compass = AbsoluteCompass(load_map(map_path))
            for img in images:
                compass.predict(img)
            base.append(time.perf_counter() - t0)
            for name, bag in bags.items():
                for out_kind in ("bag", "csv"):
                    out = work / f"out_{rep}_{name.replace(' ', '_')}{'.csv' if out_kind == 'csv' else '.mcap'}"
                    t0 = time.perf_counter()
                    code = main(["-q", "bag", "run", str(bag), "--image-topic", "/camera/image_raw", "--map", str(map_path), "-o", str(out)])
                    runs.setdefault(f"{name} -> {out_kind}", []).append(time.perf_counter() - t0)
                    assert code == 0
        base_s = statistics.median(base)
        result = {
            "frames": args.frames,
            "size": "640x480",
            "detector": "orb",
            "map_features": len(fmap),
            "compass_alone_s": round(base_s, 3),
            "compass_alone_fps": round(args.frames / base_s, 1),
            "runs": {
                k: {"s": round(statistics.median(v), 3), "fps": round(args.frames / statistics.median(v), 1),
                    "ratio": round(statistics.median(v) / base_s, 3)}
                for k, v in runs.items()
            },
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"compass alone: {result['compass_alone_fps']} fps ({args.frames} frames 640x480 ORB, median of {args.repeats})")
    print(f"{'bag run':<28} {'fps':>7} {'ratio to compass alone':>24}")
    for k, v in result["runs"].items():
        print(f"{k:<28} {v['fps']:>7} {v['ratio']:>24.3f}")
    if args.output:
        args.output.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main_())
