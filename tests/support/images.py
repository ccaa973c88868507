"""Views of a photograph at known motions: what a downward camera sees after a known yaw."""

from __future__ import annotations

import math

import cv2
import numpy as np


def nadir_view(
    photo: np.ndarray, yaw_deg: float, dx: float = 0.0, dy: float = 0.0, scale: float = 1.0, size=(640, 480)
) -> np.ndarray:
    """What a downward camera sees after the vehicle yawed ``yaw_deg`` counter-clockwise (seen from
    above) and moved by (dx, dy) photo pixels: the ground turns clockwise on screen."""
    h, w = photo.shape[:2]
    cx, cy = w / 2 + dx, h / 2 + dy
    m = cv2.getRotationMatrix2D((cx, cy), -yaw_deg, scale)  # OpenCV's angle > 0 turns content counter-clockwise on screen
    m[0, 2] += size[0] / 2 - cx
    m[1, 2] += size[1] / 2 - cy
    return cv2.warpAffine(photo, m, size, flags=cv2.INTER_LINEAR)


def rotation_prior(yaw_deg: float, size=(640, 480)):
    """The exact keyframe -> current similarity of :func:`nadir_view` without translation."""
    from viscompass.relative import Similarity

    th = math.radians(yaw_deg)
    c, s = math.cos(th), math.sin(th)
    cx, cy = size[0] / 2, size[1] / 2
    return Similarity(th, 1.0, cx - (c * cx - s * cy), cy - (s * cx + c * cy))


def declared_size_jpeg(width: int, height: int) -> bytes:
    """A small real JPEG (64x64 noise, about 4 KB) whose header declares ``width`` x ``height``:
    a decompression bomb when decoded (the decoder allocates the declared size)."""
    import struct

    noise = (np.random.default_rng(0).random((64, 64)) * 255).astype(np.uint8)
    data = bytearray(cv2.imencode(".jpg", noise)[1].tobytes())
    sof = data.index(b"\xff\xc0")  # baseline frame header: length (2), precision (1), height, width
    struct.pack_into(">HH", data, sof + 5, height, width)
    return bytes(data)


def declared_size_png(width: int, height: int) -> bytes:
    """A small real PNG (64x64 noise) whose IHDR declares ``width`` x ``height`` (CRC fixed)."""
    import struct
    import zlib

    noise = (np.random.default_rng(0).random((64, 64)) * 255).astype(np.uint8)
    data = bytearray(cv2.imencode(".png", noise)[1].tobytes())
    struct.pack_into(">II", data, 16, width, height)
    struct.pack_into(">I", data, 29, zlib.crc32(bytes(data[12:29])))
    return bytes(data)
