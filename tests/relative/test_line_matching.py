import math

import numpy as np
import pytest

from tests.support.images import nadir_view, rotation_prior
from viscompass.relative.flow import FlowSettings, keyframe_image, track
from viscompass.relative.line_matching import match_lines, sample_points, zncc_rows
from viscompass.relative.lines import LineDetector


def test_zncc_is_invariant_to_brightness_and_contrast():
    a = np.array([[1.0, 5.0, 2.0, 8.0]])
    assert zncc_rows(a, 3 * a + 10)[0] == pytest.approx(1.0)
    assert zncc_rows(a, -a)[0] == pytest.approx(-1.0)
    assert zncc_rows(a, np.ones_like(a))[0] == 0.0


@pytest.mark.parametrize("yaw", [3.0, -12.0])
def test_lk_zncc_pairs_give_the_rotation(aerial, yaw):
    key_gray, cur_gray = nadir_view(aerial, 0.0), nadir_view(aerial, yaw, dx=15, dy=-10)
    detector = LineDetector()
    segments = detector.detect(key_gray)
    prior = rotation_prior(yaw)
    samples = sample_points(segments)
    tracked, ok = track(keyframe_image(key_gray, FlowSettings()), cur_gray, samples.reshape(-1, 2), prior, FlowSettings())
    # the prior lacks the translation: LK has to find the 15 x 10 px shift itself
    pairs = match_lines(
        key_gray,
        segments,
        tracked.reshape(samples.shape),
        ok.reshape(samples.shape[:2]),
        cur_gray,
        detector.detect(cur_gray, 0.5, refine=False),
    )
    assert len(pairs) >= 1  # a forest photo: the road's edges are its only long lines
    assert np.all(pairs.zncc >= 0.6)
    assert np.median(np.degrees(pairs.yaw_increments())) == pytest.approx(yaw, abs=0.4)
    # midpoints correspond: the same ground point in both frames
    th = math.radians(yaw)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    expected = (pairs.keyframe_mid - [320, 240]) @ rot.T + [320, 240] - rot @ [15, -10]
    assert np.median(np.hypot(*(pairs.current_mid - expected).T)) < 1.0


def test_nothing_to_match_gives_empty_pairs():
    empty = match_lines(
        np.zeros((480, 640), np.uint8),
        np.empty((0, 4)),
        np.empty((0, 5, 2)),
        np.empty((0, 5), bool),
        np.zeros((480, 640), np.uint8),
        np.empty((0, 4)),
    )
    assert len(empty) == 0
