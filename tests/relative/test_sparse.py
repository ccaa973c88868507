"""The sparse matcher on views of the shipped aerial photo far apart, and on real survey frames."""

import math

import cv2
import numpy as np
import pytest

from tests.support.datasets import shared
from tests.support.images import nadir_view
from viscompass.relative import RelativeTracker, Similarity, SparseFallback, SparseMethod, TrackerSettings
from viscompass.relative.sparse import fit_homography, guided_matches, inlier_spread, mutual_ratio_matches

BLACK = np.zeros((480, 640), np.uint8)


def test_a_large_rotation_and_translation_is_measured_with_confidence(aerial):
    method = SparseMethod()
    key = method.keyframe(nadir_view(aerial, 0.0))
    inc = method.estimate(key, nadir_view(aerial, 38.0, dx=160.0, dy=-90.0), Similarity())
    assert inc is not None and math.degrees(inc.yaw) == pytest.approx(38.0, abs=0.2)
    assert inc.confidence > 0.5 and math.degrees(inc.std) < 0.5 and inc.tracked >= 50
    assert math.degrees(inc.motion.yaw) == pytest.approx(38.0, abs=0.2)


def test_frames_that_share_nothing_are_told_apart_from_a_poor_frame(aerial):
    method = SparseMethod()
    key = method.keyframe(nadir_view(aerial, 0.0, dx=-300.0, dy=-260.0))
    assert method.estimate(key, nadir_view(aerial, 0.0, dx=300.0, dy=260.0), Similarity()) is None
    assert method.no_overlap
    assert method.estimate(key, BLACK, Similarity()) is None and not method.no_overlap
    assert method.keyframe(BLACK) is None


def test_mutual_matching_drops_one_to_many_matches():
    a = np.array([[0], [255], [15], [240]], np.uint8)
    i, j = mutual_ratio_matches(a, np.array([[0], [0], [255], [240]], np.uint8), 0.8)
    assert i.tolist() == [1, 3] and j.tolist() == [2, 3]  # query 0 has two equal neighbours: no ratio, no match
    assert [x.size for x in mutual_ratio_matches(a[:1], a, 0.8)] == [0, 0]


def test_guided_matching_only_looks_near_the_prediction():
    d = np.array([[0], [255]], np.uint8)
    points = np.array([[100.0, 100.0], [10.0, 10.0]])
    assert [x.tolist() for x in guided_matches(np.array([[12.0, 10.0]]), d[:1], points, d, 5.0, 0.9)] == [
        [],
        [],
    ]  # too far in bits
    assert [x.tolist() for x in guided_matches(np.array([[50.0, 50.0]]), d[:1], points, d, 5.0, 0.9)] == [[], []]  # nothing near
    assert [x.tolist() for x in guided_matches(np.array([[98.0, 101.0]]), d[:1], points, d, 5.0, 0.9)] == [[0], [0]]


def test_a_mirroring_fit_is_refused_and_spread_is_relative_to_the_diagonal():
    rng = np.random.default_rng(1)
    k = rng.uniform(0, 400, (40, 2))
    assert fit_homography(k, k * [-1.0, 1.0] + [400.0, 0.0], 3.0, 2.0) is None
    h, inliers = fit_homography(k, k + [5.0, -3.0], 3.0, 2.0)
    assert inliers.all() and np.allclose(h[:2, 2], [5.0, -3.0], atol=1e-6)
    assert inlier_spread(np.empty((0, 2)), 640, 480) == 0.0


def test_the_tracker_follows_jumps_and_reanchors_across_a_gap(aerial):
    yaws = [0.0, 30.0, 65.0, 95.0]
    tracker = RelativeTracker(TrackerSettings(sparse="on"))
    out = [tracker.update(nadir_view(aerial, y, dx=90.0 * k, dy=-40.0 * k)) for k, y in enumerate(yaws)]
    assert [math.degrees(e.yaw) for e in out] == pytest.approx(yaws, abs=0.3)
    assert min(e.confidence for e in out[1:]) > 0.5
    gap = tracker.update(nadir_view(aerial, 95.0, dx=-330.0, dy=260.0))  # another part of the field
    assert gap.status == "no-overlap" and gap.confidence == 0.0 and gap.yaw == out[-1].yaw and gap.keyframe
    after = tracker.update(nadir_view(aerial, 115.0, dx=-300.0, dy=260.0))
    assert after.confidence > 0.3 and math.degrees(after.yaw - gap.yaw) == pytest.approx(20.0, abs=0.3)


def test_auto_uses_descriptors_only_where_the_flow_fails(aerial):
    views = [nadir_view(aerial, y, dx=dx) for y, dx in ((0.0, 0.0), (1.0, 2.0), (70.0, 150.0))]
    auto = RelativeTracker(TrackerSettings(method="pl", sparse="auto"))
    method = auto.method
    assert isinstance(method, SparseFallback)
    auto.update(views[0])
    auto.update(views[1])
    assert not method.sparse_mode  # the small step went to the dense method
    jump = auto.update(views[2])
    assert math.degrees(jump.yaw) == pytest.approx(70.0, abs=0.3) and method.sparse_mode
    off = RelativeTracker(TrackerSettings(method="pl", sparse="off"))
    results = [off.update(v) for v in views]
    assert results[2].confidence == 0.0 or abs(math.degrees(results[2].yaw) - 70.0) > 1.0


def test_real_survey_frames_against_opencv_alone():
    frames_dir = shared("aerial", "seneca", "frames")
    picks = [27, 28, 29, 30, 31, 8, 9]  # a straight leg, then the start of a turn with no overlap
    frames = [cv2.imread(str(frames_dir / f"{i:06d}.jpg"), cv2.IMREAD_GRAYSCALE) for i in picks]
    method = SparseMethod()
    orb, bf = cv2.ORB.create(3000), cv2.BFMatcher(cv2.NORM_HAMMING)
    for a, b in zip(frames[:4], frames[1:5]):
        inc = method.estimate(method.keyframe(a), b, Similarity())
        (ka, da), (kb, db) = orb.detectAndCompute(a, None), orb.detectAndCompute(b, None)
        good = [m for m, n in bf.knnMatch(da, db, k=2) if m.distance < 0.8 * n.distance]
        pa, pb = (
            np.float32([k[i].pt for i in idx]) for k, idx in ((ka, [m.queryIdx for m in good]), (kb, [m.trainIdx for m in good]))
        )
        matrix, _ = cv2.estimateAffinePartial2D(pa, pb, method=cv2.RANSAC)
        assert inc is not None and inc.confidence > 0.2
        assert math.degrees(inc.yaw) == pytest.approx(math.degrees(math.atan2(matrix[1, 0], matrix[0, 0])), abs=1.5)
    assert method.estimate(method.keyframe(frames[5]), frames[6], Similarity()) is None and method.no_overlap
