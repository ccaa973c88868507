"""Pinhole views rendered from a 360-degree equirectangular photograph.

Equirectangular layout: column x maps to azimuth ``360 x / W``
degrees, increasing to the right (clockwise seen from above); row y maps to elevation
``90 - 180 y / H``. World bearings here are counter-clockwise, so the world bearing of column x
is ``-360 x / W`` (modulo 360): bearing 0 is the panorama's left edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from ...camera import CameraModel, rotation_zyx


@dataclass(frozen=True)
class ViewJitter:
    """Disturbances of a rendered view: head/body tilt, light, blur, sensor noise."""

    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    gain: float = 1.0
    offset: float = 0.0
    blur_sigma: float = 0.0
    noise_sigma: float = 0.0


def render_view(
    panorama: NDArray[np.uint8],
    camera: CameraModel,
    heading: float,
    jitter: ViewJitter | None = None,
    rng: np.random.Generator | None = None,
) -> NDArray[np.uint8]:
    """Render what ``camera`` sees from the panorama's standpoint at robot ``heading`` (rad).

    The camera's mount is applied, then the jitter's extra pitch and roll (unknown to the
    compass, as a robot's sway would be). Lens distortion of the model is rendered too.
    """
    jitter = jitter or ViewJitter()
    h_pan, w_pan = panorama.shape[:2]
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64), np.arange(camera.height, dtype=np.float64))
    rays = camera.rays(np.column_stack([u.ravel(), v.ravel()]))
    tilt = rotation_zyx(0.0, math.radians(jitter.pitch_deg), math.radians(jitter.roll_deg))
    world = rays @ (rotation_zyx(heading, 0.0, 0.0) @ tilt).T
    bearing = np.arctan2(world[:, 1], world[:, 0])
    elevation = np.arctan2(world[:, 2], np.hypot(world[:, 0], world[:, 1]))
    map_x = np.mod(-bearing, 2.0 * math.pi) / (2.0 * math.pi) * w_pan - 0.5
    map_y = (0.5 * math.pi - elevation) / math.pi * h_pan - 0.5
    # Pad by wrapping columns so bilinear sampling across the seam is continuous.
    pad = 2
    padded = np.concatenate([panorama[:, -pad:], panorama, panorama[:, :pad]], axis=1)
    map_x = (np.mod(map_x + 0.5, w_pan) - 0.5 + pad).astype(np.float32).reshape(camera.height, camera.width)
    map_y = np.clip(map_y, 0, h_pan - 1).astype(np.float32).reshape(camera.height, camera.width)
    view = cv2.remap(padded, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return _disturb(cast(NDArray[np.uint8], view), jitter, rng)


def _disturb(view: NDArray[np.uint8], jitter: ViewJitter, rng: np.random.Generator | None) -> NDArray[np.uint8]:
    out = view.astype(np.float32)
    if jitter.blur_sigma > 0:
        out = cast(NDArray[np.float32], cv2.GaussianBlur(out, (0, 0), jitter.blur_sigma))
    out = out * jitter.gain + jitter.offset
    if jitter.noise_sigma > 0:
        rng = rng or np.random.default_rng(0)
        out = out + rng.normal(0.0, jitter.noise_sigma, out.shape).astype(np.float32)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def random_jitter(rng: np.random.Generator, tilt_deg: float = 3.0) -> ViewJitter:
    """Game-like disturbances: a few degrees of pitch/roll, light changes, blur and noise."""
    return ViewJitter(
        pitch_deg=float(rng.uniform(-tilt_deg, tilt_deg)),
        roll_deg=float(rng.uniform(-tilt_deg, tilt_deg)),
        gain=float(rng.uniform(0.7, 1.3)),
        offset=float(rng.uniform(-20, 20)),
        blur_sigma=float(rng.uniform(0.0, 1.2)),
        noise_sigma=float(rng.uniform(0.0, 4.0)),
    )
