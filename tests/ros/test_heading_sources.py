"""The heading sources' plumbing: which position prior reaches the compass; the real relative
tracker behind the adapter."""

from __future__ import annotations

import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from tests.support.images import nadir_view
from viscompass.data import DEFAULT_AERIAL, data_path
from viscompass.ros import MapHeadingSource, heading_sources


class StubCompass:
    def __init__(self) -> None:
        self.priors: list = []
        self.attitudes: list = []

    def predict(self, image, camera=None, position_prior=None, attitude=None):
        self.priors.append(position_prior)
        self.attitudes.append(attitude)
        estimate = SimpleNamespace(heading=1.0, confidence=0.8, heading_std=0.01, matches=30, p_opponent_half=0.9)
        points, votes = np.array([[3.0, 4.0]], np.float32), np.array([1.0])
        return SimpleNamespace(
            estimate=estimate, position=(1.0, 2.0), position_cov=np.eye(2) * 0.01, method="pose", points=points, votes=votes
        )


def test_a_frame_prior_wins_over_the_sources_fixed_one():
    compass = StubCompass()
    source = MapHeadingSource(compass, position_prior=(0.0, 0.0, 3.0))  # type: ignore[arg-type]
    image = np.zeros((8, 8), np.uint8)
    source.read(image, 0.0)
    reading = source.read(image, 0.1, None, (1.0, 2.0, 0.2))
    assert compass.priors == [(0.0, 0.0, 3.0), (1.0, 2.0, 0.2)]
    assert reading.position == (1.0, 2.0) and reading.method == "pose" and math.isclose(reading.angle, 1.0)
    assert reading.points.tolist() == [[3.0, 4.0]] and reading.votes.tolist() == [1.0]  # for the debug views
    source.read(image, 0.2, None, None, attitude=(0.3, -0.1))  # a frame's own attitude (from tf) reaches the compass
    assert compass.attitudes == [None, None, (0.3, -0.1)]


YAWS = [3.0 * k for k in range(12)]


@pytest.fixture(scope="module")
def photo():
    return cv2.imread(str(data_path(DEFAULT_AERIAL)))


def test_adapter_reads_the_real_tracker(photo) -> None:
    source = heading_sources.relative_source("pl")
    readings = [source.read(nadir_view(photo, yaw), k / 30) for k, yaw in enumerate(YAWS[:4])]
    assert all(r.relative and r.p_opponent_half is None for r in readings)
    assert [math.degrees(r.angle) for r in readings] == pytest.approx(YAWS[:4], abs=0.05)
    assert readings[0].method == "keyframe" and readings[1].confidence > 0.5 and 0 < readings[1].angle_std < 0.01
    black = source.read(np.zeros((480, 640, 3), np.uint8), 0.2)
    assert black.confidence == 0.0 and black.angle == readings[-1].angle  # no increment, no jump
