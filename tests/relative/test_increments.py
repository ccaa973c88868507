import math

import numpy as np
import pytest

from viscompass.relative.increments import Tilt, YawMeasurement, confidence, fuse, line_yaw, point_yaw, tilt_rotation


def rotate(points, angle):
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    return points @ rot.T


def test_point_yaw_marginalises_points_that_move_on_their_own():
    rng = np.random.default_rng(1)
    k = rng.uniform(0, 600, size=(20, 2))
    c = rotate(k, math.radians(5.0)) + [12.0, -3.0]
    c[3] += [40.0, 25.0]  # a car driving away
    c[11] += [-30.0, 10.0]
    result = point_yaw(k, c, min_length=40.0)
    assert result is not None
    assert result.measurement.yaw == pytest.approx(math.radians(5.0), abs=1e-9)
    assert not result.point_inliers[3] and not result.point_inliers[11]
    assert result.point_inliers.sum() == 18


def test_point_yaw_needs_three_points():
    assert point_yaw(np.zeros((2, 2)), np.zeros((2, 2)), 1.0) is None


def test_line_yaw_is_the_robust_weighted_mean():
    result = line_yaw(np.radians([2.0, 2.0, 2.0, 9.0]), np.array([1.0, 1.0, 1.0, 1.0]))
    assert result is not None and result.yaw == pytest.approx(math.radians(2.0)) and result.count == 3


def test_fuse_agreeing_sources_by_inverse_variance():
    p = YawMeasurement(0.010, 0.001, 30, 1.0, "points")
    lines = YawMeasurement(0.012, 0.002, 10, 1.0, "lines")
    fused = fuse(p, lines)
    assert fused is not None and fused.agree and fused.source == "points+lines"
    assert fused.yaw == pytest.approx((0.010 / 1e-6 + 0.012 / 4e-6) / (1 / 1e-6 + 1 / 4e-6))
    assert fused.std == pytest.approx(math.sqrt(1 / (1 / 1e-6 + 1 / 4e-6)))


def test_fuse_disagreeing_sources_keeps_the_better_supported_and_flags_it():
    p = YawMeasurement(0.010, 0.001, 30, 0.9, "points")
    lines = YawMeasurement(0.100, 0.001, 5, 1.0, "lines")
    fused = fuse(p, lines)
    assert fused is not None and not fused.agree and fused.yaw == 0.010 and fused.source == "points"
    agreeing = fuse(p, None)
    assert agreeing is not None and confidence(fused) == pytest.approx(0.5 * confidence(agreeing))


def test_fuse_nothing_is_none():
    assert fuse(None, None) is None


def test_confidence_grows_with_support_and_falls_with_spread():
    few = fuse(YawMeasurement(0.0, 0.0002, 3, 1.0, "points"), None)
    many = fuse(YawMeasurement(0.0, 0.0002, 60, 1.0, "points"), None)
    vague = fuse(YawMeasurement(0.0, math.radians(2.0), 60, 1.0, "points"), None)
    assert 0.0 <= confidence(vague) < 0.05 < confidence(few) < confidence(many) <= 1.0


def _tilted_view(points, yaw_deg, pitch_deg, f=700.0, centre=(319.5, 239.5)):
    """Image points of a camera turned by ``yaw`` about its axis and pitched about image x (homography K R K^-1)."""
    k = np.array([[f, 0, centre[0]], [0, f, centre[1]], [0, 0, 1.0]])
    a, b = math.radians(yaw_deg), math.radians(pitch_deg)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    h = k @ rx @ rz @ np.linalg.inv(k)
    p = np.column_stack([points, np.ones(len(points))]) @ h.T
    return p[:, :2] / p[:, 2:]


def test_point_yaw_reads_the_tilt_field_at_the_principal_point():
    """Features on one side of the image and a 3-degree pitch: the included angles grow across the
    image; fitted as a plane, the yaw at the principal point is unbiased (no focal length needed)."""
    rng = np.random.default_rng(4)
    k = np.column_stack([rng.uniform(420, 630, 40), rng.uniform(10, 470, 40)])  # right side only
    c = _tilted_view(k, 5.0, 3.0)
    plain = point_yaw(k, c, min_length=40.0)
    tilted = point_yaw(k, c, min_length=40.0, centre=(319.5, 239.5))
    assert plain is not None and tilted is not None
    assert abs(math.degrees(plain.measurement.yaw) - 5.0) > 0.5  # the bias this removes (0.8 degrees)
    assert math.degrees(tilted.measurement.yaw) == pytest.approx(5.0, abs=0.05)  # second-order terms remain
    assert tilted.point_inliers.all()
    assert tilted.tilt is not None and abs(tilted.tilt.mean[1]) > 1e-5  # a pitch about image x: the projective term along y


def _projective(points, tilt, centre=(319.5, 239.5)):
    """``r -> r / (1 - t . r)`` about ``centre``: a camera tilted from straight down (:class:`Tilt`)."""
    r = np.asarray(points, dtype=np.float64) - centre
    return r / (1.0 - r @ np.asarray(tilt))[:, None] + centre


def test_tilt_rotation_is_the_turn_of_a_short_vector_under_the_projective_map():
    rng = np.random.default_rng(5)
    tilt = np.array([6e-5, -4e-5])
    mid = rng.uniform([-300, -220], [300, 220], (50, 2))
    direction = rng.normal(size=(50, 2))
    u = 0.5 * direction / np.hypot(*direction.T)[:, None]
    a, b = _projective(mid - u + (319.5, 239.5), tilt), _projective(mid + u + (319.5, 239.5), tilt)
    turned = np.arctan2(b[:, 1] - a[:, 1], b[:, 0] - a[:, 0]) - np.arctan2(u[:, 1], u[:, 0])
    assert tilt_rotation(tilt, mid, direction) == pytest.approx(turned, rel=0.05, abs=1e-5)  # first order in t . r (< 0.03)
    # not the direction-blind rotation field (t_x y - t_y x) / 2 the pairs were fitted with before
    field = 0.5 * (tilt[0] * mid[:, 1] - tilt[1] * mid[:, 0])
    assert np.abs(field - turned).max() > 5e-3


def test_point_yaw_reads_the_frames_own_tilt_given_the_keyframes():
    """Keyframe and frame both tilted by about 3 degrees, the frame turned by 4 degrees and moved by
    9 px, tracked to 0.2 px: with the keyframe's tilt known (carried), the yaw and the frame's own
    tilt come out; a frame that hardly moved cannot tell the two tilts apart, so taken as level the
    keyframe shares the difference with the frame."""
    rng = np.random.default_rng(6)
    ground = rng.uniform([-250, -250], [250, 250], (60, 2))
    key_tilt, own = np.array([5e-5, -6e-5]), np.array([-7e-5, 2e-5])
    k = _projective(ground + (319.5, 239.5), key_tilt)
    c = _projective(rotate(ground - [8.0, 5.0], math.radians(4.0)) + (319.5, 239.5), own) + rng.normal(0, 0.2, (60, 2))
    known = point_yaw(k, c, 40.0, centre=(319.5, 239.5), key_tilt=Tilt(key_tilt, np.full(2, 1e-7)))
    level = point_yaw(k, c, 40.0, centre=(319.5, 239.5))
    assert known is not None and level is not None and known.tilt is not None and level.tilt is not None
    assert math.degrees(known.measurement.yaw) == pytest.approx(4.0, abs=0.03)
    assert np.linalg.norm(known.tilt.mean - own) < 0.15 * np.linalg.norm(own)
    assert np.linalg.norm(level.tilt.mean - own) > 0.3 * np.linalg.norm(own)
