"""``pl`` under a tilt change, with the features on one side of the image (a uniform field beside a wood)."""

import math

import cv2
import numpy as np
import pytest

from tests.support.images import nadir_view
from viscompass.relative import Similarity
from viscompass.relative.point_line import PointLineMethod, PointLineSettings
from viscompass.relative.similarity import fit_similarity


def _turned_and_pitched(image: np.ndarray, yaw_deg: float, pitch_deg: float, f: float = 686.0) -> tuple[np.ndarray, Similarity]:
    """``image`` seen by a camera that yawed by ``yaw_deg`` and pitched by ``pitch_deg`` (homography K R K^-1),
    and the similarity closest to that motion (the tracker's prior)."""
    h, w = image.shape
    k = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    a, b = math.radians(yaw_deg), math.radians(pitch_deg)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    hom = k @ rx @ rz @ np.linalg.inv(k)
    grid = np.stack(np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 7)), axis=-1).reshape(-1, 2)
    moved = cv2.perspectiveTransform(grid.reshape(-1, 1, 2), hom).reshape(-1, 2)
    return cv2.warpPerspective(image, hom, (w, h), borderValue=110), fit_similarity(grid, moved, a)


@pytest.mark.parametrize("pitch", [-3.0, 3.0])
def test_a_pitch_change_does_not_leak_into_the_yaw_when_features_sit_on_one_side(aerial, pitch):
    key_image = nadir_view(aerial, 0.0)
    key_image[:, :400] = 110  # a uniform field: texture only on the right
    current, prior = _turned_and_pitched(key_image, 6.0, pitch)
    errors = {}
    for tilt in (True, False):
        method = PointLineMethod(PointLineSettings(tilt=tilt))
        key = method.keyframe(key_image)
        assert key is not None
        increment = method.estimate(key, current, prior)
        assert increment is not None
        errors[tilt] = math.degrees(increment.yaw) - 6.0
    assert abs(errors[True]) < 0.05
    assert abs(errors[False]) > 0.2  # the bias of the constant model (about delta * x / 2f)
