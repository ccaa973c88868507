"""The UAV camera geometry: ground-to-image homographies, the yaw convention, footprints."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from viscompass.camera import CameraModel
from viscompass.synthetic.uav.camera import UavPose, footprint, ground_to_image, photo_to_image


def test_homography_maps_a_ground_point_to_the_hand_computed_pixel():
    camera = CameraModel.from_fov(640, 480, 90.0)  # fx = fy = 320, principal point (319.5, 239.5)
    # level at (10, 5), 100 m up, facing east; the point (30, -15) is 20 m ahead and 20 m to the right
    level = UavPose(x=10.0, y=5.0, altitude=100.0, yaw=0.0)
    np.testing.assert_allclose(project(ground_to_image(camera, level), 30.0, -15.0), [383.5, 175.5], atol=1e-6)
    # facing north, the same point is 20 m behind and 20 m to the right
    north = UavPose(x=10.0, y=5.0, altitude=100.0, yaw=math.pi / 2)
    np.testing.assert_allclose(project(ground_to_image(camera, north), 30.0, -15.0), [383.5, 303.5], atol=1e-6)
    # photo 201x101 px at 0.5 m/px, centre pixel (100, 50) at the world origin: (30, -15) m is pixel (160, 80)
    h = photo_to_image(camera, level, (201, 101), 0.5)
    np.testing.assert_allclose(project(h, 160.0, 80.0), [383.5, 175.5], atol=1e-6)
    # depth is kept in the third component (100 m straight down under the camera)
    assert (ground_to_image(camera, level) @ [10.0, 5.0, 1.0])[2] == pytest.approx(100.0)


def test_ccw_yaw_moves_what_was_ahead_to_the_image_right():
    """Vehicle turns left by 90 deg: a ground point that was straight ahead (image top) is now on the right."""
    camera = CameraModel.from_fov(320, 240, 50.0)
    size = (401, 401)
    ground = np.zeros((size[1], size[0], 3), np.uint8)
    cv2.circle(ground, (260, 200), 4, (255, 255, 255), -1)  # 12 m east of the centre (0.2 m/px)
    views = {}
    for yaw_deg in (0.0, 90.0):
        pose = UavPose(0.0, 0.0, 60.0, math.radians(yaw_deg))
        views[yaw_deg] = cv2.warpPerspective(ground, photo_to_image(camera, pose, size, 0.2), (camera.width, camera.height))
    ys, xs = np.nonzero(views[0.0][..., 0] > 128)
    assert abs(xs.mean() - 159.5) < 1.0 and ys.mean() < 119.5 - 50  # straight ahead: above the centre
    ys, xs = np.nonzero(views[90.0][..., 0] > 128)
    assert xs.mean() > 159.5 + 50 and abs(ys.mean() - 119.5) < 1.0  # now on the right


def test_footprint_of_a_level_camera_is_a_centred_rectangle():
    camera = CameraModel.from_fov(640, 480, 90.0)
    h = ground_to_image(camera, UavPose(0.0, 0.0, 32.0, 0.0))
    corners = footprint(h, camera)  # ground metres of the image corners: forward is +x, image right is -y
    np.testing.assert_allclose(corners, [[24.0, 32.0], [24.0, -32.0], [-24.0, -32.0], [-24.0, 32.0]], atol=1e-9)


def project(h: np.ndarray, x: float, y: float) -> np.ndarray:
    p = h @ np.array([x, y, 1.0])
    return p[:2] / p[2]
