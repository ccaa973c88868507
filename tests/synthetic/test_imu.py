"""The simulated z gyro: bias, white noise of the given density, bias walk, and the true rate of a track."""

import math

import numpy as np
import pytest

from viscompass.synthetic.imu import GyroSpec, gyro_rates, yaw_rate


def test_the_gyro_has_its_bias_and_noise_density():
    spec = GyroSpec(rate_hz=200.0, bias_deg_s=0.2, noise_density=0.02)
    rates = np.degrees(gyro_rates(np.full(200_000, math.radians(20.0)), spec, np.random.default_rng(1)))
    assert rates.mean() == pytest.approx(20.2, abs=0.002)
    assert rates.std() == pytest.approx(0.02 * math.sqrt(200.0), rel=0.01)  # density x sqrt(rate)


def test_the_bias_walks_as_sqrt_time():
    spec = GyroSpec(rate_hz=100.0, bias_deg_s=0.0, noise_density=0.0, bias_walk=0.01)
    rng = np.random.default_rng(2)
    ends = [math.degrees(gyro_rates(np.zeros(1000), spec, rng)[-1]) for _ in range(400)]  # after 10 s
    assert np.std(ends) == pytest.approx(0.01 * math.sqrt(10.0), rel=0.1)


def test_yaw_rate_is_the_slope_of_the_unwrapped_track():
    track_t = np.array([0.0, 1.0, 2.0])
    track = np.radians([350.0, 10.0, 0.0])  # +20 deg/s across the wrap, then -10 deg/s
    rates = np.degrees(yaw_rate(np.array([-0.5, 0.0, 0.5, 1.0, 1.5, 3.0]), track_t, track))
    assert rates.tolist() == pytest.approx([20.0, 20.0, 20.0, -10.0, -10.0, -10.0])


def test_bad_specs_and_tracks_are_refused():
    with pytest.raises(ValueError, match="rate_hz > 0"):
        GyroSpec(rate_hz=0.0)
    with pytest.raises(ValueError, match="increasing time"):
        yaw_rate(np.zeros(2), np.array([0.0, 0.0]), np.zeros(2))
