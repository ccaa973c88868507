"""``pl`` under a tilt change, with the features on one side of the image (a uniform field beside a wood)."""

import math

import cv2
import numpy as np
import pytest

from tests.support.images import nadir_view
from viscompass.relative import RelativeTracker, Similarity, TrackerSettings
from viscompass.relative.increments import Tilt
from viscompass.relative.point_line import LevelMean, PointLineMethod, PointLineSettings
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


def test_a_shaking_camera_does_not_leak_its_tilt_into_the_yaw_at_keyframe_switches(aerial):
    """A turning, drifting flight through a camera shaking by 3 degrees about level: the pairs are
    turned by both frames' own tilts about their own centres, and each keyframe switch froze that
    into the track (0.27 degrees with the constant model; the rotation-field model of the frame's
    tilt read at its own centre, before this model, 0.13)."""
    flight = [
        (2.0 * i, 3.0 * math.sin(2 * math.pi * i / 17), 3.0 * math.cos(2 * math.pi * i / 23), 4.0 * i, 2.0 * i) for i in range(60)
    ]
    views = [_shaken_view(aerial, *pose) for pose in flight]
    errors = {}
    for tilt in (True, False):
        tracker = RelativeTracker(TrackerSettings(sparse="off"), method=PointLineMethod(PointLineSettings(tilt=tilt)))
        errors[tilt] = np.abs([math.degrees(tracker.update(v).yaw) - pose[0] for v, pose in zip(views, flight)]).mean()
        assert tracker.keyframe_count >= 3
    assert errors[True] < 0.12 and errors[True] < 0.5 * errors[False]  # measured: 0.099 against 0.274


def test_a_keyframe_made_of_the_estimated_frame_inherits_its_tilt_in_its_own_pixels(aerial):
    method = PointLineMethod()
    key_image = nadir_view(aerial, 0.0)
    current = _shaken_view(aerial, 4.0, 2.0, 1.0, 10.0, 0.0)
    key = method.keyframe(key_image)
    assert key is not None and key.tilt is None  # the first keyframe is taken as level
    increment = method.estimate(key, current, Similarity(math.radians(4.0)))
    assert increment is not None and method._handover is not None
    fitted = method._handover[1]
    inherited = method.keyframe(current)
    assert inherited is not None and inherited.tilt is fitted and inherited.heading == pytest.approx(increment.yaw)
    assert np.linalg.norm(fitted.mean) > 1e-5 and fitted.std is not None and (fitted.std < np.abs(fitted.mean).max()).all()
    assert method.keyframe(current.copy()).tilt is None  # another image: level again


def test_the_level_mean_finds_a_chains_offset_fixed_in_the_world_while_the_camera_turns():
    """Carried tilts = a sway about level plus the chain's error, fixed in the world: seen in the
    turning frames' pixels, the error turns with them, and only turned back does it average out."""
    rng = np.random.default_rng(3)
    error = np.array([4e-5, -2e-5])  # the world-fixed error of the chain
    level = LevelMean(300)
    headings = np.radians(np.cumsum(rng.uniform(0.5, 2.0, 240)))  # turning 300 degrees
    for i, h in enumerate(headings):
        sway = 5e-5 * np.array([math.sin(2 * math.pi * i / 45), math.cos(2 * math.pi * i / 31)])
        level.add(Similarity(h).matrix()[:, :2] @ (sway + error), float(h))
    h = float(headings[-1])
    assert np.linalg.norm(level.offset(h) - Similarity(h).matrix()[:, :2] @ error) < 0.15 * np.linalg.norm(error)
    carried = Tilt(np.array([1e-5, 3e-5]), np.full(2, 1e-6))
    back = level.restore(level.remove(carried, h), h)
    assert back.mean == pytest.approx(carried.mean) and back.std is carried.std
    level.reset()
    assert level.remove(None, h).mean.tolist() == [0.0, 0.0]  # a new chain starts level


def test_a_dim_flat_keyframe_is_looked_at_again_stretched(aerial):
    """A dark, low-contrast frame (grey std 6 about 45) gives the detectors' fixed thresholds
    nothing: the keyframe was refused, every frame was lost, and the rotation between re-anchors
    went unmeasured (70 degrees mean error on a rendered dark flight, 0.05 now)."""

    def dim(image: np.ndarray) -> np.ndarray:
        gain = 6.0 / float(image.std())
        return cv2.convertScaleAbs(image, alpha=gain, beta=45.0 - gain * float(image.mean()))

    key_image, current = dim(nadir_view(aerial, 0.0)), dim(nadir_view(aerial, 3.0, dx=6.0))
    assert PointLineMethod(PointLineSettings(stretch_std=0.0)).keyframe(key_image) is None
    method = PointLineMethod()
    key = method.keyframe(key_image)
    assert key is not None and key.contrast is not None
    increment = method.estimate(key, current, Similarity(math.radians(3.0)))
    assert increment is not None and math.degrees(increment.yaw) == pytest.approx(3.0, abs=0.1)
