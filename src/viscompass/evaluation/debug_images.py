"""The seed's matcher debug images: matched features coloured by the heading they vote for."""

from __future__ import annotations

import math
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from ..absolute.compass import Prediction
from ..geometry import angle_diff
from ..images import draw_text_box


def vote_colour(vote: float) -> tuple[int, int, int]:
    """BGR colour of a heading vote: hue = heading (red = 0, the opponent goal)."""
    hue = int(round(math.degrees(vote) % 360.0 / 2.0)) % 180
    bgr = cv2.cvtColor(np.array([[[hue, 255, 255]]], dtype=np.uint8), cv2.COLOR_HSV2BGR)[0, 0]
    return int(bgr[0]), int(bgr[1]), int(bgr[2])


def draw_prediction(
    image: NDArray[np.uint8], prediction: Prediction, window: float = math.radians(5.0), lines: list[str] | None = None
) -> NDArray[np.uint8]:
    """Matched features as circles coloured by their vote (filled = agrees with the answer), and a text band:
    ``lines``, or by default the heading, confidence, P(facing the opponent half) and match count."""
    canvas = image.copy() if image.ndim == 3 else cast(NDArray[np.uint8], cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
    heading = prediction.heading
    for (x, y), vote in zip(prediction.points, prediction.votes):
        agrees = heading is not None and abs(float(angle_diff(vote, heading))) < window
        cv2.circle(canvas, (int(round(x)), int(round(y))), 5, vote_colour(float(vote)), -1 if agrees else 1, cv2.LINE_AA)
    est = prediction.estimate
    text = (
        "no answer"
        if heading is None
        else f"heading {math.degrees(heading):6.1f} deg  conf {est.confidence:.2f}  P(opp) {est.p_opponent_half:.2f}"
    )
    text += f"  matches {est.matches}"
    return draw_text_box(canvas, [text] if lines is None else lines)
