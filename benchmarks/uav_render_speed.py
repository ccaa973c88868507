"""Rendering speed of the UAV test sequences, in memory, against one bare warp per frame.

    python benchmarks/uav_render_speed.py PHOTO --gsd 0.16 [--seconds 5] [--size 640x480]

Prints frames/s per scenario and light level, and the same run's frames/s of a bare
``cv2.warpPerspective`` of the photo (the floor any homography renderer pays).
"""

from __future__ import annotations

import argparse
import time

import cv2

from viscompass.cli.options import parse_size
from viscompass.images import read_image
from viscompass.synthetic.uav.flight import LIGHT_NAMES, SCENARIOS, UavSequenceSpec, plan_uav_flight, render_uav_sequence


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("photo")
    parser.add_argument("--gsd", type=float, required=True)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--size", default="640x480")
    args = parser.parse_args()
    photo = read_image(args.photo)
    size = parse_size(args.size)
    spec = UavSequenceSpec(seconds=args.seconds, size=size)
    h = plan_uav_flight((photo.shape[1], photo.shape[0]), spec, args.gsd).homography(0.0)  # the sequences' view
    start = time.perf_counter()
    for _ in range(spec.frame_count):
        cv2.warpPerspective(photo, h, size, flags=cv2.INTER_LINEAR)
    warp_fps = spec.frame_count / (time.perf_counter() - start)
    print(f"bare warpPerspective: {warp_fps:.0f} frames/s")
    for scenario in SCENARIOS:
        for light in LIGHT_NAMES:
            spec = UavSequenceSpec(scenario, light, args.seconds, size=size)
            start = time.perf_counter()
            count = sum(1 for _ in render_uav_sequence(photo, spec, args.gsd))
            fps = count / (time.perf_counter() - start)
            print(f"{spec.name:12s} {fps:6.0f} frames/s  ({fps / warp_fps:.2f} x bare warp, {count} frames)")


if __name__ == "__main__":
    main()
