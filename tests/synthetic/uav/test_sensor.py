"""The UAV camera's sensor: light levels order brightness and noise."""

from __future__ import annotations

import numpy as np
import pytest

from viscompass.synthetic.uav.sensor import LIGHTS, compress, expose, vignette


def test_light_levels_order_brightness_and_noise():
    flat = np.full((200, 200, 3), 128.0, np.float32)
    stats = []
    for name in ("bright", "medium", "dark"):
        out = expose(flat, LIGHTS[name], seed=1).astype(float)
        stats.append((out.mean(), out.std()))
        assert out.mean() == pytest.approx(128.0 * LIGHTS[name].brightness, abs=0.3)
        assert out.std() == pytest.approx(LIGHTS[name].noise_sigma(out.mean()), rel=0.1)
    means, sigmas = zip(*stats)
    assert means[0] > means[1] > means[2]
    assert sigmas[0] < sigmas[1] < sigmas[2]
    snr = [m / s for m, s in stats]
    assert snr[0] > snr[1] > snr[2]


def test_vignetting_darkens_the_corners_by_its_strength():
    light = vignette((640, 480), 0.35)
    assert light.shape == (480, 640)
    assert light[0, 0] == pytest.approx(0.65, abs=1e-4) and light[-1, -1] == pytest.approx(0.65, abs=1e-4)
    assert light[239:241, 319:321].min() > 0.999
    assert (np.diff(light[240, 320:]) <= 0).all()  # falls off monotonically


def test_jpeg_compression_changes_fine_texture_but_keeps_the_image():
    rng = np.random.default_rng(0)
    grey = np.repeat(np.repeat(rng.integers(40, 216, (8, 8)), 8, 0), 8, 1) + rng.integers(-6, 7, (64, 64))  # blocks + noise
    image = np.ascontiguousarray(np.dstack([grey] * 3).astype(np.uint8))
    out = compress(image, 60)
    assert out.shape == image.shape and out.dtype == np.uint8
    assert 0 < np.abs(out.astype(int) - image).mean() < 10
    assert compress(image, 0) is image
