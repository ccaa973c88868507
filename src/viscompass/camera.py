"""Camera model: intrinsics, distortion, mount; pixel -> undistorted ray -> bearing.

Frames (REP 103 / REP 105): the *optical* frame has x right, y down, z forward; the robot
*base* frame has x forward, y left, z up. The camera *mount* is the rotation of the camera body
(x forward, y left, z up) in the base frame, given as yaw, pitch, roll (intrinsic Z-Y'-X'').
Positive pitch tilts the optical axis down (right-hand rule about +y, the left axis).

A bearing is the counter-clockwise angle of a ray's horizontal projection from the base +x axis;
an elevation is the ray's angle above the horizontal plane. Baumann et al. (section 3.1) derive
the same angle from the camera calibration and the tf transform of the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .errors import CameraModelError
from .inputs import load_yaml, read_regular_file

#: The largest camera file read (a ROS camera_info YAML is about 1 KB).
MAX_CAMERA_FILE_BYTES = 1 << 20

#: The largest image side a camera may declare (OpenCV's own limit on image sides).
MAX_CAMERA_SIDE = 1 << 20

#: Camera body axes (x fwd, y left, z up) expressed from optical axes (x right, y down, z fwd).
_OPTICAL_TO_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

_SUPPORTED_DISTORTION = ("plumb_bob", "rational_polynomial", "none", "")
_DISTORTION_COUNTS = (0, 4, 5, 8, 12, 14)


@dataclass(frozen=True)
class CameraMount:
    """Rotation of the camera body in the robot base frame (radians)."""

    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0

    def rotation(self) -> NDArray[np.float64]:
        """``R = Rz(yaw) Ry(pitch) Rx(roll)``: camera-body vectors to base-frame vectors."""
        return rotation_zyx(self.yaw, self.pitch, self.roll)

    @classmethod
    def from_rotation(cls, rotation: NDArray[np.floating]) -> CameraMount:
        """The mount of a camera-body-to-base rotation ``R`` (inverse of :meth:`rotation`).

        ``yaw = atan2(R10, R00)``, ``pitch = asin(-R20)``, ``roll = atan2(R21, R22)``: the
        intrinsic Z-Y'-X'' angles of ``R = Rz(yaw) Ry(pitch) Rx(roll)``; at pitch +-90 degrees
        (gimbal lock) the roll is folded into the yaw.

        Examples
        --------
        >>> m = CameraMount.from_rotation(rotation_zyx(0.5, 0.3, -0.2))
        >>> [round(v, 12) for v in (m.yaw, m.pitch, m.roll)]
        [0.5, 0.3, -0.2]
        """
        r = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
        pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
        if abs(float(r[2, 0])) < 1.0 - 1e-12:
            return cls(math.atan2(float(r[1, 0]), float(r[0, 0])), pitch, math.atan2(float(r[2, 1]), float(r[2, 2])))
        return cls(math.atan2(-float(r[0, 1]), float(r[1, 1])), pitch, 0.0)

    @classmethod
    def from_optical_rotation(cls, rotation: NDArray[np.floating]) -> CameraMount:
        """The mount of an *optical*-frame-to-base rotation, e.g. the tf transform ``base_link``
        <- the image's ``frame_id`` (an optical frame: x right, y down, z forward, REP 103):
        ``R_base_body = R_base_optical @ optical_to_body^T``.

        Examples
        --------
        >>> level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # z forward -> x forward
        >>> CameraMount.from_optical_rotation(level) == CameraMount(0.0, 0.0, 0.0)
        True
        """
        return cls.from_rotation(np.asarray(rotation, dtype=np.float64).reshape(3, 3) @ _OPTICAL_TO_BODY.T)


def rotation_zyx(yaw: float, pitch: float, roll: float) -> NDArray[np.float64]:
    """Rotation matrix ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (intrinsic Z-Y'-X'').

    Parameters
    ----------
    yaw, pitch, roll : float
        Angles in radians, right-handed about z, y and x (REP 103).

    Returns
    -------
    ndarray of float64
        Shape (3, 3), a proper rotation.

    Examples
    --------
    >>> (rotation_zyx(math.pi / 2, 0.0, 0.0).round(12) + 0.0).tolist()  # x axis -> y axis
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class CameraModel:
    """Pinhole camera with optional plumb_bob / rational_polynomial distortion and a mount.

    Build one with :meth:`from_camera_info` (ROS ``camera_info`` YAML) or :meth:`from_fov`.
    """

    width: int
    height: int
    matrix: tuple[float, ...]  # row-major 3x3
    distortion: tuple[float, ...] = ()
    distortion_model: str = "plumb_bob"
    mount: CameraMount = field(default_factory=CameraMount)
    name: str = ""
    source: str = "fov"  # "camera_info" or "fov": where the intrinsics came from

    def __post_init__(self) -> None:
        if self.width < 2 or self.height < 2:
            raise CameraModelError(f"camera size {self.width}x{self.height} is too small; give the real image size")
        if self.width > MAX_CAMERA_SIDE or self.height > MAX_CAMERA_SIDE:
            raise CameraModelError(f"camera size {self.width}x{self.height} is too large; give the real image size")
        if len(self.matrix) != 9:
            raise CameraModelError("camera_matrix must have 9 values (3x3, row-major)")
        k = self.camera_matrix
        if not (k[0, 0] > 0 and k[1, 1] > 0) or not np.all(np.isfinite(k)):
            raise CameraModelError("camera_matrix needs positive finite focal lengths fx, fy")
        if self.distortion_model not in _SUPPORTED_DISTORTION:
            raise CameraModelError(
                f"distortion_model {self.distortion_model!r} is not supported; use plumb_bob "
                "or rational_polynomial (or convert the calibration)"
            )
        if not all(math.isfinite(d) for d in self.distortion):
            raise CameraModelError("distortion_coefficients must be finite numbers")
        if len(self.distortion) not in _DISTORTION_COUNTS:
            raise CameraModelError(
                f"{len(self.distortion)} distortion coefficients: OpenCV takes 4, 5, 8, 12 or 14 "
                f"({self.distortion_model} with 5 is plumb_bob, 8 is rational_polynomial)"
            )
        if not all(math.isfinite(a) for a in (self.mount.yaw, self.mount.pitch, self.mount.roll)):
            raise CameraModelError("the camera mount angles must be finite numbers")

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_fov(
        cls,
        width: int,
        height: int,
        hfov_deg: float,
        mount: CameraMount | None = None,
    ) -> CameraModel:
        """Ideal pinhole with square pixels and the principal point at the image centre.

        Parameters
        ----------
        width, height : int
            Image size in pixels.
        hfov_deg : float
            Horizontal field of view in degrees, in ``[1, 179)``.
        mount : CameraMount, optional
            Camera rotation in the base frame (default: level, looking along +x).

        Returns
        -------
        CameraModel
            ``fx = fy = (width / 2) / tan(hfov / 2)`` pixels, ``cx = (width - 1) / 2``,
            ``cy = (height - 1) / 2``, no distortion.

        Raises
        ------
        CameraModelError
            For a field of view out of range or an image smaller than 2x2.

        Examples
        --------
        >>> CameraModel.from_fov(640, 480, 90.0).camera_matrix.round(9).tolist()
        [[320.0, 0.0, 319.5], [0.0, 320.0, 239.5], [0.0, 0.0, 1.0]]
        """
        if not 1.0 <= hfov_deg < 179.0:
            raise CameraModelError(f"horizontal field of view {hfov_deg} deg is out of range; give 1 to 179 degrees")
        fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
        return cls(
            width=int(width),
            height=int(height),
            matrix=(fx, 0.0, cx, 0.0, fx, cy, 0.0, 0.0, 1.0),
            distortion=(),
            distortion_model="none",
            mount=mount or CameraMount(),
            source="fov",
        )

    @classmethod
    def from_camera_info(cls, path: str | Path, mount: CameraMount | None = None) -> CameraModel:
        """Read a ROS ``camera_info`` YAML as written by ``camera_calibration``.

        Only a regular file of at most :data:`MAX_CAMERA_FILE_BYTES` is read; YAML aliases are
        refused (they let a small file expand to gigabytes), and so are nesting too deep to
        parse and numbers out of range, each as a :class:`CameraModelError` naming the file.
        """
        path = Path(path)
        data = read_regular_file(path, "camera file", CameraModelError, max_bytes=MAX_CAMERA_FILE_BYTES)
        return cls.from_camera_info_yaml(data, mount=mount, origin=f"camera file {path}")

    @classmethod
    def from_camera_info_yaml(
        cls, data: bytes | str, mount: CameraMount | None = None, origin: str = "camera_info"
    ) -> CameraModel:
        """Parse the text of a ROS ``camera_info`` YAML (see :meth:`from_camera_info`)."""
        try:
            text = data.decode("utf-8-sig") if isinstance(data, bytes) else data
        except UnicodeDecodeError as exc:
            raise CameraModelError(
                f"{origin} is not UTF-8 text ({exc.reason} at byte {exc.start}); expected ROS camera_info YAML"
            ) from None
        mapping = load_yaml(text, origin, CameraModelError, "expected ROS camera_info YAML")
        return cls.from_camera_info_dict(mapping, mount=mount, origin=origin)

    @classmethod
    def from_camera_info_dict(cls, data: Any, mount: CameraMount | None = None, origin: str = "camera_info") -> CameraModel:
        """Build from the mapping of a ``camera_info`` YAML (keys as ROS writes them)."""
        if not isinstance(data, dict):
            raise CameraModelError(f"{origin}: expected a camera_info mapping, not {type(data).__name__}")
        missing = [k for k in ("image_width", "image_height", "camera_matrix") if k not in data]
        if missing:
            raise CameraModelError(
                f"{origin}: missing {', '.join(missing)}; a ROS camera_info YAML has image_width, "
                "image_height, camera_matrix, distortion_model, distortion_coefficients"
            )
        try:
            width = int(data["image_width"])
            height = int(data["image_height"])
            matrix = _matrix_values(data["camera_matrix"], 9, "camera_matrix", origin)
            dist_entry = data.get("distortion_coefficients", {"data": []})
            distortion = _matrix_values(dist_entry, None, "distortion_coefficients", origin)
        except (TypeError, ValueError, OverflowError) as exc:
            raise CameraModelError(f"{origin}: malformed camera_info ({exc})") from None
        model = str(data.get("distortion_model", "plumb_bob") or "plumb_bob")
        if model == "plumb_bob" and len(distortion) not in (0, 4, 5, 8):
            raise CameraModelError(f"{origin}: plumb_bob needs 5 distortion coefficients, got {len(distortion)}")
        return cls(
            width=width,
            height=height,
            matrix=tuple(matrix),
            distortion=tuple(distortion),
            distortion_model=model,
            mount=mount or CameraMount(),
            name=str(data.get("camera_name", "") or ""),
            source="camera_info",
        )

    # ----------------------------------------------------------------- (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able description (used in map metadata)."""
        return {
            "width": self.width,
            "height": self.height,
            "camera_matrix": list(self.matrix),
            "distortion_model": self.distortion_model,
            "distortion_coefficients": list(self.distortion),
            "mount_rpy_deg": [
                math.degrees(self.mount.roll),
                math.degrees(self.mount.pitch),
                math.degrees(self.mount.yaw),
            ],
            "name": self.name,
            "source": self.source,
            "hfov_deg": self.hfov_deg,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CameraModel:
        """Inverse of :meth:`to_dict`."""
        try:
            roll, pitch, yaw = (math.radians(float(v)) for v in data.get("mount_rpy_deg", [0, 0, 0]))
            return cls(
                width=int(data["width"]),
                height=int(data["height"]),
                matrix=tuple(float(v) for v in data["camera_matrix"]),
                distortion=tuple(float(v) for v in data.get("distortion_coefficients", [])),
                distortion_model=str(data.get("distortion_model", "plumb_bob")),
                mount=CameraMount(yaw=yaw, pitch=pitch, roll=roll),
                name=str(data.get("name", "")),
                source=str(data.get("source", "camera_info")),
            )
        except (KeyError, TypeError, ValueError, OverflowError) as exc:  # OverflowError: int(inf)
            raise CameraModelError(f"malformed camera description ({exc})") from exc

    # ----------------------------------------------------------------- derived values
    @property
    def camera_matrix(self) -> NDArray[np.float64]:
        """3x3 intrinsic matrix ``K``."""
        return np.asarray(self.matrix, dtype=np.float64).reshape(3, 3)

    @property
    def dist_coeffs(self) -> NDArray[np.float64]:
        """Distortion coefficients as OpenCV expects them (empty when there are none)."""
        return np.asarray(self.distortion, dtype=np.float64)

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view of the undistorted pinhole (degrees), outer pixel edges included."""
        k = self.camera_matrix
        left = math.atan2(k[0, 2] + 0.5, k[0, 0])
        right = math.atan2(self.width - 0.5 - k[0, 2], k[0, 0])
        return math.degrees(left + right)

    def with_mount(self, mount: CameraMount) -> CameraModel:
        """A copy of this camera with another mount."""
        return CameraModel(
            width=self.width,
            height=self.height,
            matrix=self.matrix,
            distortion=self.distortion,
            distortion_model=self.distortion_model,
            mount=mount,
            name=self.name,
            source=self.source,
        )

    def scaled_to(self, width: int, height: int) -> CameraModel:
        """This calibration for images of another resolution with the same aspect ratio.

        Parameters
        ----------
        width, height : int
            The new image size in pixels.

        Returns
        -------
        CameraModel
            Focal lengths scaled, principal point scaled about the pixel-centre convention
            (``c' = (c + 0.5) s - 0.5``); ``self`` when the size is unchanged.

        Raises
        ------
        CameraModelError
            When the aspect ratio differs by more than 1% (a crop, not a scaling).

        Examples
        --------
        >>> CameraModel.from_fov(640, 480, 90.0).scaled_to(320, 240).camera_matrix.round(9).tolist()
        [[160.0, 0.0, 159.5], [0.0, 160.0, 119.5], [0.0, 0.0, 1.0]]
        """
        if (width, height) == (self.width, self.height):
            return self
        sx, sy = width / self.width, height / self.height
        if abs(sx - sy) > 0.01 * max(sx, sy):
            raise CameraModelError(
                f"image size {width}x{height} does not match the camera calibration "
                f"{self.width}x{self.height}; calibrate at this resolution or resize the images"
            )
        k = self.camera_matrix.copy()
        k[0, 0] *= sx
        k[1, 1] *= sy
        k[0, 2] = (k[0, 2] + 0.5) * sx - 0.5
        k[1, 2] = (k[1, 2] + 0.5) * sy - 0.5
        return CameraModel(
            width=width,
            height=height,
            matrix=tuple(float(v) for v in k.ravel()),
            distortion=self.distortion,
            distortion_model=self.distortion_model,
            mount=self.mount,
            name=self.name,
            source=self.source,
        )

    # ----------------------------------------------------------------- projections
    def optical_to_base(self) -> NDArray[np.float64]:
        """Rotation taking optical-frame vectors (x right, y down, z forward) to the base frame.

        Returns
        -------
        ndarray of float64
            Shape (3, 3): ``mount.rotation() @ optical_to_body``; apply as ``R @ v``.
        """
        return self.mount.rotation() @ _OPTICAL_TO_BODY

    def normalized_points(self, points: NDArray[np.floating]) -> NDArray[np.float64]:
        """Undistorted normalised image coordinates ``(x/z, y/z)`` of pixels.

        The camera matrix (skew included) is inverted first and the distortion model is undone
        on the normalised coordinates (iteratively, to 1e-12), as the model is defined;
        OpenCV's own functions ignore skew.

        Parameters
        ----------
        points : ndarray of float
            Pixel coordinates ``(u, v)`` (x right, y down), reshaped to (N, 2).

        Returns
        -------
        ndarray of float64
            Shape (N, 2), dimensionless coordinates in the optical frame.

        Examples
        --------
        >>> cam = CameraModel.from_fov(640, 480, 90.0)
        >>> cam.normalized_points(np.array([[639.5, 239.5], [319.5, 239.5]])).round(9).tolist()
        [[1.0, 0.0], [0.0, 0.0]]
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0:
            return np.zeros((0, 2), dtype=np.float64)
        k = self.camera_matrix
        y = (pts[:, 1] - k[1, 2]) / k[1, 1]
        x = (pts[:, 0] - k[0, 2] - k[0, 1] * y) / k[0, 0]
        dist = self.dist_coeffs
        if dist.size == 0 or not np.any(dist):
            return np.stack([x, y], axis=1)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
        src = np.stack([x, y], axis=1).reshape(-1, 1, 2)
        eye = np.eye(3)
        if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4
            und = cv2.undistortPointsIter(src, eye, dist, None, None, criteria)
        else:  # OpenCV 5 takes the criteria in undistortPoints itself
            und = cv2.undistortPoints(src, eye, dist, None, None, None, criteria)
        return und.reshape(-1, 2).astype(np.float64)

    def rays(self, points: NDArray[np.floating]) -> NDArray[np.float64]:
        """Unit rays of pixels in the robot base frame (x forward, y left, z up; REP 103).

        Parameters
        ----------
        points : ndarray of float
            Pixel coordinates ``(u, v)``, reshaped to (N, 2).

        Returns
        -------
        ndarray of float64
            Shape (N, 3), unit vectors.

        Examples
        --------
        >>> CameraModel.from_fov(640, 480, 90.0).rays(np.array([[319.5, 239.5]])).round(9).tolist()
        [[1.0, 0.0, 0.0]]
        """
        xy = self.normalized_points(points)
        optical = np.empty((len(xy), 3))
        optical[:, :2] = xy
        optical[:, 2] = 1.0
        # the row norms as np.linalg.norm computes them (sqrt of the summed squares), without its checks
        optical /= np.sqrt(np.add.reduce(optical * optical, axis=1, keepdims=True))
        return optical @ self.optical_to_base().T

    def bearings(self, points: NDArray[np.floating]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Bearing and elevation of each pixel's ray in the robot base frame.

        The angle offset of a feature from its position in the image and the camera
        calibration and mount (Baumann et al., section 3.1); with the robot's heading added it
        is the feature's world bearing.

        Parameters
        ----------
        points : ndarray of float
            Pixel coordinates ``(u, v)``, reshaped to (N, 2).

        Returns
        -------
        bearing : ndarray of float64
            Shape (N,), radians counter-clockwise from the base +x axis, in ``[-pi, pi]``
            (left of the optical axis is positive).
        elevation : ndarray of float64
            Shape (N,), radians above the horizontal plane.

        Examples
        --------
        >>> cam = CameraModel.from_fov(640, 480, 90.0)
        >>> b, e = cam.bearings(np.array([[639.5, 239.5], [319.5, -80.5]]))
        >>> np.degrees(b).round(9).tolist(), np.degrees(e).round(9).tolist()
        ([-45.0, 0.0], [0.0, 45.0])
        """
        r = self.rays(points)
        bearing = np.arctan2(r[:, 1], r[:, 0])
        elevation = np.arctan2(r[:, 2], np.hypot(r[:, 0], r[:, 1]))
        return bearing, elevation

    def project(self, rays_base: NDArray[np.floating]) -> NDArray[np.float64]:
        """Pixels of base-frame rays (inverse of :meth:`rays`), distortion applied.

        Parameters
        ----------
        rays_base : ndarray of float
            Direction vectors in the base frame (any length), reshaped to (N, 3).

        Returns
        -------
        ndarray of float64
            Shape (N, 2), pixel coordinates ``(u, v)``; NaN for rays not in front of the camera.

        Examples
        --------
        >>> cam = CameraModel.from_fov(640, 480, 90.0)
        >>> cam.project(np.array([[1.0, 0.0, 0.0], [1.0, -1.0, 0.0], [-1.0, 0.0, 0.0]])).round(9).tolist()
        [[319.5, 239.5], [639.5, 239.5], [nan, nan]]
        """
        r = np.asarray(rays_base, dtype=np.float64).reshape(-1, 3)
        optical = r @ self.optical_to_base()  # inverse rotation: R^T applied to row vectors
        out = np.full((len(r), 2), np.nan)
        front = optical[:, 2] > 1e-9
        if np.any(front):
            normalised, _ = cv2.projectPoints(  # distorted normalised coordinates (identity matrix)
                optical[front].reshape(-1, 1, 3),
                np.zeros(3),
                np.zeros(3),
                np.eye(3),
                self.dist_coeffs if self.dist_coeffs.size else None,
            )
            xd, yd = normalised.reshape(-1, 2).T
            k = self.camera_matrix
            out[front] = np.column_stack([k[0, 0] * xd + k[0, 1] * yd + k[0, 2], k[1, 1] * yd + k[1, 2]])
        return out


def camera_from_options(
    camera_file: str | Path | None = None,
    hfov_deg: float | None = None,
    mount: CameraMount | None = None,
    *,
    fallback_yaml: str | Path | None = None,
    image_size: tuple[int, int] | None = None,
) -> CameraModel | None:
    """The camera of a ``camera_info`` YAML (``camera_file``) first, then of a field of view
    (``hfov_deg``, which needs ``image_size``), then of ``fallback_yaml`` (e.g. a dataset's own
    ``camera.yaml``), with ``mount``; ``None`` when nothing describes a camera."""
    mount = mount or CameraMount()
    if camera_file is not None:
        return CameraModel.from_camera_info(camera_file, mount)
    if hfov_deg is not None:
        if image_size is None:
            raise CameraModelError("--hfov needs the image size; give images or use --camera")
        return CameraModel.from_fov(image_size[0], image_size[1], hfov_deg, mount)
    if fallback_yaml is not None:
        return CameraModel.from_camera_info(fallback_yaml, mount)
    return None


def _matrix_values(entry: Any, expected: int | None, key: str, origin: str) -> list[float]:
    """Values of a ROS YAML matrix entry (``{rows, cols, data}``) or of a plain list."""
    values = entry.get("data") if isinstance(entry, dict) else entry
    if values is None:
        values = []
    if not isinstance(values, (list, tuple)):
        raise CameraModelError(f"{origin}: {key} must hold a list of numbers under 'data'")
    try:
        numbers = [float(v) for v in values]
    except (TypeError, ValueError, OverflowError):
        raise CameraModelError(f"{origin}: {key} holds a value that is not a number") from None
    if not all(math.isfinite(v) for v in numbers):
        raise CameraModelError(f"{origin}: {key} holds a value that is not finite (inf or nan); check the calibration")
    if expected is not None and len(numbers) != expected:
        raise CameraModelError(f"{origin}: {key} must have {expected} values, got {len(numbers)}")
    return numbers


def camera_info_yaml(camera: CameraModel) -> str:
    """The camera as a ROS ``camera_info`` YAML text (the mount is not part of that format)."""
    k = ", ".join(f"{v:.6f}" for v in camera.matrix)
    coefficients = camera.distortion or (0.0,) * 5
    model = camera.distortion_model if camera.distortion_model in ("plumb_bob", "rational_polynomial") else "plumb_bob"
    d = ", ".join(f"{v:.8f}" for v in coefficients)
    return (
        f"image_width: {camera.width}\nimage_height: {camera.height}\ncamera_name: {camera.name or 'rendered'}\n"
        f"camera_matrix:\n  rows: 3\n  cols: 3\n  data: [{k}]\n"
        f"distortion_model: {model}\ndistortion_coefficients:\n  rows: 1\n  cols: {len(coefficients)}\n  data: [{d}]\n"
    )
