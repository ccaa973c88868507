import math

import numpy as np
import pytest

from viscompass.fusion import fix_likelihood, wrapped_normal

GRID = np.arange(3600) * (2 * math.pi / 3600)


def test_wrapped_normal_is_a_density_on_the_circle():
    for sigma in (0.01, 0.5, 2.0):
        assert np.sum(wrapped_normal(GRID - 1.0, sigma)) * (2 * math.pi / 3600) == pytest.approx(1.0, abs=1e-6)
    assert wrapped_normal(np.array([0.1]), 0.2)[0] == pytest.approx(wrapped_normal(np.array([0.1 + 2 * math.pi]), 0.2)[0])


def test_fix_likelihood_mixture_weights():
    sigma = math.radians(2.0)
    p = fix_likelihood(GRID, 1.0, sigma, confidence=0.8, flip_share=0.5)
    peak = 0.8 / (sigma * math.sqrt(2 * math.pi)) + 0.2 * 0.5 / (2 * math.pi)
    mirror = 0.2 * 0.5 / (sigma * math.sqrt(2 * math.pi)) + 0.2 * 0.5 / (2 * math.pi)
    assert p[np.argmin(np.abs(GRID - 1.0))] == pytest.approx(peak, rel=1e-3)
    assert p[np.argmin(np.abs(GRID - (1.0 + math.pi)))] == pytest.approx(mirror, rel=1e-3)
    assert np.min(p) == pytest.approx(0.2 * 0.5 / (2 * math.pi), rel=1e-3)  # the uniform floor


def test_confidence_is_capped_and_tempering_flattens():
    sigma = math.radians(2.0)
    certain = fix_likelihood(GRID, 1.0, sigma, confidence=1.0, max_confidence=0.9)
    assert np.min(certain) > 0  # a wrong fix is never impossible
    tempered = fix_likelihood(GRID, 1.0, sigma, confidence=0.9, kappa=0.5)
    np.testing.assert_allclose(tempered, fix_likelihood(GRID, 1.0, sigma, confidence=0.9) ** 0.5)
