"""The coarse position from the recording positions of agreeing matches, on a hand-made map."""

import math

import numpy as np

from viscompass.absolute.coarse_position import RecordingPositions
from viscompass.absolute.feature_map import FeatureMap, MapImage
from viscompass.camera import CameraModel


def _map(positions: list[tuple[float | None, float | None]], per_image: int = 4) -> FeatureMap:
    n = len(positions) * per_image
    return FeatureMap(
        detector={"name": "orb", "params": {}},
        descriptors=np.zeros((n, 32), np.uint8),
        world_bearings=np.zeros(n),
        image_bearings=np.zeros(n, np.float32),
        elevations=np.zeros(n, np.float32),
        points=np.zeros((n, 2), np.float32),
        image_ids=np.repeat(np.arange(len(positions)), per_image).astype(np.int32),
        images=[MapImage(f"i{k}", 0.0, x, y) for k, (x, y) in enumerate(positions)],
        cameras=[CameraModel.from_fov(64, 48, 60.0)],
    )


def test_the_position_with_most_agreeing_votes_wins():
    fmap = _map([(0.0, 0.0), (2.0, 0.0), (0.0, 2.0), (2.0, 2.0)])
    rec = RecordingPositions(fmap, np.arange(len(fmap)))
    assert rec.sigma == 1.0  # half the spacing
    matched = np.array([0, 1, 4, 5, 6, 12])  # 2 votes from image 0, 3 from image 1, 1 from image 3
    votes = np.array([0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    assert rec.coarse(matched, votes, 0.1, math.radians(5.0)) == (2.0, 0.0, 1.0)
    far = votes.copy()
    far[2:5] = 2.0  # image 1's votes disagree with the heading: they do not count
    assert rec.coarse(matched, far, 0.1, math.radians(5.0)) == (0.0, 0.0, 1.0)
    assert rec.coarse(matched, far, 0.1, math.radians(5.0), min_votes=4) is None  # only 3 agree
    assert rec.area() == ((-2.0, -2.0), (4.0, 4.0))


def test_one_position_or_none_gives_no_coarse_position():
    fmap = _map([(1.0, 1.0), (1.0, 1.0), (None, None)])
    rec = RecordingPositions(fmap, np.arange(len(fmap)))
    assert len(rec) == 1 and rec.area() is None
    assert rec.coarse(np.arange(8), np.zeros(8), 0.0, 0.1) is None
    assert list(rec.of_row[8:]) == [-1] * 4  # the image without a position


def test_parallax_std_is_the_shift_of_a_point_seen_from_sigma_away():
    fmap = _map([(0.0, 0.0), (2.0, 0.0), (0.0, 2.0), (2.0, 2.0)])
    rec = RecordingPositions(fmap, np.arange(len(fmap)))
    landmarks = np.array([[0.0, 1.0], [0.0, 5.0], [12.0, 0.0]])  # ranges 1, 5 and 10 m from their positions
    std = rec.parallax_std(np.array([0, 1, 5]), landmarks)
    assert math.isclose(std, math.atan(1.0 / 5.0))  # the median; sigma = 1 m
    assert rec.parallax_std(np.array([], np.intp), np.zeros((0, 2))) == 0.0


def test_typical_parallax_std_without_matched_landmarks_uses_the_whole_map():
    fmap = _map([(0.0, 0.0), (2.0, 0.0), (0.0, 2.0), (2.0, 2.0)])
    rec = RecordingPositions(fmap, np.arange(len(fmap)))
    landmarks = np.array([[0.0, -1.0], [0.0, -5.0], [0.0, -10.0]])  # 1, 5, 10 m from the nearest position
    assert math.isclose(rec.typical_parallax_std(landmarks), math.atan(1.0 / 5.0))
    assert rec.typical_parallax_std(np.zeros((0, 2))) == 0.0
    single = RecordingPositions(_map([(0.0, 0.0)]), np.arange(4))
    assert single.typical_parallax_std(landmarks) == 0.0
