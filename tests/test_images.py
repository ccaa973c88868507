"""Reading and checking images: what to_gray refuses, in one line that names the problem."""

from __future__ import annotations

import numpy as np
import pytest

from viscompass.errors import InvalidImageError
from viscompass.images import to_gray


@pytest.mark.parametrize(
    "image, phrase",
    [
        (np.ones((240, 320), np.int32), "pixel type int32"),
        (np.eye(240, 320, dtype=np.bool_), "pixel type bool"),
        (np.ones((240, 320), np.int8), "pixel type int8"),
        (np.zeros((0, 320), np.uint8), "empty"),
        (np.zeros((240, 320, 2), np.uint8), "has shape"),
        (np.zeros((4, 240, 320, 3), np.uint8), "has shape"),
        (np.full((240, 320), 7, np.uint8), "blank"),
        (np.full((10, 320), 7, np.uint8), "320x10 pixels"),
        ([[1, 2], [3, 4]], "not a numpy image array"),
    ],
    ids=["int32", "bool", "int8", "zero_rows", "two_channels", "4d", "blank", "thin", "list"],
)
def test_to_gray_refuses(image, phrase):
    with pytest.raises(InvalidImageError) as info:
        to_gray(image, "frame")
    message = str(info.value)
    assert "\n" not in message
    assert phrase in message
