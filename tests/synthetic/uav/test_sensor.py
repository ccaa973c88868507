"""The UAV camera's sensor: light levels order brightness and noise."""

from __future__ import annotations

import numpy as np
import pytest

from viscompass.synthetic.uav.sensor import LIGHTS, expose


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
