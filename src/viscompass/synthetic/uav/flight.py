"""Downward-looking UAV test sequences rendered from a real aerial photograph.

The four outdoor scenarios of the relative-compass paper (section 4.2) at its three light
levels: ``ScSe`` static UAV in a static scene, ``ScDe`` static UAV with moving vehicles and
cloud shadows, ``RcSe`` rotating UAV, ``RcDe`` rotating UAV in the dynamic scene; lights
``bright``, ``medium``, ``dark`` (+++, ++, +). Each frame is one homography warp of the photo
(:mod:`.uav_camera`); the flight comes from :mod:`.uav_motion`, the moving scene from
:mod:`.uav_scene`, exposure and noise from :mod:`.uav_sensor`.

Ground truth follows ``docs/conventions.md``: yaw of the vehicle, counter-clockwise seen from above,
unwrapped, 0 at the first frame; image top = vehicle forward. The two scenarios of one flight
kind (``ScSe``/``ScDe``, ``RcSe``/``RcDe``) fly the same trajectory for a given seed, and the
three light levels of a scenario share flight and scene, so results compare like for like.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from ...camera import CameraModel
from ...errors import ViscompassError
from . import motion as uav_motion
from .camera import UavPose, footprint, footprint_radius, ground_to_image, image_corners, photo_to_image
from .motion import MOTIONS, MotionProfile, Trajectory
from .scene import CloudShadows, Vehicle, draw_vehicles, make_clouds, make_vehicles
from .sensor import LIGHTS, SENSORS, LightLevel, SensorEffects, compress, expose, vignette

#: Scenario name -> (rotating UAV, dynamic scene).
SCENARIOS: dict[str, tuple[bool, bool]] = {
    "ScSe": (False, False),
    "ScDe": (False, True),
    "RcSe": (True, False),
    "RcDe": (True, True),
}
LIGHT_NAMES = tuple(LIGHTS)
#: Most exposure sub-frames averaged for motion blur, and their spacing (image pixels at the corners).
MAX_BLUR_SAMPLES = 8
BLUR_STEP_PX = 1.5


@dataclass(frozen=True)
class UavSequenceSpec:
    """What to render: scenario, light level, duration, frame rate, camera and seed.

    ``altitude_m=None`` picks the altitude at which one image pixel covers about one photo
    pixel, lowered when needed so the footprint stays inside the photo (:func:`default_altitude`).
    """

    scenario: str = "ScSe"
    light: str = "bright"
    seconds: float = 20.0
    fps: float = 30.0
    size: tuple[int, int] = (640, 480)
    hfov_deg: float = 50.0
    altitude_m: float | None = None
    seed: int = 0
    motion_blur: bool = True
    motion: str = "calm"
    sensor: str = "clean"

    def __post_init__(self) -> None:
        if self.motion not in MOTIONS:
            raise ViscompassError(f"unknown motion profile {self.motion!r}; give one of {', '.join(MOTIONS)}")
        if self.sensor not in SENSORS:
            raise ViscompassError(f"unknown sensor profile {self.sensor!r}; give one of {', '.join(SENSORS)}")
        if self.scenario not in SCENARIOS:
            raise ViscompassError(f"unknown scenario {self.scenario!r}; give one of {', '.join(SCENARIOS)}")
        if self.light not in LIGHTS:
            raise ViscompassError(f"unknown light level {self.light!r}; give one of {', '.join(LIGHTS)}")
        if not (math.isfinite(self.seconds) and self.seconds > 0):
            raise ViscompassError(f"duration {self.seconds} s is not positive; give seconds > 0")
        if not (math.isfinite(self.fps) and 0 < self.fps <= 1000):
            raise ViscompassError(f"frame rate {self.fps} is out of range; give 0 < fps <= 1000")
        if self.frame_count < 1:
            raise ViscompassError(f"{self.seconds} s at {self.fps} fps is less than one frame; give a longer duration")
        if len(self.size) != 2 or not all(16 <= int(v) <= 8192 for v in self.size):
            raise ViscompassError(f"image size {self.size} is out of range; give 16x16 to 8192x8192")
        if not 1.0 <= self.hfov_deg <= 150.0:
            raise ViscompassError(f"horizontal field of view {self.hfov_deg} deg is out of range; give 1 to 150 degrees")
        if self.altitude_m is not None and not (math.isfinite(self.altitude_m) and self.altitude_m > 0):
            raise ViscompassError(f"altitude {self.altitude_m} m is not positive; give an altitude > 0")

    @property
    def name(self) -> str:
        """Folder name of the sequence, e.g. ``RcDe-dark`` (``RcDe-dark-agile-consumer`` off the defaults)."""
        extra = "" if (self.motion, self.sensor) == ("calm", "clean") else f"-{self.motion}-{self.sensor}"
        return f"{self.scenario}-{self.light}{extra}"

    @property
    def motion_profile(self) -> MotionProfile:
        return MOTIONS[self.motion]

    @property
    def sensor_effects(self) -> SensorEffects:
        return SENSORS[self.sensor]

    @property
    def rotating(self) -> bool:
        return SCENARIOS[self.scenario][0]

    @property
    def dynamic(self) -> bool:
        return SCENARIOS[self.scenario][1]

    @property
    def frame_count(self) -> int:
        return int(round(self.seconds * self.fps))

    def camera(self) -> CameraModel:
        """The ideal pinhole camera of the sequence (principal point at the image centre)."""
        return CameraModel.from_fov(self.size[0], self.size[1], self.hfov_deg)


@dataclass(frozen=True)
class UavFrame:
    """One rendered frame: index, time (s), BGR image, truth yaw (rad, unwrapped, 0 at frame 0), pose."""

    index: int
    t: float
    image: NDArray[np.uint8]
    yaw_rad: float
    pose: UavPose


@dataclass(frozen=True)
class UavFlight:
    """Everything a sequence needs before the first frame: camera, altitude, trajectory, scene."""

    spec: UavSequenceSpec
    camera: CameraModel
    gsd: float
    photo_size: tuple[int, int]
    altitude: float
    trajectory: Trajectory
    light: LightLevel
    vehicles: list[Vehicle] = field(default_factory=list)
    clouds: CloudShadows | None = None

    @property
    def times(self) -> NDArray[np.float64]:
        return np.arange(self.spec.frame_count) / self.spec.fps

    def homography(self, t: float) -> NDArray[np.float64]:
        """Photo pixels -> image pixels at time ``t`` (s)."""
        return photo_to_image(self.camera, self.trajectory.pose(t), self.photo_size, self.gsd)

    def truth_yaw(self) -> NDArray[np.float64]:
        """Truth yaw (rad) of every frame: unwrapped, 0 at the first frame."""
        yaw = self.trajectory.yaw_at(self.times)
        return yaw - yaw[0]


def max_altitude(photo_size: tuple[int, int], gsd: float, camera: CameraModel, profile: MotionProfile = MOTIONS["calm"]) -> float:
    """Highest altitude (m) at which any flight of ``profile`` keeps the footprint inside the photo.

    A bound for every yaw: the footprint's circumscribed circle at the highest point of the
    flight, tilted by the largest roll/pitch, plus the largest drift, fits in the photo's
    shorter side.
    """
    half_side = 0.5 * min(photo_size) * gsd - profile.max_drift_m - 2.0 * gsd
    reach = (1.0 + profile.climb) * footprint_radius(camera, 1.5 * profile.max_tilt)
    return max(half_side, 0.0) / reach


def default_altitude(
    photo_size: tuple[int, int], gsd: float, camera: CameraModel, profile: MotionProfile = MOTIONS["calm"]
) -> float:
    """Altitude (m) where an image pixel covers one photo pixel, or :func:`max_altitude` if lower."""
    native = gsd * camera.camera_matrix[0, 0]
    highest = max_altitude(photo_size, gsd, camera, profile)
    if highest < 1.0:
        w, h = photo_size
        raise ViscompassError(
            f"the photo ({w}x{h} px at {gsd:g} m/px = {w * gsd:.0f}x{h * gsd:.0f} m) is too small for the camera's "
            "footprint; give a larger photo, a larger --gsd or a narrower --hfov"
        )
    return math.floor(10.0 * min(native, highest)) / 10.0


def _rng(seed: int, *stream: str) -> np.random.Generator:
    """A generator for one named stream of a seed (independent of the others)."""
    return np.random.default_rng([seed & 0xFFFFFFFF, *(zlib.crc32(s.encode()) for s in stream)])


def plan_uav_flight(photo_size: tuple[int, int], spec: UavSequenceSpec, gsd: float) -> UavFlight:
    """Camera, altitude, trajectory and scene of ``spec`` over a photo of ``photo_size`` (w, h) px.

    Raises :class:`ViscompassError` when the camera footprint would leave the photo.
    """
    if not (math.isfinite(gsd) and gsd > 0):
        raise ViscompassError(f"ground sample distance {gsd} m/px is not positive; give --gsd > 0")
    camera = spec.camera()
    profile = spec.motion_profile
    altitude = spec.altitude_m if spec.altitude_m is not None else default_altitude(photo_size, gsd, camera, profile)
    fly = uav_motion.turn if spec.rotating else uav_motion.hover
    trajectory = fly(spec.seconds, altitude, _rng(spec.seed, "turn" if spec.rotating else "hover"), profile)
    flight = UavFlight(spec, camera, gsd, photo_size, altitude, trajectory, LIGHTS[spec.light])
    _check_footprint(flight)
    return flight


def _with_scene(flight: UavFlight, photo: NDArray[np.uint8]) -> UavFlight:
    """``flight`` with its vehicles and cloud shadows when the scenario is dynamic."""
    if not flight.spec.dynamic:
        return flight
    rng = _rng(flight.spec.seed, "scene")
    profile = flight.spec.motion_profile
    reach = flight.altitude * (1.0 + profile.climb) * footprint_radius(flight.camera, 0.05) + profile.max_drift_m
    vehicles = make_vehicles(photo, flight.gsd, rng, reach)
    return replace(flight, vehicles=vehicles, clouds=make_clouds(rng))


def _check_footprint(flight: UavFlight) -> None:
    w, h = flight.photo_size
    for i, t in enumerate(flight.times):
        corners = footprint(flight.homography(float(t)), flight.camera)
        inside = np.isfinite(corners).all() and corners.min() >= 1.0 and (corners.max(axis=0) <= (w - 2.0, h - 2.0)).all()
        if not inside:
            highest = max_altitude(flight.photo_size, flight.gsd, flight.camera, flight.spec.motion_profile)
            raise ViscompassError(
                f"at {flight.altitude:g} m the camera's view leaves the photo (frame {i}, t={t:.2f} s; the photo covers "
                f"{w * flight.gsd:.0f}x{h * flight.gsd:.0f} m); give --altitude {math.floor(highest * 10) / 10:g} or lower, "
                "or a larger photo"
            )


def render_uav_sequence(photo_bgr: NDArray[np.uint8], spec: UavSequenceSpec, gsd_m: float) -> Iterator[UavFrame]:
    """Render ``spec`` over ``photo_bgr`` (nadir aerial photo, ``gsd_m`` metres per pixel) in memory.

    Checks everything (photo, spec, footprint) before returning, so errors surface at the call,
    not at the first frame.
    """
    return start_uav_sequence(photo_bgr, spec, gsd_m)[1]


def start_uav_sequence(photo_bgr: NDArray[np.uint8], spec: UavSequenceSpec, gsd_m: float) -> tuple[UavFlight, Iterator[UavFrame]]:
    """:func:`render_uav_sequence` that also returns the planned flight (altitude, camera, scene)."""
    photo = _check_photo(photo_bgr)
    flight = _with_scene(plan_uav_flight((photo.shape[1], photo.shape[0]), spec, gsd_m), photo)
    return flight, _frames(photo, flight)


def _check_photo(photo: NDArray) -> NDArray[np.uint8]:
    if not isinstance(photo, np.ndarray) or photo.dtype != np.uint8 or photo.ndim != 3 or photo.shape[2] != 3:
        shape = getattr(photo, "shape", None)
        raise ViscompassError(f"the aerial photo must be a BGR uint8 image (H, W, 3), got shape {shape}")
    if min(photo.shape[:2]) < 64:
        raise ViscompassError(f"the aerial photo is {photo.shape[1]}x{photo.shape[0]} px; give at least 64x64")
    return np.ascontiguousarray(photo)


def _frames(photo: NDArray[np.uint8], flight: UavFlight) -> Iterator[UavFrame]:
    spec, camera = flight.spec, flight.camera
    size = (camera.width, camera.height)
    times = flight.times
    yaw0 = float(flight.trajectory.yaw_at(times[:1])[0])
    seeds = _rng(spec.seed, spec.scenario, spec.light, "noise").integers(0, 2**31 - 1, len(times))
    ground = photo.copy() if flight.vehicles else photo
    effects = spec.sensor_effects
    lens = vignette(size, effects.vignetting) if effects.vignetting > 0 else None
    gain = 1.0 + uav_motion.wander(_rng(spec.seed, "exposure"), times, effects.exposure_wander, 0.05, 0.3)
    for i, t in enumerate(times):
        t = float(t)
        pose = flight.trajectory.pose(t)
        if flight.vehicles:
            np.copyto(ground, photo)
            draw_vehicles(ground, flight.vehicles, t)
        scene = _exposed_view(ground, flight, t, pose, size)
        if effects.lens_sigma > 0:
            scene = cast(NDArray[np.float32], cv2.GaussianBlur(scene, (0, 0), effects.lens_sigma))
        shade = None if flight.clouds is None else flight.clouds.render(ground_to_image(camera, pose), size, t)
        if lens is not None or effects.exposure_wander > 0:
            light = np.full((size[1], size[0]), gain[i], np.float32) if lens is None else lens * np.float32(gain[i])
            shade = light if shade is None else cast(NDArray[np.float32], cv2.multiply(shade, light))
        image = compress(expose(scene, flight.light, int(seeds[i]), shade), effects.jpeg_quality)
        yield UavFrame(i, t, image, pose.yaw - yaw0, pose)


def _exposed_view(
    ground: NDArray[np.uint8], flight: UavFlight, t: float, pose: UavPose, size: tuple[int, int]
) -> NDArray[np.float32]:
    """The ground seen at ``pose`` (float32), averaged over the exposure when it moves > 1 px."""
    samples = exposure_samples(flight, t) if flight.spec.motion_blur else 1
    if samples == 1:
        return _warp(ground, photo_to_image(flight.camera, pose, flight.photo_size, flight.gsd), size).astype(np.float32)
    acc = np.zeros((size[1], size[0], 3), np.float32)
    half = 0.5 * flight.light.exposure_s
    for s in np.linspace(t - half, t + half, samples):
        cv2.accumulate(_warp(ground, flight.homography(float(s)), size), acc)
    return acc * np.float32(1.0 / samples)


def _warp(ground: NDArray[np.uint8], homography: NDArray[np.float64], size: tuple[int, int]) -> NDArray[np.uint8]:
    warped = cv2.warpPerspective(ground, homography, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return cast(NDArray[np.uint8], warped)


def exposure_samples(flight: UavFlight, t: float) -> int:
    """Sub-frames averaged for the frame at ``t``: one per :data:`BLUR_STEP_PX` the image corners
    move while the shutter is open (1 when they move less than a pixel), at most
    :data:`MAX_BLUR_SAMPLES`."""
    half = 0.5 * flight.light.exposure_s
    opened, closed = flight.homography(t - half), flight.homography(t + half)
    ground = np.column_stack([footprint(opened, flight.camera), np.ones(4)])
    moved = ground @ closed.T
    shift = float(np.hypot(*(moved[:, :2] / moved[:, 2:] - image_corners(flight.camera)).T).max())
    return min(MAX_BLUR_SAMPLES, math.ceil(shift / BLUR_STEP_PX)) if shift > 1.0 else 1
