import math

import numpy as np

from viscompass.camera import CameraModel
from viscompass.synthetic.panorama import ViewJitter, render_view


def _stripes(width=720, height=360):
    """A panorama whose column encodes its azimuth: value = column // 2 (0..359 -> 0..179)."""
    cols = (np.arange(width) * 255 // width).astype(np.uint8)
    return np.tile(cols, (height, 1))


def test_heading_convention_ccw_from_left_edge():
    pano = _stripes()
    cam = CameraModel.from_fov(64, 48, 20.0)
    # Heading 0 looks at column 0 (the seam); heading +90 deg (CCW) looks at azimuth 270 (clockwise).
    centre = render_view(pano, cam, math.radians(90.0))[24, 32]
    assert abs(int(centre) - 255 * 270 // 360) <= 1
    centre = render_view(pano, cam, math.radians(-90.0))[24, 32]
    assert abs(int(centre) - 255 * 90 // 360) <= 1


def test_right_side_of_image_is_clockwise():
    pano = _stripes()
    cam = CameraModel.from_fov(64, 48, 20.0)
    view = render_view(pano, cam, math.radians(180.0)).astype(int)
    assert view[24, 60] > view[24, 4]  # azimuth increases to the right


def test_jitter_changes_pixels_deterministically():
    pano = (np.random.default_rng(0).integers(0, 255, (180, 360, 3))).astype(np.uint8)
    cam = CameraModel.from_fov(64, 48, 60.0)
    j = ViewJitter(pitch_deg=2, roll_deg=-1, gain=0.8, offset=5, blur_sigma=1.0, noise_sigma=2.0)
    a = render_view(pano, cam, 1.0, j, np.random.default_rng(1))
    b = render_view(pano, cam, 1.0, j, np.random.default_rng(1))
    assert np.array_equal(a, b) and not np.array_equal(a, render_view(pano, cam, 1.0))
