"""The fusion CSV readers."""

import math

import pytest

from viscompass.io import read_relative


def test_wrapped_odometry_yaw_is_unwrapped_across_gaps(tmp_path):
    path = tmp_path / "odom.csv"
    path.write_text("t,yaw_deg\n0.0,170\n0.1,179\n0.2,-172\n0.3,\n0.4,-150\n0.5,175\n")
    yaw = [math.degrees(s.yaw) for s in read_relative(path)]
    assert yaw[:3] == pytest.approx([170.0, 179.0, 188.0]) and math.isnan(yaw[3])
    assert yaw[4:] == pytest.approx([210.0, 175.0])  # the way back is the shorter way too
