"""A downward-looking pinhole camera over a flat ground plane given by an aerial photograph.

Frames (all right-handed):

- **world**: x east, y north, z up, metres; origin at the photo centre on the ground.
- **photo pixels**: column u to the right (east), row v down (south), ``gsd`` metres per pixel;
  pixel centres are integers, as in OpenCV.
- **body** (REP 103): x forward, y left, z up; ``R_world_body = Rz(yaw) Ry(pitch) Rx(roll)``,
  yaw counter-clockwise seen from above, pitch > 0 nose down, roll > 0 right side down.
- **camera** (OpenCV optical): x image right, y image down, z along the optical axis. The
  camera looks straight down with the image top towards the vehicle's forward: camera x is
  body -y, camera y is body -x, camera z is body -z.

A ground point ``(X, Y, 0)`` projects with ``K R_cam_world ([X, Y, 0] - C)``, a homography of
the ground plane; composed with photo pixel -> metres it maps photo pixels to image pixels, so
a frame is one ``cv2.warpPerspective`` of the photo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...camera import CameraModel, rotation_zyx

F64 = NDArray[np.float64]

#: Camera axes (columns) in body coordinates: image right = body right, image down = body back.
R_BODY_CAMERA = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@dataclass(frozen=True)
class UavPose:
    """Vehicle pose: position (m, world), altitude above ground (m), yaw/pitch/roll (rad)."""

    x: float
    y: float
    altitude: float
    yaw: float
    pitch: float = 0.0
    roll: float = 0.0


def photo_to_world(photo_size: tuple[int, int], gsd: float) -> F64:
    """3x3 map of photo pixels ``(u, v, 1)`` to ground metres ``(X, Y, 1)`` (photo top = north)."""
    w, h = photo_size
    cu, cv = (w - 1) / 2.0, (h - 1) / 2.0
    return np.array([[gsd, 0.0, -cu * gsd], [0.0, -gsd, cv * gsd], [0.0, 0.0, 1.0]])


def ground_to_image(camera: CameraModel, pose: UavPose) -> F64:
    """Homography of ground metres ``(X, Y, 1)`` to image pixels for the camera at ``pose``.

    Not normalised: the third component of ``H @ (X, Y, 1)`` is the point's depth in the camera.
    """
    r_world_cam = rotation_zyx(pose.yaw, pose.pitch, pose.roll) @ R_BODY_CAMERA
    r_cam_world = r_world_cam.T
    centre = np.array([pose.x, pose.y, pose.altitude])
    plane = np.column_stack([r_cam_world[:, 0], r_cam_world[:, 1], -r_cam_world @ centre])
    return camera.camera_matrix @ plane


def photo_to_image(camera: CameraModel, pose: UavPose, photo_size: tuple[int, int], gsd: float) -> F64:
    """Homography of photo pixels to image pixels: the matrix ``cv2.warpPerspective`` takes."""
    return ground_to_image(camera, pose) @ photo_to_world(photo_size, gsd)


def image_corners(camera: CameraModel) -> F64:
    """The four outer image corners (pixel edges, not centres), shape (4, 2)."""
    w, h = camera.width, camera.height
    return np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])


def footprint(homography: F64, camera: CameraModel) -> F64:
    """Where the image corners fall in the source of ``homography`` (e.g. photo pixels), (4, 2).

    ``homography`` must keep the depth sign (as :func:`photo_to_image` does); rows are NaN where
    a corner's ray does not reach the ground (above the horizon).
    """
    corners = np.column_stack([image_corners(camera), np.ones(4)]) @ np.linalg.inv(homography).T
    ahead = corners[:, 2] > 1e-12  # the homographies here keep depth > 0 in the third component
    return corners[:, :2] / np.where(ahead, corners[:, 2], np.nan)[:, None]


def footprint_radius(camera: CameraModel, tilt: float) -> float:
    """Ground distance (per metre of altitude) from the nadir to the farthest image corner.

    A bound for any yaw and any roll/pitch up to ``tilt`` rad: the corner ray's angle from the
    optical axis plus the tilt.
    """
    k = camera.camera_matrix
    half_w = max(k[0, 2] + 0.5, camera.width - 0.5 - k[0, 2]) / k[0, 0]
    half_h = max(k[1, 2] + 0.5, camera.height - 0.5 - k[1, 2]) / k[1, 1]
    return float(np.tan(np.arctan(np.hypot(half_w, half_h)) + tilt))
