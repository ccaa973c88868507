"""What the ROS benchmarks share: a 640x480 ORB map of the shipped CC0 panorama and a stream
of game-like frames (random headings, tilt, light, blur, noise) rendered from it."""

from __future__ import annotations

import math

import cv2
import numpy as np

from viscompass.absolute import FeatureMap, MapView, build_feature_map, compact_map
from viscompass.camera import CameraModel
from viscompass.data import DEFAULT_PANORAMA, data_path
from viscompass.features import create_detector
from viscompass.synthetic.panorama import random_jitter, render_view


def courtyard(frames: int, seed: int = 7) -> tuple[CameraModel, FeatureMap, list[np.ndarray], np.ndarray]:
    """Camera (640x480, 70 deg), a 16-view compacted ORB map, ``frames`` views and their headings (deg)."""
    pano = cv2.imread(str(data_path(DEFAULT_PANORAMA)))
    camera = CameraModel.from_fov(640, 480, 70.0)
    rng = np.random.default_rng(seed)
    views = [
        MapView(f"m{i}", math.radians(22.5 * i), (lambda i=i: render_view(pano, camera, math.radians(22.5 * i))))
        for i in range(16)
    ]
    fmap = compact_map(build_feature_map(views, create_detector("orb", 1000), camera))
    headings = rng.uniform(0, 360, frames)
    images = [render_view(pano, camera, math.radians(h), random_jitter(rng), rng) for h in headings]
    return camera, fmap, images, headings
