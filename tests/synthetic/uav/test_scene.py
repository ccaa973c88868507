"""The UAV's dynamic scene: vehicles drawn where they are, drifting cloud shadows."""

from __future__ import annotations

import numpy as np
import pytest

from viscompass.camera import CameraModel
from viscompass.synthetic.uav.camera import UavPose, ground_to_image
from viscompass.synthetic.uav.scene import draw_vehicles, make_clouds, make_vehicles


def test_vehicles_are_drawn_where_they_are():
    rng = np.random.default_rng(1)
    ground = np.full((400, 400, 3), 128, np.uint8)
    texture = rng.integers(0, 255, (400, 400, 3), dtype=np.uint8)
    (vehicle,) = make_vehicles(texture, 0.2, rng, reach_m=20.0, count=1)
    u, v = vehicle.position(0.0)
    drawn = draw_vehicles(ground.copy(), [vehicle], 0.0)
    ys, xs = np.nonzero(np.abs(drawn.astype(int) - 128).max(axis=2) > 10)
    assert abs(xs.mean() - u) < 6 and abs(ys.mean() - v) < 6


def test_cloud_shadows_darken_20_to_40_percent_and_drift():
    clouds = make_clouds(np.random.default_rng(0))
    assert 0.6 - 1e-6 <= clouds.shade.min() < 0.8 and clouds.shade.max() == pytest.approx(1.0)
    camera = CameraModel.from_fov(320, 240, 50.0)
    h = ground_to_image(camera, UavPose(0.0, 0.0, 300.0, 0.3))
    a, b = clouds.render(h, (320, 240), 0.0), clouds.render(h, (320, 240), 10.0)
    assert a.shape == (240, 320) and np.abs(a - b).max() > 0.05  # the wind moved them
