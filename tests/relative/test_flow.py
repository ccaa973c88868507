"""Coarse-to-fine LK from a keyframe: the frame's gain is matched first (auto exposure, cloud shadows)."""

from dataclasses import replace

import cv2
import numpy as np

from tests.support.images import nadir_view
from viscompass.relative import Similarity
from viscompass.relative.flow import FlowSettings, keyframe_image, track


def test_a_darker_frame_is_tracked_once_its_gain_is_matched(aerial):
    key = nadir_view(aerial, 0.0)
    current = cv2.convertScaleAbs(nadir_view(aerial, 0.0, dx=3.0, dy=-2.0), alpha=0.6)  # exposure fell by 40 %
    points = cv2.goodFeaturesToTrack(key, 200, 0.01, 10).reshape(-1, 2).astype(np.float64)
    truth = points + [-3.0, 2.0]  # the ground moved the other way on screen
    settings = FlowSettings()
    matched, ok = track(keyframe_image(key, settings), current, points, Similarity(), settings)
    plain, plain_ok = track(keyframe_image(key, settings), current, points, Similarity(), replace(settings, match_gain=False))
    assert ok.mean() > 0.9
    assert np.median(np.hypot(*(matched[ok] - truth[ok]).T)) < 0.1
    assert plain_ok.mean() < 0.5 * ok.mean()  # LK's brightness constancy: most tracks fail the error limit
