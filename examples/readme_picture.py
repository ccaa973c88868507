"""The README's picture: a test view of the built-in RoboCup hall with the compass's matched features and answer.

Renders a 16-view map at the centre of the field and one test view about 1 m away with game
conditions, predicts it, and draws the matched features (coloured by the heading each votes
for) and the answer. ``python examples/readme_picture.py docs/images/hall_view.jpg``
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np

from viscompass.absolute import AbsoluteCompass, MapView, build_feature_map, compact_map
from viscompass.camera import CameraModel
from viscompass.evaluation.debug_images import draw_prediction
from viscompass.features import create_detector
from viscompass.synthetic.hall import HallScene, random_game_conditions

TRUE_HEADING_DEG = 20.0
POSITION = (1.0, -0.5)


def main(out: Path, size: tuple[int, int] = (480, 360)) -> tuple[float, float | None, float]:
    """Write the picture to ``out``; returns (true heading, predicted heading, confidence) in degrees."""
    scene = HallScene(seed=0)
    camera = CameraModel.from_fov(size[0], size[1], 70.0)
    views = [
        MapView(f"map_{k:02d}", math.radians(22.5 * k), (lambda h=math.radians(22.5 * k): scene.render(camera, 0.0, 0.0, h)))
        for k in range(16)
    ]
    compass = AbsoluteCompass(compact_map(build_feature_map(views, create_detector("orb", max_features=1000), camera)))
    rng = np.random.default_rng(4)
    frame = scene.render(camera, *POSITION, math.radians(TRUE_HEADING_DEG), random_game_conditions(rng, scene.config), rng)
    prediction = compass.predict(frame)
    lines = None
    if prediction.heading is not None:
        est = prediction.estimate
        lines = [
            f"heading {prediction.heading_deg:.1f} deg +- {math.degrees(est.heading_std):.1f} (true {TRUE_HEADING_DEG:.1f})",
            f"confidence {est.confidence:.2f}, P(facing the opponent half) {est.p_opponent_half:.2f}",
            f"{est.matches} matches",
        ]
    picture = draw_prediction(frame, prediction, lines=lines)
    ok, png = cv2.imencode(out.suffix or ".jpg", picture, [cv2.IMWRITE_JPEG_QUALITY, 85])
    assert ok
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(png.tobytes())
    answer = "none" if prediction.heading_deg is None else f"{prediction.heading_deg:.1f}"
    print(f"wrote {out}: true heading {TRUE_HEADING_DEG:.1f}, answer {answer}, confidence {prediction.confidence:.2f}")
    return TRUE_HEADING_DEG, prediction.heading_deg, prediction.confidence


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/images/hall_view.jpg"))
