"""Reading and validating images."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from .errors import InvalidImageError, ViscompassError

#: Smallest image side that can hold a feature (ORB's patch is 31 px; AKAZE/SIFT need less).
MIN_IMAGE_SIDE = 16


def read_image(path: str | Path) -> NDArray[np.uint8]:
    """Read an image file as 8-bit BGR or grey, raising :class:`InvalidImageError` on failure."""
    path = Path(path)
    if not path.exists():
        raise InvalidImageError(f"image {path} does not exist; check the path")
    if path.is_dir():
        raise InvalidImageError(f"{path} is a folder, not an image")
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError as exc:
        raise InvalidImageError(f"cannot read image {path}: {exc.strerror or exc}") from exc
    if data.size == 0:
        raise InvalidImageError(f"image {path} is an empty file")
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InvalidImageError(f"image {path} cannot be decoded; use PNG, JPEG, TIFF, BMP or another format OpenCV reads")
    return to_uint8(image, str(path))


def to_uint8(image: NDArray, name: str = "image") -> NDArray[np.uint8]:
    """Convert 16-bit or float images to 8 bit; reject other dtypes."""
    if image.dtype == np.uint8:
        return image
    if image.dtype == np.uint16:
        return (image >> 8).astype(np.uint8)
    if image.dtype in (np.float32, np.float64):
        finite = image[np.isfinite(image)]
        peak = float(finite.max()) if finite.size else 0.0
        scale = 255.0 if peak <= 1.0 + 1e-6 else 1.0
        return np.clip(np.nan_to_num(image) * scale, 0, 255).astype(np.uint8)
    raise InvalidImageError(f"{name} has pixel type {image.dtype}; give 8- or 16-bit integer or float images")


def to_gray(image: NDArray, name: str = "image") -> NDArray[np.uint8]:
    """Validate an image and return it as 8-bit single-channel grey.

    Accepts grey (H, W), grey (H, W, 1), BGR (H, W, 3) and BGRA (H, W, 4) in uint8, uint16 or
    float. Raises :class:`InvalidImageError` for anything else, for images smaller than
    :data:`MIN_IMAGE_SIDE`, and for blank images (one intensity everywhere).
    """
    if not isinstance(image, np.ndarray):
        raise InvalidImageError(f"{name} is a {type(image).__name__}, not a numpy image array")
    if image.size == 0:
        raise InvalidImageError(f"{name} is empty (0 pixels)")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (3, 4)):
        raise InvalidImageError(f"{name} has shape {image.shape}; give a grey (H, W) or colour (H, W, 3) image")
    h, w = image.shape[:2]
    if min(h, w) < MIN_IMAGE_SIDE:
        raise InvalidImageError(f"{name} is {w}x{h} pixels; at least {MIN_IMAGE_SIDE}x{MIN_IMAGE_SIDE} is needed")
    image = to_uint8(image, name)
    if image.ndim == 3:
        code = cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        image = cv2.cvtColor(image, code)
    if int(image.max()) == int(image.min()):
        raise InvalidImageError(f"{name} is blank (every pixel is {int(image.max())}); check the camera exposure or lens cap")
    return np.ascontiguousarray(image)


def read_mask(path: str | Path, width: int | None = None, height: int | None = None) -> NDArray[np.uint8]:
    """Read a mask image: non-zero pixels keep features. Checks its size when one is given."""
    path = Path(path)
    if not path.is_file():
        raise ViscompassError(f"mask image {path} does not exist; check the path")
    mask = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if mask is None:
        raise ViscompassError(f"mask image {path} cannot be decoded; give a PNG with white = keep")
    if width is not None and height is not None and mask.shape != (height, width):
        raise ViscompassError(
            f"mask {path} is {mask.shape[1]}x{mask.shape[0]} but images are {width}x{height}; "
            "make the mask the size of the camera images"
        )
    return np.where(mask > 0, 255, 0).astype(np.uint8)
