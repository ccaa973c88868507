"""The landmark pose's heading std covers the real error (issue 13, part 3)."""

import math

import numpy as np
import pytest

from viscompass.absolute.estimators import DEFAULT_STD_FLOOR
from viscompass.absolute.feature_map import LandmarkTable
from viscompass.absolute.planar import predicted_bearings
from viscompass.absolute.pose_estimator import honest_covariance, small_sample_factor, solve_pose
from viscompass.geometry import angle_diff


def test_small_sample_factor_follows_students_t():
    assert small_sample_factor(0) == small_sample_factor(1) == 4.0
    assert small_sample_factor(2) == pytest.approx(4.303 / 1.96)
    assert small_sample_factor(10) == pytest.approx(2.228 / 1.96)
    assert 1.0 < small_sample_factor(200) < 1.01
    assert all(small_sample_factor(d) >= small_sample_factor(d + 1) for d in range(1, 60))


def test_honest_covariance_scales_by_the_robust_spread_and_adds_the_floor():
    cov = np.diag([1e-4, 1e-4, 1e-6])
    calm = honest_covariance(cov, np.full(40, 0.5), dof=37)  # residuals below their sigmas: no shrinking
    assert calm[0, 0] == pytest.approx(1e-4 * small_sample_factor(37) ** 2)
    assert calm[2, 2] == pytest.approx(1e-6 * small_sample_factor(37) ** 2 + DEFAULT_STD_FLOOR**2)
    wide = honest_covariance(cov, np.r_[np.full(30, 3.0), np.zeros(10)], dof=37)  # a MAD of 3 sigma
    assert wide[0, 0] / calm[0, 0] == pytest.approx(max(1.4826 * 3.0, math.sqrt(9.0 * 30 / 37)) ** 2)


@pytest.mark.parametrize(("noise_deg", "share"), [(1.0, 0.85), (2.0, 0.70)])
def test_the_pose_heading_std_covers_the_error_when_bearings_are_noisier_than_assumed(noise_deg, share):
    """Bearings 2x and 4x noisier than the solver's 0.5 degree, 6-12 landmarks at 4-20 m: 2 std
    covers the error in >= 85% and >= 70% of the poses (before the robust scale: 84% and 47%).
    At 2 degrees the inlier threshold (also 2 degrees) truncates the residuals and RANSAC picks
    the subset that fits best, so even the robust scale of all matches understates the noise."""
    rng = np.random.default_rng(0)
    covered, answered = 0, 0
    for _ in range(120):
        n = int(rng.integers(6, 13))
        xy = rng.uniform([-8.0, 4.0], [8.0, 20.0], (n, 2))
        table = LandmarkTable(np.arange(n, dtype=np.int32), xy, np.tile([1e-4, 0.0, 1e-4], (n, 1)), np.full(n, 2, np.int32))
        bearings = predicted_bearings(xy, 0.0, 0.0, 1.5) + rng.normal(0.0, math.radians(noise_deg), n)
        answer = solve_pose(table, np.arange(n), np.asarray(angle_diff(bearings, 0.0)), area=((-5.0, -5.0), (5.0, 5.0)))
        if answer is None:
            continue
        answered += 1
        error = abs(float(angle_diff(answer.pose.heading, 1.5)))
        covered += int(error <= 2.0 * answer.pose.heading_std)
    assert answered >= 60
    assert covered / answered >= share
