import math

import numpy as np
import pytest

from viscompass.relative.robust import robust_mean, robust_plane, weighted_median


def test_weighted_median():
    assert weighted_median(np.array([1.0, 2.0, 3.0]), np.array([1.0, 1.0, 5.0])) == 3.0


def test_outliers_are_rejected_and_the_inliers_averaged():
    rng = np.random.default_rng(0)
    values = np.concatenate([0.1 + rng.normal(0, 0.001, 50), [0.5, -0.7, 1.0]])
    result = robust_mean(values)
    assert result is not None
    assert result.value == pytest.approx(0.1, abs=0.001)
    assert result.count == 50 and not result.inliers[-3:].any()
    assert result.std == pytest.approx(0.001 / math.sqrt(50), rel=0.5)


def test_too_few_samples_give_none():
    assert robust_mean(np.array([0.1])) is None


def test_weights_pull_the_mean():
    result = robust_mean(np.array([0.0, 0.001]), np.array([3.0, 1.0]), floor=0.01)
    assert result is not None and result.value == pytest.approx(0.00025)


def test_a_plane_is_fitted_through_a_linear_trend_and_its_outliers_rejected():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-200, 200, (80, 2))
    values = 0.02 + xy @ np.array([3e-5, -2e-5]) + rng.normal(0, 1e-4, 80)
    values[:5] += 0.05
    plane = robust_plane(values, xy)
    assert plane is not None
    assert plane.offset == pytest.approx(0.02, abs=1e-4)
    assert plane.slope == pytest.approx([3e-5, -2e-5], abs=1e-6)
    assert not plane.inliers[:5].any() and plane.inliers[5:].mean() > 0.95
    # a constant mistakes the trend for noise
    assert robust_mean(values).std > 10 * plane.std


def test_the_offset_std_grows_when_extrapolating_far_from_the_samples():
    rng = np.random.default_rng(2)
    xy = rng.uniform(-20, 20, (60, 2))
    values = rng.normal(0, 1e-3, 60)
    near, far = robust_plane(values, xy), robust_plane(values, xy + [300.0, 0.0])
    assert near is not None and far is not None
    assert far.std > 5 * near.std


def test_collinear_positions_do_not_determine_a_plane():
    xy = np.column_stack([np.arange(10.0), np.zeros(10)])
    assert robust_plane(np.zeros(10), xy) is None


def test_a_fit_over_more_regressors_takes_a_prior_per_column_and_reports_the_slope_std():
    rng = np.random.default_rng(3)
    x = rng.uniform(-100, 100, (200, 4))
    values = 0.01 + x @ np.array([2e-5, -1e-5, 3e-5, 5e-6]) + rng.normal(0, 1e-4, 200)
    free = robust_plane(values, x)
    assert free is not None and free.slope == pytest.approx([2e-5, -1e-5, 3e-5, 5e-6], abs=1e-6)
    assert ((free.slope_std > 0) & (free.slope_std < 1e-6)).all()
    # a tight prior on the last two columns holds them at zero; the others absorb what they can
    held = robust_plane(values, x, slope_sigma=np.array([1.0, 1.0, 1e-9, 1e-9]))
    assert held is not None and np.abs(held.slope[2:]).max() < 1e-8 and held.slope_std[2] < 1e-8
