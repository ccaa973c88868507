"""The shipped CC0 aerial photograph, for views turned and moved by known amounts
(:mod:`tests.support.images`)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from viscompass.data import DEFAULT_AERIAL, data_path


@pytest.fixture(scope="session")
def aerial() -> np.ndarray:
    """NEON orthophoto (1249x1035, grey) of a road through forest."""
    image = cv2.imread(str(data_path(DEFAULT_AERIAL)), cv2.IMREAD_GRAYSCALE)
    assert image is not None
    return image
