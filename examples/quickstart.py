"""The Python API end to end: render views, build a map, save and load it, predict.

    python examples/quickstart.py [OUT_DIR]

Views are rendered from the CC0 360-degree photograph shipped with viscompass, so this runs
anywhere. With your own robot, replace the rendered images by camera frames at known headings.
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

from viscompass.absolute import AbsoluteCompass, MapView, build_feature_map, compact_map, load_map, save_map
from viscompass.camera import CameraModel
from viscompass.data import DEFAULT_PANORAMA, data_path
from viscompass.features import create_detector
from viscompass.images import read_image
from viscompass.synthetic.panorama import random_jitter, render_view


def main(out_dir: Path, size: tuple[int, int] = (640, 480), queries: int = 5) -> list[tuple[float, float | None, float]]:
    """Returns (true heading, predicted heading, confidence) in degrees for each query view."""
    import numpy as np

    panorama = read_image(data_path(DEFAULT_PANORAMA))
    camera = CameraModel.from_fov(size[0], size[1], hfov_deg=70.0)
    views = [
        MapView(f"view_{i:02d}", math.radians(22.5 * i), (lambda h=math.radians(22.5 * i): render_view(panorama, camera, h)))
        for i in range(16)
    ]
    fmap = compact_map(build_feature_map(views, create_detector("orb", max_features=1000), camera))
    save_map(fmap, out_dir / "quickstart.vcmap")
    print(f"saved the map to {out_dir / 'quickstart.vcmap'}")

    compass = AbsoluteCompass(load_map(out_dir / "quickstart.vcmap", detector="orb"))
    rng = np.random.default_rng(0)
    results = []
    for _ in range(queries):
        truth = float(rng.uniform(0.0, 360.0))
        frame = render_view(panorama, camera, math.radians(truth), random_jitter(rng), rng)
        prediction = compass.predict(frame)
        results.append((truth, prediction.heading_deg, prediction.confidence))
        heading = "none" if prediction.heading_deg is None else f"{prediction.heading_deg:7.2f}"
        print(
            f"true {truth:7.2f}  predicted {heading}  confidence {prediction.confidence:.3f}  "
            f"P(opponent half) {prediction.estimate.p_opponent_half:.3f}"
        )
    return results


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="viscompass-"))
    target.mkdir(parents=True, exist_ok=True)
    main(target)
