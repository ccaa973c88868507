"""``pl`` under a tilt change, with the features on one side of the image (a uniform field beside a wood)."""

import math

import cv2
import numpy as np
import pytest

from tests.support.images import nadir_view
from viscompass.relative import RelativeTracker, Similarity, TrackerSettings
from viscompass.relative.point_line import PointLineMethod, PointLineSettings
from viscompass.relative.similarity import fit_similarity


def _turned_and_pitched(image: np.ndarray, yaw_deg: float, pitch_deg: float, f: float = 686.0) -> tuple[np.ndarray, Similarity]:
    """``image`` seen by a camera that yawed by ``yaw_deg`` and pitched by ``pitch_deg`` (homography K R K^-1),
    and the similarity closest to that motion (the tracker's prior)."""
    h, w = image.shape
    k = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    a, b = math.radians(yaw_deg), math.radians(pitch_deg)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    hom = k @ rx @ rz @ np.linalg.inv(k)
    grid = np.stack(np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 7)), axis=-1).reshape(-1, 2)
    moved = cv2.perspectiveTransform(grid.reshape(-1, 1, 2), hom).reshape(-1, 2)
    return cv2.warpPerspective(image, hom, (w, h), borderValue=110), fit_similarity(grid, moved, a)


@pytest.mark.parametrize("pitch", [-3.0, 3.0])
def test_a_pitch_change_does_not_leak_into_the_yaw_when_features_sit_on_one_side(aerial, pitch):
    key_image = nadir_view(aerial, 0.0)
    key_image[:, :400] = 110  # a uniform field: texture only on the right
    current, prior = _turned_and_pitched(key_image, 6.0, pitch)
    errors = {}
    for tilt in (True, False):
        method = PointLineMethod(PointLineSettings(tilt=tilt))
        key = method.keyframe(key_image)
        assert key is not None
        increment = method.estimate(key, current, prior)
        assert increment is not None
        errors[tilt] = math.degrees(increment.yaw) - 6.0
    assert abs(errors[True]) < 0.05
    assert abs(errors[False]) > 0.2  # the bias of the constant model (about delta * x / 2f)


def _shaken_view(photo: np.ndarray, yaw: float, pitch: float, roll: float, dx: float, dy: float, f: float = 686.0) -> np.ndarray:
    """A nadir view (yawed by ``yaw`` degrees, moved by ``dx, dy``) seen through a camera pitched and rolled (K R K^-1)."""
    image = nadir_view(photo, yaw, dx=dx, dy=dy)
    h, w = image.shape
    k = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    b, c = math.radians(pitch), math.radians(roll)
    rx = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    ry = np.array([[math.cos(c), 0, math.sin(c)], [0, 1, 0], [-math.sin(c), 0, math.cos(c)]])
    return cv2.warpPerspective(image, k @ rx @ ry @ np.linalg.inv(k), (w, h), borderValue=110)


def test_the_increment_is_read_at_the_frames_own_centre_so_keyframe_switches_freeze_no_tilt(aerial):
    """A turning, drifting flight through a camera shaking by 3 degrees about level: each keyframe
    switch froze ``s . d`` (the frame's own tilt field over the displacement) into the track."""
    flight = [
        (2.0 * i, 3.0 * math.sin(2 * math.pi * i / 17), 3.0 * math.cos(2 * math.pi * i / 23), 4.0 * i, 2.0 * i) for i in range(60)
    ]
    views = [_shaken_view(aerial, *pose) for pose in flight]
    errors = {}
    for carry in (True, False):
        tracker = RelativeTracker(TrackerSettings(sparse="off"), method=PointLineMethod(PointLineSettings(carry_tilt=carry)))
        errors[carry] = np.abs([math.degrees(tracker.update(v).yaw) - pose[0] for v, pose in zip(views, flight)]).mean()
        assert tracker.keyframe_count >= 3
    assert errors[True] < 0.2 and errors[True] < 0.4 * errors[False]  # measured: 0.13 against 0.56


def test_a_keyframe_made_of_the_estimated_frame_inherits_its_tilt_field_turned_into_its_pixels(aerial):
    method = PointLineMethod()
    key_image = nadir_view(aerial, 0.0)
    current = _shaken_view(aerial, 4.0, 2.0, 1.0, 10.0, 0.0)
    key = method.keyframe(key_image)
    assert key is not None and np.array_equal(key.tilt, np.zeros(2))  # the first keyframe is taken as level
    increment = method.estimate(key, current, Similarity(math.radians(4.0)))
    assert increment is not None and key.slope_count == 1
    inherited = method.keyframe(current)
    assert inherited is not None and np.linalg.norm(inherited.tilt) > 1e-6
    assert np.array_equal(method.keyframe(current.copy()).tilt, np.zeros(2))  # another image: level again
