"""Reading and validating images."""

from __future__ import annotations

import io
import re
import warnings
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from .errors import InvalidImageError, ViscompassError
from .inputs import OPENCV_MAX_PIXELS_ENV, check_pixels, max_pixels, read_regular_file, too_many_pixels

#: Smallest image side that can hold a feature (ORB's patch is 31 px; AKAZE/SIFT need less).
MIN_IMAGE_SIDE = 16

#: Bytes per pixel an image file may hold at most (16-bit RGBA, uncompressed), plus a header.
_FILE_BYTES_PER_PIXEL = 8
_FILE_HEADER_BYTES = 1 << 20


def header_size(data: bytes | memoryview | NDArray[np.uint8], name: str = "image") -> tuple[int, int] | None:
    """``(width, height)`` that encoded image bytes declare, from the header alone (Pillow's lazy
    open, nothing decoded); ``None`` when Pillow does not know the format (OpenCV's cap guards those).

    Raises :class:`InvalidImageError` for a header declaring more pixels than even Pillow's own
    bomb limit allows while the budget is below that limit.
    """
    buffer = io.BytesIO(data if isinstance(data, bytes) else np.asarray(data, dtype=np.uint8).reshape(-1).tobytes())
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(buffer) as im:
                return int(im.size[0]), int(im.size[1])
    except Image.DecompressionBombError as exc:  # more than twice Pillow's MAX_IMAGE_PIXELS
        limit = 2 * (Image.MAX_IMAGE_PIXELS or 0)
        if max_pixels() >= limit:
            return None  # a budget above Pillow's: OpenCV's cap decides
        found = re.search(r"\((\d+) pixels\)", str(exc))
        declared = f"{int(found.group(1)) / 1e6:.1f} MP" if found else f"more than {limit / 1e6:.1f} MP"
        raise InvalidImageError(too_many_pixels(declared, name)) from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, EOFError):
        return None
    except Exception:  # noqa: BLE001 - a plugin's parser tripping over hostile bytes: OpenCV decides
        return None


def decode_image(data: bytes | memoryview | NDArray[np.uint8], name: str = "image", flags: int = cv2.IMREAD_UNCHANGED) -> NDArray:
    """Decode encoded image bytes (PNG, JPEG, ...) with OpenCV after checking the size their
    header declares against the pixel budget (:func:`viscompass.inputs.max_pixels`).

    Raises :class:`InvalidImageError` naming ``name`` for empty data, a declared size over the
    budget (before any pixel is decoded), or bytes OpenCV cannot decode.
    """
    array = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data.reshape(-1).view(np.uint8)
    if array.size == 0:
        raise InvalidImageError(f"{name} is empty (0 bytes)")
    size = header_size(array, name)
    if size is not None:
        check_pixels(size[0], size[1], name)
    try:
        image = cv2.imdecode(array, flags)
    except cv2.error as exc:
        if "CV_IO_MAX_IMAGE" in str(exc):
            raise InvalidImageError(
                too_many_pixels(f"more pixels than OpenCV's cap {OPENCV_MAX_PIXELS_ENV} allows", name)
                + " (set it before viscompass starts)"
            ) from None
        raise InvalidImageError(f"{name} cannot be decoded (OpenCV: {str(exc).strip().splitlines()[-1]})") from None
    if image is None:
        raise InvalidImageError(f"{name} cannot be decoded; use PNG, JPEG, TIFF, BMP or another format OpenCV reads")
    return image


def _read_encoded(path: Path, what: str, error: type[ViscompassError]) -> bytes:
    """The bytes of an image file: a regular file, at most the bytes the pixel budget can hold."""
    data = read_regular_file(path, what, error, max_bytes=max_pixels() * _FILE_BYTES_PER_PIXEL + _FILE_HEADER_BYTES)
    if not data:
        raise error(f"{what} {path} is an empty file")
    return data


def read_image(path: str | Path) -> NDArray[np.uint8]:
    """Read an image file as 8-bit BGR or grey, raising :class:`InvalidImageError` on failure.

    Only regular files are read (a FIFO or a device is refused, not waited on), and a header
    declaring more pixels than the budget (:func:`viscompass.inputs.max_pixels`) is refused
    before anything is decoded.
    """
    path = Path(path)
    data = _read_encoded(path, "image", InvalidImageError)
    image = decode_image(data, f"image {path}")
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
    data = _read_encoded(path, "mask image", ViscompassError)
    mask = decode_image(data, f"mask image {path}", cv2.IMREAD_GRAYSCALE)
    if width is not None and height is not None and mask.shape != (height, width):
        raise ViscompassError(
            f"mask {path} is {mask.shape[1]}x{mask.shape[0]} but images are {width}x{height}; "
            "make the mask the size of the camera images"
        )
    return np.where(mask > 0, 255, 0).astype(np.uint8)


def draw_text_box(canvas: NDArray[np.uint8], lines: list[str], scale: float = 0.5) -> NDArray[np.uint8]:
    """Draw ``lines`` of white text on a dark translucent band at the top left of the BGR ``canvas`` (in place),
    so that the text stays readable over bright ground or sky; returns ``canvas``."""
    font, thickness = cv2.FONT_HERSHEY_SIMPLEX, 1
    sizes = [cv2.getTextSize(line, font, scale, thickness)[0] for line in lines]
    step = int(max((h for _, h in sizes), default=10) * 1.8) + 2
    width = max((w for w, _ in sizes), default=0) + 16
    height = step * len(lines) + 6
    band = canvas[:height, :width]
    band[:] = (band.astype(np.float32) * 0.35).astype(np.uint8)
    for k, line in enumerate(lines):
        cv2.putText(canvas, line, (8, step * (k + 1) - 2), font, scale, (255, 255, 255), thickness, cv2.LINE_AA)
    return canvas
