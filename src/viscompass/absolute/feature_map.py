"""The feature map: descriptors tagged with the world bearing they were seen at.

Seed paper section 3.1: images at known headings are turned into features, each annotated
with ``image heading + bearing of the pixel`` (the pixel bearing comes from the camera model
and mount). Here a map also keeps, per feature, its bearing in the recording image and its
elevation (for the horizon mask), and per image its file, heading, position and camera.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import __version__
from ..camera import CameraModel, CameraMount
from ..errors import MapMismatchError, ViscompassError
from ..features import FeatureDetector, Features
from ..geometry import wrap_2pi


@dataclass(frozen=True)
class MapImage:
    """One recorded image of a map."""

    file: str
    heading: float  # rad, CCW from field +x
    x: float | None = None
    y: float | None = None
    camera: int = 0  # index into FeatureMap.cameras
    n_features: int = 0
    #: the camera's (pitch, roll) for this image (rad; replaces the mount's), ``None``: the mount's
    attitude: tuple[float, float] | None = None
    z: float | None = None  # camera height (m); ``None``: 0


@dataclass(frozen=True)
class LandmarkTable:
    """Landmarks of a map: ``ids`` (N,) per feature (-1 = bearing only), ``xy`` (L, 2) metres,
    ``cov`` (L, 3) as ``(var_x, cov_xy, var_y)``, ``rays`` (L,) observations used."""

    ids: NDArray[np.int32]
    xy: NDArray[np.float64]
    cov: NDArray[np.float64]
    rays: NDArray[np.int32]

    @staticmethod
    def empty(n_features: int) -> LandmarkTable:
        return LandmarkTable(np.full(n_features, -1, np.int32), np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0, np.int32))

    def __len__(self) -> int:
        return int(self.xy.shape[0])


@dataclass
class FeatureMap:
    """Map features (arrays of equal length N) and the images they came from.

    descriptors : (N, D) uint8 or float32.
    world_bearings : (N,) float64, rad in ``[0, 2*pi)``: image heading + pixel bearing.
    image_bearings : (N,) float32, rad: bearing of the feature in its recording image (robot frame).
    elevations : (N,) float32, rad: elevation of the feature's ray above the horizon.
    points : (N, 2) float32 pixel positions.
    image_ids : (N,) int32 index into ``images``.
    """

    detector: dict[str, Any]
    descriptors: NDArray[Any]
    world_bearings: NDArray[np.float64]
    image_bearings: NDArray[np.float32]
    elevations: NDArray[np.float32]
    points: NDArray[np.float32]
    image_ids: NDArray[np.int32]
    images: list[MapImage]
    cameras: list[CameraModel]
    created: str = ""
    package_version: str = __version__
    provenance: list[dict[str, Any]] = field(default_factory=list)
    build_options: dict[str, Any] = field(default_factory=dict)
    #: Confidence calibrations per estimator name (see ``viscompass.absolute.calibration``).
    calibration: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: Triangulated landmarks of a multi-position map (``viscompass.absolute.landmarks``).
    landmarks: LandmarkTable | None = None

    def __post_init__(self) -> None:
        n = self.descriptors.shape[0]
        for name in ("world_bearings", "image_bearings", "elevations", "points", "image_ids"):
            if getattr(self, name).shape[0] != n:
                raise ValueError(f"{name} has {getattr(self, name).shape[0]} rows, descriptors {n}")
        if n and (self.image_ids.min() < 0 or self.image_ids.max() >= len(self.images)):
            raise ValueError("image_ids refer to images that do not exist")
        if any(img.camera < 0 or img.camera >= len(self.cameras) for img in self.images):
            raise ValueError("an image refers to a camera that does not exist")
        if self.landmarks is not None:
            lm = self.landmarks
            if lm.ids.shape != (n,) or lm.xy.shape != (len(lm), 2) or lm.cov.shape != (len(lm), 3) or lm.rays.shape != (len(lm),):
                raise ValueError("the landmark table's shapes do not fit the map")
            if n and (lm.ids.min() < -1 or lm.ids.max() >= len(lm)):
                raise ValueError("landmark ids refer to landmarks that do not exist")

    # ----------------------------------------------------------------- summary values
    @property
    def detector_name(self) -> str:
        return str(self.detector["name"])

    def __len__(self) -> int:
        return int(self.descriptors.shape[0])

    @property
    def mean_features_per_image(self) -> float:
        """Mean number of features detected per map image, before compaction (the ``s`` of seed eq. 1)."""
        if not self.images:
            return 0.0
        return float(np.mean([img.n_features for img in self.images]))

    @property
    def positions(self) -> list[tuple[float, float]]:
        """Distinct recording positions (x, y) of the images that have one."""
        seen: list[tuple[float, float]] = []
        for img in self.images:
            if img.x is not None and img.y is not None and (img.x, img.y) not in seen:
                seen.append((img.x, img.y))
        return seen

    def landmark_summary(self) -> dict[str, Any]:
        """Landmark count, features on landmarks, and the distance of landmarks from the
        nearest recording position (quartiles, metres)."""
        lm = self.landmarks
        if lm is None or len(lm) == 0 or not self.positions:
            return {"landmarks": 0, "features_on_landmarks": 0, "bearing_only_features": len(self)}
        positions = np.array(self.positions)
        dist = np.min(np.linalg.norm(lm.xy[:, None, :] - positions[None, :, :], axis=2), axis=1)
        return {
            "landmarks": len(lm),
            "features_on_landmarks": int(np.sum(lm.ids >= 0)),
            "bearing_only_features": int(np.sum(lm.ids < 0)),
            "distance_quartiles_m": [round(float(v), 2) for v in np.percentile(dist, [0, 25, 50, 75, 100])],
            "median_position_sigma_m": round(float(np.median(np.sqrt((lm.cov[:, 0] + lm.cov[:, 2]) / 2))), 3),
        }

    def summary(self) -> dict[str, Any]:
        """Counts and settings for ``map info``."""
        headings = sorted(math.degrees(img.heading) for img in self.images)
        return {
            "features": len(self),
            "images": len(self.images),
            "mean_features_per_image": round(self.mean_features_per_image, 1),
            "detector": self.detector,
            "descriptor": f"{self.descriptors.shape[1]} x {self.descriptors.dtype}",
            "cameras": [c.to_dict() for c in self.cameras],
            "positions": self.positions,
            "heading_range_deg": [round(headings[0], 3), round(headings[-1], 3)] if headings else [],
            "created": self.created,
            "package_version": self.package_version,
            "provenance": self.provenance,
            "build_options": self.build_options,
            **self.landmark_summary(),
        }

    # ----------------------------------------------------------------- combining maps
    def merged(self, other: FeatureMap) -> FeatureMap:
        """A new map with the features and images of both (same detector and parameters)."""
        check_compatible(self.detector, other.detector, "merge")
        if self.descriptors.shape[1:] != other.descriptors.shape[1:] or self.descriptors.dtype != other.descriptors.dtype:
            raise MapMismatchError("the maps' descriptors differ in size or type; rebuild them with one detector")
        cameras = list(self.cameras)
        camera_map: list[int] = []
        for cam in other.cameras:
            if cam in cameras:
                camera_map.append(cameras.index(cam))
            else:
                cameras.append(cam)
                camera_map.append(len(cameras) - 1)
        images = list(self.images) + [replace(i, camera=camera_map[i.camera]) for i in other.images]
        offset = len(self.images)
        return FeatureMap(
            detector=dict(self.detector),
            descriptors=np.concatenate([self.descriptors, other.descriptors]),
            world_bearings=np.concatenate([self.world_bearings, other.world_bearings]),
            image_bearings=np.concatenate([self.image_bearings, other.image_bearings]),
            elevations=np.concatenate([self.elevations, other.elevations]),
            points=np.concatenate([self.points, other.points]),
            image_ids=np.concatenate([self.image_ids, other.image_ids + offset]).astype(np.int32),
            images=images,
            cameras=cameras,
            created=now_iso(),
            package_version=__version__,
            provenance=list(self.provenance) + list(other.provenance),
            build_options=dict(self.build_options),
        )


def check_compatible(a: dict[str, Any], b: dict[str, Any], action: str) -> None:
    """Refuse to combine maps whose detectors or detector parameters differ."""
    if a.get("name") != b.get("name"):
        raise MapMismatchError(
            f"cannot {action}: detector {a.get('name')!r} vs {b.get('name')!r}; build both maps with one detector"
        )
    pa, pb = a.get("params", {}), b.get("params", {})
    differing = sorted(k for k in set(pa) | set(pb) if k != "max_features" and pa.get(k) != pb.get(k))
    if differing:
        raise MapMismatchError(
            f"cannot {action}: {a.get('name')} parameters differ ({', '.join(differing)}); use the same settings"
        )


def now_iso() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


@dataclass(frozen=True)
class MapView:
    """An image to put into a map: pixels (or a loader), heading and position.

    ``attitude`` is the camera's ``(pitch, roll)`` (rad) for this image when it differs from
    the mount's (a moving head, a dataset's ``pitch_deg,roll_deg`` columns); it replaces the
    mount's pitch and roll, and ``heading`` is then the camera's (the base's plus any pan).
    """

    file: str
    heading: float  # rad
    load: Callable[[], NDArray[np.uint8]]
    x: float | None = None
    y: float | None = None
    #: the camera's (pitch, roll) for this image (rad: pitch > 0 looks down, roll > 0 right side
    #: down); replaces the camera mount's pitch and roll; ``None`` keeps the mount's
    attitude: tuple[float, float] | None = None
    z: float | None = None  # camera height (m)


def with_attitude(camera: CameraModel, attitude: tuple[float, float] | None) -> CameraModel:
    """``camera`` with its mount's pitch and roll replaced by ``attitude`` (rad; the mount's yaw
    stays: it is the camera's yaw on the robot); ``camera`` itself when ``attitude`` is ``None``."""
    if attitude is None:
        return camera
    pitch, roll = attitude
    if not (math.isfinite(pitch) and math.isfinite(roll)):
        raise ViscompassError(f"camera attitude {attitude} is not finite; give pitch and roll in radians")
    return camera.with_mount(CameraMount(yaw=camera.mount.yaw, pitch=float(pitch), roll=float(roll)))


def features_to_map_arrays(
    features: Features, camera: CameraModel, heading: float
) -> tuple[NDArray[np.float64], NDArray[np.float32], NDArray[np.float32]]:
    """World bearing, image bearing and elevation of each feature of one map image."""
    bearing, elevation = camera.bearings(features.points)
    return wrap_2pi(heading + bearing), bearing.astype(np.float32), elevation.astype(np.float32)


def build_feature_map(
    views: Sequence[MapView],
    detector: FeatureDetector,
    camera: CameraModel,
    *,
    mask: NDArray[np.uint8] | None = None,
    source: str = "",
    on_progress: Callable[[str], object] | None = None,
    on_skip: Callable[[str, str], object] | None = None,
) -> FeatureMap:
    """Detect features in every view and tag them with their world bearing.

    A view whose image cannot be used is reported through ``on_skip(file, reason)`` and left
    out; the map is refused when no view gives features.
    """
    parts: dict[str, list[NDArray[Any]]] = {k: [] for k in ("desc", "world", "bear", "elev", "pts", "ids")}
    images: list[MapImage] = []
    cameras: list[CameraModel] = []
    for view in views:
        try:
            image = view.load()
            feats = detector.detect(image, mask)  # validates the image first
            cam = camera.scaled_to(image.shape[1], image.shape[0])  # the attitude is the image's (MapImage), not a camera's
        except ViscompassError as exc:
            if on_skip is None:
                raise
            on_skip(view.file, str(exc))
            continue
        finally:
            if on_progress is not None:
                on_progress(view.file)
        if cam not in cameras:
            cameras.append(cam)
        world, bearing, elevation = features_to_map_arrays(feats, with_attitude(cam, view.attitude), view.heading)
        finite = np.isfinite(world) & np.isfinite(elevation)  # a calibration may not invert at the edges
        if not finite.all():
            feats, world, bearing, elevation = feats.subset(finite), world[finite], bearing[finite], elevation[finite]
        parts["desc"].append(feats.descriptors)
        parts["world"].append(world)
        parts["bear"].append(bearing)
        parts["elev"].append(elevation)
        parts["pts"].append(feats.points)
        parts["ids"].append(np.full(len(feats), len(images), np.int32))
        heading = float(wrap_2pi(view.heading))
        images.append(MapImage(view.file, heading, view.x, view.y, cameras.index(cam), len(feats), view.attitude, view.z))
    if not images:
        raise ViscompassError("no usable map image; check the images listed in index.csv")
    if sum(len(d) for d in parts["desc"]) == 0:
        raise ViscompassError("the map images gave no features; use textured views or another detector")
    return FeatureMap(
        detector=detector.spec.to_dict(),
        descriptors=np.concatenate(parts["desc"]),
        world_bearings=np.concatenate(parts["world"]),
        image_bearings=np.concatenate(parts["bear"]),
        elevations=np.concatenate(parts["elev"]),
        points=np.concatenate(parts["pts"]),
        image_ids=np.concatenate(parts["ids"]),
        images=images,
        cameras=cameras,
        created=now_iso(),
        package_version=__version__,
        provenance=[{"source": source, "images": len(images), "created": now_iso()}] if source else [],
        build_options={"mask": mask is not None},
    )
