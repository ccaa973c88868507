import math

import numpy as np
import pytest

from viscompass.errors import InvalidImageError, ViscompassError
from viscompass.features import DETECTOR_NAMES, create_detector, detector_from_spec
from viscompass.synthetic.panorama import render_view


@pytest.fixture(scope="module")
def view(panorama, small_camera):
    return render_view(panorama, small_camera, math.radians(40))


@pytest.mark.parametrize("name", DETECTOR_NAMES)
def test_backends_detect_on_colour_and_grey(view, name):
    det = create_detector(name, 300)
    colour = det.detect(view)
    grey = det.detect(view.mean(axis=2).astype(np.uint8))
    assert 50 <= len(colour) <= 300 and len(grey) > 50
    assert colour.descriptors.dtype == (np.float32 if name == "sift" else np.uint8)
    assert colour.points.shape == (len(colour), 2)
    assert det.spec.params["max_features"] == 300


def test_feature_budget_keeps_the_strongest(view):
    det = create_detector("akaze", 40)  # AKAZE has no budget of its own
    feats = det.detect(view)
    assert len(feats) == 40
    assert np.all(np.diff(feats.responses) <= 0)


def test_mask_restricts_features(view):
    mask = np.zeros(view.shape[:2], np.uint8)
    mask[:, :100] = 255
    feats = create_detector("orb", 500).detect(view, mask)
    assert len(feats) > 0 and feats.points[:, 0].max() < 100 + 16


def test_parameters_are_settable_and_checked():
    det = create_detector("orb", 100, fast_threshold=5)
    assert det.spec.params["fast_threshold"] == 5
    assert detector_from_spec(det.spec.to_dict()).spec == det.spec
    with pytest.raises(ViscompassError, match="unknown orb parameter"):
        create_detector("orb", 100, fast_treshold=5)
    with pytest.raises(ViscompassError, match="unknown detector"):
        create_detector("surf")
    with pytest.raises(ViscompassError, match="positive integer"):
        create_detector("orb", 0)


def test_blank_image_is_refused():
    with pytest.raises(InvalidImageError, match="blank"):
        create_detector("orb").detect(np.zeros((100, 100), np.uint8))


def test_featureless_but_valid_image_gives_empty_features():
    ramp = np.tile(np.arange(128, dtype=np.uint8), (128, 1))
    feats = create_detector("orb").detect(ramp)
    assert len(feats) == 0 and feats.descriptors.shape == (0, 32)


@pytest.mark.parametrize("size", [(640, 480), (200, 150)])
def test_orb_on_several_threads_finds_the_same_features(panorama, size) -> None:
    """ORB's levels on two threads (viscompass.orb_levels) or one call: the same Features."""
    import cv2

    image = cv2.resize(panorama, (size[0] * 2, size[1]))[:, : size[0]]
    before = cv2.getNumThreads()
    try:
        for budget in (1000, 150):
            det = create_detector("orb", budget)
            cv2.setNumThreads(1)
            one = det.detect(image)
            cv2.setNumThreads(2)
            two = det.detect(image)
            assert len(one) > 100
            for field in ("points", "descriptors", "responses", "sizes"):
                a, b = getattr(one, field), getattr(two, field)
                assert a.dtype == b.dtype and np.array_equal(a, b)
    finally:
        cv2.setNumThreads(before)
