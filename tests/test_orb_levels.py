"""The level-by-level ORB gives exactly what one cv2.ORB call gives."""

import math

import cv2
import numpy as np
import pytest

from viscompass.data import data_path
from viscompass.orb_levels import LevelwiseOrb, level_budgets


def _one_call(gray, mask, n, scale_factor=1.2, n_levels=8, edge=31, fast=20):
    orb = cv2.ORB.create(nfeatures=n, scaleFactor=scale_factor, nlevels=n_levels, edgeThreshold=edge, fastThreshold=fast)
    keypoints, descriptors = orb.detectAndCompute(gray, mask)
    if not keypoints:
        return None
    return (
        np.asarray(cv2.KeyPoint.convert(keypoints), np.float32).reshape(-1, 2),
        descriptors,
        np.array([k.response for k in keypoints], np.float32),
        np.array([k.size for k in keypoints], np.float32),
    )


def _photos():
    """Grey crops of the shipped photographs (a panorama, an aerial frame, the hall's walls)."""
    names = ["panoramas/blender-courtyard.jpg", "aerial/neon-yellowstone-road.jpg", "hall/wall_north.jpg", "hall/boards.jpg"]
    return {name: cv2.imread(str(data_path(name)), cv2.IMREAD_GRAYSCALE) for name in names}


@pytest.mark.parametrize("size", [(640, 480), (320, 240), (123, 97), (61, 61)])
@pytest.mark.parametrize("threads", [2, 3])
def test_the_same_features_as_one_call(size, threads) -> None:
    for name, photo in _photos().items():
        gray = cv2.resize(photo, size, interpolation=cv2.INTER_AREA)
        mask = np.zeros_like(gray)
        mask[: size[1] * 2 // 3, size[0] // 5 :] = 255
        for n in (1000, 300, 7):
            for m in (None, mask):
                expected = _one_call(gray, m, n)
                found = LevelwiseOrb(n, 1.2, 8, 31, 20).detect(gray, m, threads)
                if expected is None:
                    assert len(found[0]) == 0, (name, size, n)
                    continue
                for what, a, b in zip(("points", "descriptors", "responses", "sizes"), expected, found):
                    assert a.dtype == b.dtype and np.array_equal(a, b), (name, size, n, m is not None, what)


def test_the_same_features_with_other_parameters() -> None:
    gray = cv2.resize(_photos()["panoramas/blender-courtyard.jpg"], (640, 320))
    for scale_factor, n_levels, edge, fast in [(1.5, 4, 15, 10), (1.1, 12, 40, 30), (2.0, 1, 31, 20)]:
        expected = _one_call(gray, None, 800, scale_factor, n_levels, edge, fast)
        found = LevelwiseOrb(800, scale_factor, n_levels, edge, fast).detect(gray, None, 2)
        assert expected is not None
        assert np.array_equal(expected[0], found[0]) and np.array_equal(expected[1], found[1])


def test_too_small_an_image_fails_as_one_call_does() -> None:
    gray = cv2.resize(_photos()["hall/boards.jpg"], (40, 40))
    with pytest.raises(cv2.error):
        cv2.ORB.create(100, 4.0, 8).detectAndCompute(gray, None)
    with pytest.raises(cv2.error):
        LevelwiseOrb(100, 4.0, 8, 31, 20).detect(gray, None, 2)


def test_level_budgets_are_orbs_geometric_series() -> None:
    budgets = level_budgets(1000, 1.2, 8)
    assert sum(budgets) == 1000 and budgets[0] == 217
    assert all(math.isclose(b / a, 1 / 1.2, rel_tol=0.02) for a, b in zip(budgets[:-2], budgets[1:-1]))
    assert level_budgets(7, 1.2, 8)[-1] >= 0
