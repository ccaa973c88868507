import math

import numpy as np
import pytest

from viscompass.relative.increments import YawMeasurement, confidence, fuse, line_yaw, point_yaw


def rotate(points, angle):
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    return points @ rot.T


def test_point_yaw_marginalises_points_that_move_on_their_own():
    rng = np.random.default_rng(1)
    k = rng.uniform(0, 600, size=(20, 2))
    c = rotate(k, math.radians(5.0)) + [12.0, -3.0]
    c[3] += [40.0, 25.0]  # a car driving away
    c[11] += [-30.0, 10.0]
    result = point_yaw(k, c, min_length=40.0)
    assert result is not None
    assert result.measurement.yaw == pytest.approx(math.radians(5.0), abs=1e-9)
    assert not result.point_inliers[3] and not result.point_inliers[11]
    assert result.point_inliers.sum() == 18


def test_point_yaw_needs_three_points():
    assert point_yaw(np.zeros((2, 2)), np.zeros((2, 2)), 1.0) is None


def test_line_yaw_is_the_robust_weighted_mean():
    result = line_yaw(np.radians([2.0, 2.0, 2.0, 9.0]), np.array([1.0, 1.0, 1.0, 1.0]))
    assert result is not None and result.yaw == pytest.approx(math.radians(2.0)) and result.count == 3


def test_fuse_agreeing_sources_by_inverse_variance():
    p = YawMeasurement(0.010, 0.001, 30, 1.0, "points")
    lines = YawMeasurement(0.012, 0.002, 10, 1.0, "lines")
    fused = fuse(p, lines)
    assert fused is not None and fused.agree and fused.source == "points+lines"
    assert fused.yaw == pytest.approx((0.010 / 1e-6 + 0.012 / 4e-6) / (1 / 1e-6 + 1 / 4e-6))
    assert fused.std == pytest.approx(math.sqrt(1 / (1 / 1e-6 + 1 / 4e-6)))


def test_fuse_disagreeing_sources_keeps_the_better_supported_and_flags_it():
    p = YawMeasurement(0.010, 0.001, 30, 0.9, "points")
    lines = YawMeasurement(0.100, 0.001, 5, 1.0, "lines")
    fused = fuse(p, lines)
    assert fused is not None and not fused.agree and fused.yaw == 0.010 and fused.source == "points"
    agreeing = fuse(p, None)
    assert agreeing is not None and confidence(fused) == pytest.approx(0.5 * confidence(agreeing))


def test_fuse_nothing_is_none():
    assert fuse(None, None) is None


def test_confidence_grows_with_support_and_falls_with_spread():
    few = fuse(YawMeasurement(0.0, 0.0002, 3, 1.0, "points"), None)
    many = fuse(YawMeasurement(0.0, 0.0002, 60, 1.0, "points"), None)
    vague = fuse(YawMeasurement(0.0, math.radians(2.0), 60, 1.0, "points"), None)
    assert 0.0 <= confidence(vague) < 0.05 < confidence(few) < confidence(many) <= 1.0
