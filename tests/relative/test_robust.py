import math

import numpy as np
import pytest

from viscompass.relative.robust import robust_mean, weighted_median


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
