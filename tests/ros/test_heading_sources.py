"""The heading sources' plumbing: which position prior reaches the compass."""

import math
from types import SimpleNamespace

import numpy as np

from viscompass.ros.heading_sources import MapHeadingSource


class StubCompass:
    def __init__(self) -> None:
        self.priors: list = []

    def predict(self, image, camera=None, position_prior=None):
        self.priors.append(position_prior)
        estimate = SimpleNamespace(heading=1.0, confidence=0.8, heading_std=0.01, matches=30, p_opponent_half=0.9)
        return SimpleNamespace(estimate=estimate, position=(1.0, 2.0), position_cov=np.eye(2) * 0.01, method="pose")


def test_a_frame_prior_wins_over_the_sources_fixed_one():
    compass = StubCompass()
    source = MapHeadingSource(compass, position_prior=(0.0, 0.0, 3.0))  # type: ignore[arg-type]
    image = np.zeros((8, 8), np.uint8)
    source.read(image, 0.0)
    reading = source.read(image, 0.1, None, (1.0, 2.0, 0.2))
    assert compass.priors == [(0.0, 0.0, 3.0), (1.0, 2.0, 0.2)]
    assert reading.position == (1.0, 2.0) and reading.method == "pose" and math.isclose(reading.yaw, 1.0)
