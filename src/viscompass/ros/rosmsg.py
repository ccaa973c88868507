"""ROS message fields <-> numpy, shared by bags (``rosbags``), DDS (``cyclonedds``) and ``rclpy``.

The functions take any object with the fields of the ROS 2 message (attribute access), so one
decoder serves a deserialised bag message, a cyclonedds sample and an rclpy message alike.
Pixel conversions use ``rosbags-image``'s encoding table (``sensor_msgs/Image`` encodings as
``cv_bridge`` names them).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..camera import CameraModel, CameraMount
from ..errors import CameraModelError, InvalidImageError, ViscompassError
from ..images import decode_image
from ..inputs import check_pixels

#: The encodings a camera driver usually publishes (others that ``rosbags-image`` knows work too).
COMMON_ENCODINGS = ("mono8", "mono16", "bgr8", "rgb8", "bgra8", "rgba8", "bayer_rggb8", "yuv422", "yuyv")


def _image_lib() -> Any:
    try:
        from rosbags.image import image as rimage
    except ImportError as exc:  # pragma: no cover - part of the ros extra
        raise ViscompassError("ROS image support needs rosbags-image: pip install 'viscompass[ros]'") from exc
    return rimage


def stamp_to_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` (``sec``, ``nanosec``) as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(t_ns: int) -> tuple[int, int]:
    """Integer nanoseconds as ``(sec, nanosec)``."""
    return int(t_ns // 1_000_000_000), int(t_ns % 1_000_000_000)


def image_from_msg(msg: Any, name: str = "image message") -> NDArray:
    """Pixels of a ``sensor_msgs/Image`` or ``sensor_msgs/CompressedImage`` message.

    Returns grey (H, W) for single-channel encodings (8/16 bit or float, converted later by the
    compass) and 8-bit BGR otherwise. Raises :class:`InvalidImageError` naming the problem for
    an unknown encoding, a size that does not fit the data, undecodable compressed bytes, or a
    size (declared by the fields or the compressed header) over the pixel budget
    (:func:`viscompass.inputs.max_pixels`), checked before anything is decoded or reshaped.
    """
    if hasattr(msg, "format") and not hasattr(msg, "encoding"):
        return _compressed(msg, name)
    rimage = _image_lib()
    encoding = str(msg.encoding)
    try:
        _depth, fmt, typestr, nchan = rimage.to_cvtype(encoding)
    except rimage.ImageFormatError:
        raise InvalidImageError(
            f"{name} has unsupported encoding {encoding!r}; publish one of {', '.join(COMMON_ENCODINGS)} or a CompressedImage"
        ) from None
    width, height, step = int(msg.width), int(msg.height), int(msg.step)
    dtype = np.dtype(typestr)
    row_bytes = width * nchan * dtype.itemsize
    data = np.frombuffer(memoryview(msg.data), dtype=np.uint8) if not isinstance(msg.data, np.ndarray) else msg.data
    data = data.reshape(-1).view(np.uint8)
    if width <= 0 or height <= 0:
        raise InvalidImageError(f"{name} is {width}x{height} pixels; the camera driver sent an empty image")
    check_pixels(width, height, name)
    if step < row_bytes or data.size < step * (height - 1) + row_bytes:
        raise InvalidImageError(
            f"{name} ({width}x{height} {encoding}, step {step}) needs {step * height} bytes but has {data.size}; "
            "check the driver's width, height, step and encoding"
        )
    if data.size < step * height:  # a last row without padding
        data = np.concatenate([data, np.zeros(step * height - data.size, np.uint8)])
    rows = data[: step * height].reshape(height, step)[:, :row_bytes]
    pixels = np.ascontiguousarray(rows).view(dtype).reshape((height, width) if nchan == 1 else (height, width, nchan))
    if dtype.itemsize > 1 and bool(msg.is_bigendian) != (not np.little_endian):
        pixels = pixels.byteswap()
    if nchan == 1 and fmt in (rimage.Format.GRAY, rimage.Format.GENERIC):
        return pixels
    try:
        return np.ascontiguousarray(rimage.convert_color(pixels, encoding, "bgr8"))
    except (rimage.ImageConversionError, cv2.error) as exc:
        raise InvalidImageError(f"{name}: cannot convert {encoding!r} to colour ({exc}); publish bgr8, rgb8 or mono8") from None


def _compressed(msg: Any, name: str) -> NDArray:  # 8 or 16 bit (a 16-bit PNG stays 16 bit)
    data = np.frombuffer(memoryview(msg.data), dtype=np.uint8) if not isinstance(msg.data, np.ndarray) else msg.data
    return decode_image(data, f"{name} (compressed, format {str(msg.format)!r}, {data.size} bytes)")


_CV_CODES = {
    ("bgr8", "rgb8"): cv2.COLOR_BGR2RGB,
    ("bgr8", "bgra8"): cv2.COLOR_BGR2BGRA,
    ("bgr8", "rgba8"): cv2.COLOR_BGR2RGBA,
    ("bgr8", "mono8"): cv2.COLOR_BGR2GRAY,
    ("bgra8", "bgr8"): cv2.COLOR_BGRA2BGR,
}


@dataclass(frozen=True)
class ImageFields:
    """The fields of a ``sensor_msgs/Image`` (without the header)."""

    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: NDArray[np.uint8]


def image_fields(image: NDArray, encoding: str | None = None) -> ImageFields:
    """Fields of a ``sensor_msgs/Image`` holding ``image`` (BGR, BGRA or grey; uint8 or uint16).

    ``encoding`` picks the published encoding (``bgr8``, ``rgb8``, ``mono8``, ...); the
    default is the image's own (``bgr8``/``bgra8``/``mono8``/``mono16``).
    """
    if image.ndim == 2:
        own = "mono16" if image.dtype == np.uint16 else "mono8"
    else:
        own = {3: "bgr8", 4: "bgra8"}[image.shape[2]]
    encoding = encoding or own
    code = _CV_CODES.get((own, encoding))
    if encoding == own:
        pixels = image
    elif code is not None:
        pixels = cv2.cvtColor(image, code)
    else:
        pixels = _image_lib().convert_color(image, own, encoding)
    pixels = np.ascontiguousarray(pixels)
    _d, _f, typestr, nchan = _image_lib().to_cvtype(encoding)
    if (pixels.shape[2] if pixels.ndim == 3 else 1) != nchan or pixels.dtype != np.dtype(typestr):
        raise InvalidImageError(f"cannot encode a {image.dtype} image with {own} pixels as {encoding}")
    step = pixels.shape[1] * (pixels.shape[2] if pixels.ndim == 3 else 1) * pixels.dtype.itemsize
    return ImageFields(
        int(pixels.shape[0]), int(pixels.shape[1]), encoding, int(not np.little_endian), step, pixels.reshape(-1).view(np.uint8)
    )


def camera_from_info_msg(msg: Any, mount: CameraMount | None = None, origin: str = "camera_info") -> CameraModel:
    """A :class:`CameraModel` from a ``sensor_msgs/CameraInfo`` message (ROS 2 ``k``/``d`` or ROS 1 ``K``/``D``)."""
    k = getattr(msg, "k", None)
    if k is None:
        k = getattr(msg, "K", None)
    if k is None:
        raise CameraModelError(f"{origin}: a CameraInfo message without a camera matrix (k); the camera driver must fill it")
    d = getattr(msg, "d", None)
    if d is None:
        d = getattr(msg, "D", [])
    try:
        data = {
            "image_width": int(msg.width),
            "image_height": int(msg.height),
            "camera_matrix": {"data": [float(v) for v in k]},
            "distortion_model": str(msg.distortion_model or "plumb_bob"),
            "distortion_coefficients": {"data": [float(v) for v in d]},
        }
    except (AttributeError, TypeError, ValueError) as exc:
        raise CameraModelError(f"{origin}: malformed CameraInfo message ({type(exc).__name__}: {exc})") from None
    return CameraModel.from_camera_info_dict(data, mount=mount, origin=origin)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rad, CCW about +z, REP 103) of a quaternion, intrinsic Z-Y'-X''; the form
    ``atan2(2(wz + xy), w² + x² - y² - z²)`` does not depend on the quaternion's norm."""
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``yaw`` (rad) about +z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


@dataclass(frozen=True)
class PositionPrior:
    """A localisation filter's position estimate: stamp (s), x, y and sigma (m)."""

    t: float
    x: float
    y: float
    sigma: float

    def near(self, stamp_ns: int, max_age: float) -> tuple[float, float, float] | None:
        """``(x, y, sigma)`` for a frame stamped ``stamp_ns``; ``None`` when more than
        ``max_age`` seconds away (or the frame is unstamped)."""
        if not stamp_ns or abs(stamp_ns * 1e-9 - self.t) > max_age:
            return None
        return self.x, self.y, self.sigma


def position_prior_from_msg(msg: Any) -> PositionPrior:
    """The prior of a ``geometry_msgs/PoseWithCovarianceStamped``: its position, and as sigma the
    root of the larger of its x and y variances. Refused (``ViscompassError``) when malformed,
    unstamped, or without a positive variance (zero means unknown, not exact)."""
    try:
        stamp = stamp_to_ns(msg.header.stamp)
        x, y = float(msg.pose.pose.position.x), float(msg.pose.pose.position.y)
        variance = max(float(msg.pose.covariance[0]), float(msg.pose.covariance[7]))
    except (AttributeError, TypeError, ValueError, IndexError) as exc:
        raise ViscompassError(f"malformed position prior message ({type(exc).__name__})") from None
    if not stamp:
        raise ViscompassError("a position prior without a header stamp cannot be matched to frames")
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(variance) and variance > 0.0):
        raise ViscompassError("a position prior needs finite x, y and positive x/y variances in its covariance")
    return PositionPrior(stamp * 1e-9, x, y, math.sqrt(variance))


#: CDR encapsulation ids (DDS-XTYPES 1.3, 7.6.3.1.2) -> (little-endian, XCDR2, delimited by a DHEADER)
_CDR_KINDS = {0x0000: (False, False, False), 0x0001: (True, False, False), 0x0006: (False, True, False)}
_CDR_KINDS |= {0x0007: (True, True, False), 0x0008: (False, True, True), 0x0009: (True, True, True)}
#: ``sensor_msgs/Imu`` after its header's frame_id: orientation (4) and its covariance (9), then angular_velocity x, y, z
_IMU_Z_DOUBLES = 4 + 9 + 2


def imu_rate_from_cdr(data: bytes | bytearray | memoryview) -> tuple[int, float]:
    """The header stamp (ns) and ``angular_velocity.z`` (rad/s) of a serialised ``sensor_msgs/Imu``
    (its CDR bytes as a ROS 2 rmw hands them over, with the 4-byte encapsulation header; XCDR1 or
    XCDR2, either byte order): the two fields the heading filter takes, read in place instead of
    deserialising the message's 37 numbers into Python objects.

    Raises ``ValueError`` for an unknown encapsulation or bytes too short.

    Examples
    --------
    >>> import struct
    >>> body = struct.pack("<iI", 12, 345) + struct.pack("<I", 2) + b"a\\0" + bytes(2) + struct.pack("<15dd", *([0.0] * 15), 0.25)
    >>> imu_rate_from_cdr(b"\\x00\\x01\\x00\\x00" + body + bytes(64))
    (12000000345, 0.25)
    """
    view = memoryview(data)
    if len(view) < 16:
        raise ValueError(f"{len(view)} bytes are too few for a sensor_msgs/Imu")
    kind = int.from_bytes(view[:2], "big")
    if kind not in _CDR_KINDS:
        raise ValueError(f"unknown CDR encapsulation 0x{kind:04x}")
    little, xcdr2, delimited = _CDR_KINDS[kind]
    order = "<" if little else ">"
    at = 4 + (4 if delimited else 0)  # the struct's DHEADER (its size) comes first when delimited
    sec, nanosec, length = struct.unpack_from(order + "iII", view, at)
    at += 12 + length  # past frame_id's characters (with their NUL)
    align = 4 if xcdr2 else 8  # XCDR2 aligns 8-byte values to 4 (offsets from the payload's start)
    at = 4 + -(-(at - 4) // align) * align
    (rate,) = struct.unpack_from(order + "d", view, at + 8 * _IMU_Z_DOUBLES)
    return sec * 1_000_000_000 + nanosec, rate
