"""Poses for ROS: covariance entries of a compass answer and of the fused belief."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viscompass.fusion import HeadingFilter
from viscompass.ros.pose import UNKNOWN_VARIANCE, pose_covariance

DEG = math.pi / 180


def test_pose_covariance_entries() -> None:
    cov = np.asarray(pose_covariance(0.1)).reshape(6, 6)
    assert cov[5, 5] == pytest.approx(0.01)
    assert list(np.diag(cov)[:5]) == [UNKNOWN_VARIANCE] * 5 and np.count_nonzero(cov) == 6
    cov = np.asarray(pose_covariance(0.1, np.array([[0.04, 0.01], [0.01, 0.09]]))).reshape(6, 6)
    assert cov[0, 0] == 0.04 and cov[0, 1] == cov[1, 0] == 0.01 and cov[1, 1] == 0.09
    assert np.asarray(pose_covariance(math.inf))[35] == UNKNOWN_VARIANCE


def test_ros_covariance_of_the_belief():
    from viscompass.ros.pose import UNKNOWN_VARIANCE, fused_pose_fields

    b = HeadingFilter(heading=1.0, std=2 * DEG).belief(0.0)
    cov = fused_pose_fields(b, 5, "map").covariance
    assert len(cov) == 36 and cov[35] == pytest.approx(b.yaw_variance)
    assert b.yaw_variance == pytest.approx(b.std**2 + b.flip_probability * math.pi**2, rel=0.05)
    assert cov[0] == cov[7] == cov[14] == cov[21] == cov[28] == UNKNOWN_VARIANCE and cov[1] == 0.0
