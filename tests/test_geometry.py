import math

import numpy as np
import pytest

from viscompass.geometry import (
    angle_diff,
    circular_mean,
    circular_std,
    probability_within,
    resultant,
    wrap_2pi,
    wrap_deg,
    wrap_pi,
)


def test_wrap_2pi_exact_values():
    np.testing.assert_allclose(wrap_2pi([0.0, -math.pi / 2, 2 * math.pi, 5 * math.pi]), [0.0, 1.5 * math.pi, 0.0, math.pi])
    assert float(wrap_2pi(-1e-18)) < 2 * math.pi  # never returns 2*pi itself


def test_wrap_pi_half_open_interval():
    assert float(wrap_pi(math.pi)) == pytest.approx(-math.pi)
    assert float(wrap_pi(-math.pi)) == pytest.approx(-math.pi)
    assert float(wrap_pi(3 * math.pi / 2)) == pytest.approx(-math.pi / 2)


def test_angle_diff_takes_the_short_way():
    assert float(angle_diff(math.radians(10), math.radians(350))) == pytest.approx(math.radians(20))
    assert float(angle_diff(math.radians(350), math.radians(10))) == pytest.approx(math.radians(-20))


def test_wrap_deg():
    np.testing.assert_allclose(wrap_deg([-90.0, 360.0, 725.0]), [270.0, 0.0, 5.0])


def test_resultant_and_weights():
    c, s = resultant([0.0, math.pi / 2])
    assert (c, s) == pytest.approx((1.0, 1.0))
    c, s = resultant([0.0, math.pi / 2], [2.0, 0.0])
    assert (c, s) == pytest.approx((2.0, 0.0))
    with pytest.raises(ValueError):
        resultant([0.0, 1.0], [1.0])


def test_circular_mean_across_zero():
    mean, r = circular_mean(np.radians([350.0, 10.0]))
    assert mean == pytest.approx(0.0, abs=1e-12) or mean == pytest.approx(2 * math.pi)
    assert r == pytest.approx(math.cos(math.radians(10.0)))


def test_circular_mean_undefined_cases():
    assert circular_mean([]) == (None, 0.0)
    assert circular_mean([0.0, math.pi]) == (None, 0.0)
    assert circular_mean([1.0], [0.0]) == (None, 0.0)


def test_circular_std_matches_mardia_formula():
    assert circular_std(1.0) == 0.0
    assert circular_std(math.exp(-0.5)) == pytest.approx(1.0)
    assert circular_std(0.0) == math.inf


def test_probability_within_wrapped_normal():
    # Centred and tight: everything inside; at the boundary: half.
    assert probability_within(0.0, math.radians(1), 0.0, math.pi / 2) == pytest.approx(1.0)
    assert probability_within(math.pi / 2, math.radians(1), 0.0, math.pi / 2) == pytest.approx(0.5, abs=1e-9)
    assert probability_within(math.pi, math.radians(1), 0.0, math.pi / 2) == pytest.approx(0.0, abs=1e-12)
    # Unbounded spread: the window's share of the circle.
    assert probability_within(0.0, math.inf, 0.0, math.pi / 2) == pytest.approx(0.5)
