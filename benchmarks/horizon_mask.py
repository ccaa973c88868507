"""Does the horizon mask help? Heading error and confidence with and without it.

For every 360-degree photograph in a folder, a level camera and one pitched down (a humanoid's
head), a 16-view map and random game-like test views: median error, share within 10 degrees,
median confidence and the share of images without an answer, per horizon setting.

    python benchmarks/horizon_mask.py --panoramas ../shared/data/panoramas --detector orb

No answer counts as a 180-degree error.
"""

from __future__ import annotations

import argparse
import math
import zlib
from pathlib import Path

import numpy as np

from viscompass.absolute.compaction import compact_map
from viscompass.absolute.compass import AbsoluteCompass, CompassSettings
from viscompass.absolute.feature_map import MapView, build_feature_map
from viscompass.camera import CameraModel, CameraMount
from viscompass.errors import ViscompassError
from viscompass.features import create_detector
from viscompass.geometry import angle_diff
from viscompass.io.images import read_image
from viscompass.synthetic.panorama import random_jitter, render_view

SETTINGS = {"off": None, "-5": -5.0, "0": 0.0, "+5": 5.0}


def run_panorama(path: Path, pitch_deg: float, detector: str, frames: int) -> dict[str, list[tuple[float, float]]]:
    """(error_deg, confidence) per test view and horizon setting."""
    pano = read_image(path)
    camera = CameraModel.from_fov(640, 480, 70.0, CameraMount(pitch=math.radians(pitch_deg)))
    views = [
        MapView(str(i), math.radians(22.5 * i), (lambda h=math.radians(22.5 * i): render_view(pano, camera, h)))
        for i in range(16)
    ]
    fmap = compact_map(build_feature_map(views, create_detector(detector), camera))
    rng = np.random.default_rng(zlib.crc32(f"{path.name}:{pitch_deg}".encode()))
    tests = []
    for _ in range(frames):
        heading = float(rng.uniform(0, 2 * math.pi))
        tests.append((render_view(pano, camera, heading, random_jitter(rng), rng), heading))
    out: dict[str, list[tuple[float, float]]] = {}
    for name, deg in SETTINGS.items():
        compass = AbsoluteCompass(fmap, CompassSettings(min_elevation=None if deg is None else math.radians(deg)))
        rows = []
        for image, heading in tests:
            p = compass.predict(image)
            err = 180.0 if p.heading is None else abs(math.degrees(float(angle_diff(p.heading, heading))))
            rows.append((err, p.confidence))
        out[name] = rows
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--panoramas", type=Path, required=True, help="folder of equirectangular photos")
    parser.add_argument("--detector", default="orb")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--pitches", type=float, nargs="+", default=[0.0, 15.0])
    args = parser.parse_args()
    paths = sorted(p for p in args.panoramas.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
    for pitch in args.pitches:
        pooled: dict[str, list[tuple[float, float]]] = {k: [] for k in SETTINGS}
        for path in paths:
            try:
                result = run_panorama(path, pitch, args.detector, args.frames)
            except ViscompassError as exc:
                print(f"skip {path.name} (pitch {pitch}): {exc}")
                continue
            for k, rows in result.items():
                pooled[k] += rows
        print(f"\n{args.detector}, camera pitched {pitch:+.0f} deg, {len(pooled['off'])} views")
        print(f"{'horizon':>8} {'median err':>10} {'<10 deg':>8} {'median conf':>11} {'no answer':>9}")
        for k, rows in pooled.items():
            err = np.array([r[0] for r in rows])
            conf = np.array([r[1] for r in rows])
            print(f"{k:>8} {np.median(err):9.2f}° {np.mean(err < 10):8.0%} {np.median(conf):11.3f} {np.mean(err >= 180):9.0%}")


if __name__ == "__main__":
    main()
