"""Each method recovers a known rotation of a real photograph (the issue: within 0.1 degree)."""

import math

import numpy as np
import pytest

from tests.support.images import nadir_view
from viscompass.relative import Similarity, create_method


@pytest.mark.parametrize("method", ["pl", "affine", "phase"])
@pytest.mark.parametrize("yaw", [1.5, -4.0, 7.5])
def test_known_rotation_of_a_real_photo_is_recovered(aerial, method, yaw):
    m = create_method(method)
    key = m.keyframe(nadir_view(aerial, 0.0))
    assert key is not None
    increment = m.estimate(key, nadir_view(aerial, yaw, dx=6.0, dy=-4.0), Similarity())
    assert increment is not None
    assert math.degrees(increment.yaw) == pytest.approx(yaw, abs=0.1)
    assert 0.5 < increment.confidence <= 1.0
    assert 0.0 < increment.std < math.radians(0.5)


@pytest.mark.parametrize("method", ["pl", "affine", "phase"])
def test_large_rotation_with_a_prior(aerial, method):
    m = create_method(method)
    key = m.keyframe(nadir_view(aerial, 0.0))
    from tests.support.images import rotation_prior

    increment = m.estimate(key, nadir_view(aerial, 28.0), rotation_prior(27.0))
    assert increment is not None and math.degrees(increment.yaw) == pytest.approx(28.0, abs=0.1)


@pytest.mark.parametrize("method", ["pl", "affine", "phase"])
def test_black_frame_gives_no_keyframe_and_no_increment(aerial, method):
    m = create_method(method)
    black = np.zeros((480, 640), np.uint8)
    assert m.keyframe(black) is None
    key = m.keyframe(nadir_view(aerial, 0.0))
    assert m.estimate(key, black, Similarity()) is None


def test_pl_scale_and_translation_of_the_motion(aerial):
    m = create_method("pl")
    key = m.keyframe(nadir_view(aerial, 0.0))
    increment = m.estimate(key, nadir_view(aerial, 0.0, dx=10.0, scale=1.05), Similarity())
    assert increment is not None
    assert increment.motion.scale == pytest.approx(1.05, abs=0.005)
    assert abs(math.degrees(increment.yaw)) < 0.05
