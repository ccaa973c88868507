import math

import numpy as np
import pytest

from viscompass.relative.angles import included_angle, pair_angles, pair_indices, segment_vectors


def test_left_turn_moves_what_was_ahead_to_the_right_and_is_positive():
    # vehicle turns left (CCW from above) by 90 deg: a point ahead (image up) is now on its right
    assert included_angle([[0.0, -1.0]], [[1.0, 0.0]])[0] == pytest.approx(math.pi / 2, abs=1e-12)
    assert included_angle([[0.0, -1.0]], [[-1.0, 0.0]])[0] == pytest.approx(-math.pi / 2, abs=1e-12)


@pytest.mark.parametrize("angle", [0.0, 0.3, -1.2, 2.9, -3.1])
def test_included_angle_is_exact_for_rotated_and_scaled_vectors(angle):
    rng = np.random.default_rng(3)
    k = rng.normal(size=(20, 2))
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    c = 2.5 * k @ rot.T
    np.testing.assert_allclose(included_angle(k, c), angle, atol=1e-12)


def test_opposite_vectors_give_pi():
    assert abs(included_angle([[1.0, 0.0]], [[-1.0, 0.0]])[0]) == pytest.approx(math.pi)


def test_segment_vectors():
    np.testing.assert_array_equal(segment_vectors([[1, 2, 4, 6]]), [[3.0, 4.0]])


def test_pair_angles_recover_rotation_and_drop_short_pairs():
    k = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0], [1.0, 1.0]])
    angle = math.radians(7.0)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    c = k @ rot.T + [30.0, -5.0]
    angles, weights, i, j = pair_angles(k, c, min_length=10.0)
    assert len(angles) == 5  # 6 pairs less the 1.4 px one between points 0 and 3
    assert not np.any((i == 0) & (j == 3))
    np.testing.assert_allclose(angles, angle, atol=1e-12)
    assert np.all(weights > 0)


def test_pair_indices_subsample_reproducibly():
    i1, j1 = pair_indices(100, max_pairs=50, seed=1)
    i2, j2 = pair_indices(100, max_pairs=50, seed=1)
    assert len(i1) == 50 and np.array_equal(i1, i2) and np.array_equal(j1, j2) and np.all(i1 < j1)
