"""Exact tests of the planar geometry on hand-made configurations."""

import math

import numpy as np
import pytest

from viscompass.absolute.estimators import DEFAULT_STD_FLOOR
from viscompass.absolute.planar import (
    DegenerateGeometry,
    predicted_bearings,
    ransac_pose,
    refine_pose,
    resect,
    resect_two,
    triangulate,
)
from viscompass.geometry import angle_diff

LANDMARKS = np.array([[8.0, 3.0], [6.5, -4.0], [-9.0, 5.0], [-7.0, -6.5], [0.5, 7.5], [1.0, -8.0]])


def test_triangulation_is_exact_without_noise():
    point = np.array([4.0, 2.5])
    origins = np.array([[0.0, 0.0], [2.0, -1.0], [-1.5, 1.0]])
    bearings = np.arctan2(point[1] - origins[:, 1], point[0] - origins[:, 0])
    lm = triangulate(origins, bearings)
    np.testing.assert_allclose(lm.xy, point, atol=1e-9)
    assert lm.rays == 3 and np.all(np.linalg.eigvalsh(lm.cov) > 0)


def test_triangulation_uncertainty_grows_with_distance():
    near = triangulate([[0, 0], [1, 0]], [math.atan2(2, 0), math.atan2(2, -1)])
    far = triangulate([[0, 0], [1, 0]], [math.atan2(10, 0), math.atan2(10, -1)])
    assert np.trace(far.cov) > 50 * np.trace(near.cov)


@pytest.mark.parametrize(
    "origins, bearings",
    [
        ([[0, 0], [1, 0]], [0.0, 0.0]),  # parallel rays: the distance is unknown
        ([[0, 0], [1, 0]], [0.5, 0.5 + math.radians(1.0)]),  # almost parallel
        ([[0, 0], [4, 0]], [0.0, math.pi]),  # facing each other along one line
        ([[0, 0], [1, 0]], [math.radians(-100), math.radians(-80)]),  # the rays meet behind both
        ([[0, 0]], [0.0]),
    ],
)
def test_triangulation_refuses_degenerate_rays(origins, bearings):
    with pytest.raises(DegenerateGeometry):
        triangulate(origins, bearings)


def test_one_antiparallel_pair_does_not_refuse_rays_that_fix_the_point():
    """Rays from (0,0) and (10,0) face each other along one line; the ray from (5,-5) fixes the point."""
    lm = triangulate([[0, 0], [10, 0], [5, -5]], [0.0, math.pi, math.pi / 2])
    assert lm.xy == pytest.approx((5.0, 0.0), abs=1e-9) and lm.rays == 3


@pytest.mark.parametrize("count", [3, 4, 6])
@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.3), (2.5, -1.5, 4.0), (-3.0, 2.0, 1.7)])
def test_resection_recovers_the_pose_to_1e9(pose, count):
    lm = LANDMARKS[:count]
    b = predicted_bearings(lm, *pose)
    x, y, h = resect(lm, b)
    assert (x, y) == pytest.approx(pose[:2], abs=1e-9)
    assert math.remainder(h - pose[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_resection_refuses_the_danger_circle_and_collinear_points():
    # robot on the circle through the three landmarks: the inscribed angles do not fix it
    centre, radius = np.array([1.0, 1.0]), 5.0
    angles = np.radians([10.0, 120.0, 230.0])
    lm = centre + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    robot = centre + radius * np.array([math.cos(math.radians(300.0)), math.sin(math.radians(300.0))])
    with pytest.raises(DegenerateGeometry):
        resect(lm, predicted_bearings(lm, robot[0], robot[1], 0.4))
    # all landmarks on one line through the robot
    line = np.array([[1.0, 1.0], [2.0, 2.0], [4.0, 4.0]])
    with pytest.raises(DegenerateGeometry):
        resect(line, predicted_bearings(line, 0.0, 0.0, 0.0))
    with pytest.raises(DegenerateGeometry):
        resect(LANDMARKS[:2], [0.0, 1.0])


def test_refinement_with_noise_and_covariance():
    rng = np.random.default_rng(0)
    truth = (1.0, -2.0, 2.2)
    sigma = math.radians(0.5)
    b = predicted_bearings(LANDMARKS, *truth) + rng.normal(0, sigma, len(LANDMARKS))
    (x, y, h), cov = refine_pose(LANDMARKS, b, resect(LANDMARKS, b), np.full(len(b), sigma))
    assert math.hypot(x - truth[0], y - truth[1]) < 0.1
    assert abs(math.remainder(h - truth[2], 2 * math.pi)) < math.radians(0.5)
    assert cov.shape == (3, 3) and np.all(np.linalg.eigvalsh(cov) > 0)
    assert math.sqrt(cov[2, 2]) < math.radians(1.0)


def test_ransac_rejects_outliers():
    rng = np.random.default_rng(1)
    truth = (-1.5, 0.5, 5.0)
    lm = np.vstack([LANDMARKS, rng.uniform(-10, 10, (14, 2))])
    b = predicted_bearings(lm, *truth) + rng.normal(0, math.radians(0.2), len(lm))
    b[[1, 7, 8, 12]] += np.radians([40.0, -70.0, 25.0, 100.0])  # wrong matches
    pose = ransac_pose(lm, b, np.full(len(b), math.radians(0.3)))
    assert pose is not None
    assert math.hypot(pose.x - truth[0], pose.y - truth[1]) < 0.05
    assert abs(math.remainder(pose.heading - truth[2], 2 * math.pi)) < math.radians(0.2)
    assert not pose.inliers[[1, 7, 8, 12]].any() and pose.inliers.sum() == len(lm) - 4


def test_two_landmarks_suffice_with_a_position_prior():
    truth = (0.3, 0.2, 1.0)
    lm = LANDMARKS[:2]
    b = predicted_bearings(lm, *truth)
    assert ransac_pose(lm, b, np.full(2, 0.01)) is None  # not without a prior
    pose = ransac_pose(lm, b, np.full(2, 0.01), prior=(0.0, 0.0, 0.5))
    assert pose is not None
    error = abs(math.remainder(pose.heading - truth[2], 2 * math.pi))
    assert error < math.radians(3.0) and error < 3 * pose.heading_std  # the prior's offset shows in the std
    assert pose.position_sigma < 0.5
    exact = ransac_pose(lm, b, np.full(2, 0.01), prior=(*truth[:2], 0.01))  # a sharp, right prior
    assert abs(math.remainder(exact.heading - truth[2], 2 * math.pi)) < 1e-6


def test_two_bearing_solver_is_exact_at_the_prior():
    rng = np.random.default_rng(3)
    for _ in range(50):
        lm = rng.uniform(-8.0, 8.0, (2, 2))
        truth = (*rng.uniform(-3.0, 3.0, 2), rng.uniform(0.0, 2 * math.pi))
        b = predicted_bearings(lm, *truth)
        x, y, h = resect_two(lm, b, truth[:2])
        assert math.hypot(x - truth[0], y - truth[1]) < 1e-9
        assert abs(math.remainder(h - truth[2], 2 * math.pi)) < 1e-9
        # an offset prior gives the nearest pose that still sees both bearings exactly
        x, y, h = resect_two(lm, b, (truth[0] + 0.3, truth[1] - 0.2))
        np.testing.assert_allclose(angle_diff(predicted_bearings(lm, x, y, h), b), 0.0, atol=1e-9)


def test_two_bearing_solver_refuses_degenerate_pairs():
    with pytest.raises(DegenerateGeometry):
        resect_two([[1.0, 1.0], [1.0, 1.0]], [0.1, 0.2], (0.0, 0.0))  # one point twice
    with pytest.raises(DegenerateGeometry):
        resect_two([[1.0, 0.0], [2.0, 0.0]], [0.0, 0.0], (0.0, 0.0))  # robot on their line: parallel bearings


def test_pose_std_grows_when_bearings_disagree_more_than_their_sigma():
    from viscompass.absolute.feature_map import LandmarkTable
    from viscompass.absolute.pose_estimator import solve_pose

    truth = (0.3, -0.2, 0.7)
    table = LandmarkTable(
        np.arange(len(LANDMARKS), dtype=np.int32),
        LANDMARKS,
        np.full((len(LANDMARKS), 3), [1e-6, 0.0, 1e-6]),
        np.full(len(LANDMARKS), 2, np.int32),
    )
    rows = np.arange(len(LANDMARKS))
    clean = predicted_bearings(LANDMARKS, *truth)
    noisy = clean + np.radians([1.2, -1.1, 1.3, -1.2, 1.0, -1.4])  # inside the 2-degree inlier threshold
    exact, scattered = solve_pose(table, rows, clean), solve_pose(table, rows, noisy)
    assert exact is not None and scattered is not None and scattered.pose.inliers.all()
    assert abs(math.remainder(exact.pose.heading - truth[2], 2 * math.pi)) < 1e-9
    # beyond the model-error floor both carry (added in quadrature): 3 dof with chi-square ~ 2 per dof
    floor = DEFAULT_STD_FLOOR
    excess = [math.sqrt(max(0.0, a.pose.heading_std**2 - floor**2)) for a in (exact, scattered)]
    assert excess[1] > 1.3 * excess[0]
