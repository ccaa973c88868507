"""OnlineFusion: a stream's samples in arrival order, late ones dropped and counted."""

import math

import numpy as np

from viscompass.fusion.online import OnlineFusion


def test_buffered_gyro_samples_feed_the_filter_and_late_ones_are_counted():
    one, many = OnlineFusion(), OnlineFusion()
    times = np.arange(1, 21) * 0.005
    rates = np.full(20, math.radians(30.0))
    for t, r in zip(times, rates):
        one.gyro(t, r)
    many.gyro_samples(times, rates)
    assert many.filter is not None and one.filter is not None
    assert many.filter.time == one.filter.time
    b1, b2 = one.fix(0.2, 1.0, 0.9, 0.02), many.fix(0.2, 1.0, 0.9, 0.02)
    assert b1 is not None and b2 is not None
    assert b2.heading == b1.heading
    many.gyro_samples(np.array([0.1, 0.15, 0.25, math.nan]), np.array([0.0, 0.0, 0.0, 0.0]))  # two before the fix, one NaN
    assert many.late == 2
    assert many.filter.time == 0.25
