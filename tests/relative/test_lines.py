import math
import warnings

import cv2
import numpy as np
import pytest

from viscompass.relative.lines import LineDetector, refine_segments, row_nanmedian


def edge_image(angle_deg: float) -> np.ndarray:
    """A straight anti-aliased edge through (320, 240) at ``angle_deg`` (image coordinates)."""
    big = np.zeros((480 * 8, 640 * 8), np.uint8)
    a = math.radians(angle_deg)
    n = np.array([-math.sin(a), math.cos(a)])
    ys, xs = np.mgrid[0 : big.shape[0], 0 : big.shape[1]]
    side = ((xs + 0.5) / 8 - 0.5 - 320) * n[0] + ((ys + 0.5) / 8 - 0.5 - 240) * n[1]  # OpenCV: pixel i is centred at i
    big[side > 0] = 200
    return cv2.resize(big, (640, 480), interpolation=cv2.INTER_AREA) + 20


@pytest.mark.parametrize("angle", [2.0, 10.0, 33.0])
def test_refined_segment_lies_on_the_true_edge(angle):
    image = edge_image(angle)
    a = math.radians(angle)
    start = np.array([320 - 150 * math.cos(a), 240 - 150 * math.sin(a) + 0.8])  # 0.8 px off the edge
    end = np.array([320 + 150 * math.cos(a), 240 + 150 * math.sin(a) + 0.8])
    refined = refine_segments(image, np.concatenate([start, end])[None])[0]
    measured = math.degrees(math.atan2(refined[3] - refined[1], refined[2] - refined[0]))
    assert measured == pytest.approx(angle, abs=0.05)
    normal = np.array([-math.sin(a), math.cos(a)])
    for point in (refined[:2], refined[2:]):
        assert abs((point - [320, 240]) @ normal) < 0.1


def test_detector_finds_the_edge_longest_first(aerial):
    segments = LineDetector().detect(aerial[:480, :640])
    lengths = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
    assert len(segments) >= 5 and np.all(np.diff(lengths) <= 1e-3)
    half = LineDetector().detect(aerial[:480, :640], scale=0.5, refine=False)
    assert len(half) >= 3 and half[:, [0, 2]].max() > 320  # in full-size pixels


def test_blank_image_has_no_lines():
    assert LineDetector().detect(np.zeros((480, 640), np.uint8)).shape == (0, 4)


def test_refining_a_segment_on_a_flat_patch_keeps_it_and_warns_nothing():
    """Real frames have segments whose places show no clear edge at all (an all-NaN median before)."""
    image = edge_image(10.0)
    image[:, :200] = 90  # a flat patch
    flat = np.array([[20.0, 100.0, 180.0, 130.0]], np.float32)
    t = math.tan(math.radians(10.0))
    on_edge = np.array([[220.0, 240 - 100 * t + 0.5, 420.0, 240 + 100 * t + 0.5]], np.float32)  # the edge, 0.5 px off
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        refined = refine_segments(image, np.concatenate([flat, on_edge]))
    assert np.array_equal(refined[0], flat[0])  # no edge to move onto: unchanged
    assert np.isfinite(refined).all() and not np.array_equal(refined[1], on_edge[0])  # the edge one was refined


def test_row_nanmedian_equals_numpys_on_rows_with_numbers() -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        values = rng.normal(size=(int(rng.integers(1, 30)), int(rng.integers(1, 14))))
        values[rng.random(values.shape) < 0.5] = np.nan
        values[:, 0] = np.where(np.isnan(values).all(axis=1), 1.5, values[:, 0])
        np.testing.assert_array_equal(row_nanmedian(values), np.nanmedian(values, axis=1))
