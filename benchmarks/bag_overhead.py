"""Bag processing against the compass alone: does ``bag run`` keep up with a 30 Hz camera?

Renders a 640x480 camera stream (70-degree field of view, random headings, light, blur, noise)
from the shipped CC0 panorama, writes it as a real bag with ``rosbags`` (with camera_info and
tf), builds a 16-view ORB map, then times, interleaved and repeated:

- **baseline**: the compass itself: load the map, build the compass (its search index), and
  ``AbsoluteCompass.predict`` over the same frames, already decoded in memory;
- **bag run**: ``viscompass bag run`` reading, decoding, running and writing (bag and CSV out).

The ratio ``bag run / baseline`` is the overhead of bag I/O and decoding (target < 1.2).

    python benchmarks/bag_overhead.py [--frames 150] [--repeats 5] [-o results/bag_overhead.json]
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import courtyard, write_json  # noqa: E402
from tests.support.bags import Frame, write_bag  # noqa: E402  (the tests' bag writer: real rosbags bags)
from viscompass.absolute import (  # noqa: E402
    AbsoluteCompass,  # noqa: E402
    load_map,
    save_map,
)
from viscompass.cli import main  # noqa: E402


def main_(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150, help="frames in the bag (default 150 = 5 s at 30 Hz)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    camera, fmap, images, headings = courtyard(args.frames)
    frames = [Frame(i / 30, img, math.radians(h)) for i, (img, h) in enumerate(zip(images, headings))]
    work = Path(tempfile.mkdtemp(prefix="vc_bag_bench_"))
    try:
        map_path = work / "map.vcmap"
        save_map(fmap, map_path)
        bags = {
            "sqlite3 raw bgr8": write_bag(work / "raw_sqlite3", frames, camera, fmt="sqlite3"),
            "mcap raw bgr8": write_bag(work / "raw_mcap", frames, camera, fmt="mcap"),
            "mcap jpeg": write_bag(
                work / "jpeg_mcap", [Frame(f.t, f.image, f.heading, compressed=True) for f in frames], camera, fmt="mcap"
            ),
        }
        AbsoluteCompass(load_map(map_path)).predict(images[0])  # warm up
        wall: dict[str, list[float]] = {}
        cpu: dict[str, list[float]] = {}

        paired: dict[str, list[float]] = {}  # each bag run over the baseline run just before it

        def timed(name: str, fn) -> None:
            w0, c0 = time.perf_counter(), time.process_time()
            fn()
            wall.setdefault(name, []).append(time.perf_counter() - w0)
            cpu.setdefault(name, []).append(time.process_time() - c0)
            if name != "compass alone":
                paired.setdefault(name, []).append(wall[name][-1] / wall["compass alone"][-1])

        def alone() -> None:
            compass = AbsoluteCompass(load_map(map_path))
            for img in images:
                compass.predict(img)

        def bag_run(bag: Path, out: Path, extra: list[str]) -> None:
            argv = [
                "-q",
                "bag",
                "run",
                str(bag),
                "--image-topic",
                "/camera/image_raw",
                "--map",
                str(map_path),
                "-o",
                str(out),
                *extra,
            ]
            assert main(argv) == 0

        for rep in range(args.repeats):  # interleaved, so both sides see the same machine load
            for name, bag in bags.items():
                for kind in ("bag", "csv", "compass topics only") if name == "mcap raw bgr8" else ("bag",):
                    timed("compass alone", alone)
                    out = work / f"out_{rep}_{name.replace(' ', '_')}_{len(kind)}{'.csv' if kind == 'csv' else '.mcap'}"
                    extra = ["--compass-topics-only"] if kind == "compass topics only" else []
                    timed(f"{name} -> {kind}", lambda bag=bag, out=out, extra=extra: bag_run(bag, out, extra))
        base_wall, base_cpu = min(wall["compass alone"]), min(cpu["compass alone"])
        result = {
            "frames": args.frames,
            "size": "640x480",
            "detector": "orb",
            "map_features": len(fmap),
            "repeats": args.repeats,
            "load_average_1_5_15": [round(v, 2) for v in os.getloadavg()],  # other jobs on this 2-core machine
            "statistic": "paired: median over repeats of (bag run / the baseline run just before it); min: min / min",
            "compass_alone": {
                "wall_s": round(base_wall, 3),
                "fps": round(args.frames / base_wall, 1),
                "cpu_s": round(base_cpu, 3),
            },
            "runs": {
                k: {
                    "wall_s": round(min(v), 3),
                    "fps": round(args.frames / min(v), 1),
                    "paired_wall_ratio": round(statistics.median(paired[k]), 3),
                    "min_wall_ratio": round(min(v) / base_wall, 3),
                    "min_cpu_ratio": round(min(cpu[k]) / base_cpu, 3),
                }
                for k, v in wall.items()
                if k != "compass alone"
            },
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    base = result["compass_alone"]
    print(f"compass alone: {base['fps']} fps ({args.frames} frames 640x480 ORB, min of {args.repeats}, interleaved)")
    print(f"{'bag run':<36} {'fps':>7} {'paired wall ratio':>18} {'min wall ratio':>15} {'min cpu ratio':>14}")
    for k, v in result["runs"].items():
        print(f"{k:<36} {v['fps']:>7} {v['paired_wall_ratio']:>18.3f} {v['min_wall_ratio']:>15.3f} {v['min_cpu_ratio']:>14.3f}")
    if args.output:
        write_json(args.output, result)
    return 0


if __name__ == "__main__":
    sys.exit(main_())
