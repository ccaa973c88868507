"""The map file: one safetensors file with a JSON metadata block and a SHA-256 digest.

Why safetensors: it stores raw arrays behind a JSON header and nothing else, so loading an
untrusted map cannot run code (unlike pickle, which the seed used, section 3.1). The header's
``__metadata__`` holds:

* ``format`` = ``viscompass-map`` and ``format_version`` (an integer; maps from a newer
  version are refused with a message to upgrade);
* ``viscompass``: JSON with the detector and its parameters, the cameras, the images (file,
  heading, position, camera, feature count), creation time, package version and provenance;
* ``sha256``: digest of the JSON and of every array (name, dtype, shape, bytes), so a corrupt
  or edited file is detected. The digest catches accidents and naive edits, not a forger who
  recomputes it: the file is safe to *load*, its *content* is only as trusted as its source.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import write_bytes_atomic
from ..camera import CameraModel
from ..errors import MapFormatError, MapMismatchError, ViscompassError
from ..features import descriptor_width, detector_from_spec
from .calibration import ConfidenceCalibration
from .feature_map import FeatureMap, LandmarkTable, MapImage

FORMAT_NAME = "viscompass-map"
#: 1: features and bearings; 2: adds the landmark table of multi-position maps.
FORMAT_VERSION = 2
_ARRAYS = ("descriptors", "world_bearings", "image_bearings", "elevations", "points", "image_ids")
_LANDMARK_ARRAYS = {"landmark_ids": np.int32, "landmarks": np.float64, "landmark_cov": np.float64, "landmark_rays": np.int32}
_DTYPES = {
    "world_bearings": np.float64,
    "image_bearings": np.float32,
    "elevations": np.float32,
    "points": np.float32,
    "image_ids": np.int32,
}


def _digest(meta_json: str, arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    h.update(meta_json.encode("utf-8"))
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"|{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def map_to_bytes(fmap: FeatureMap) -> bytes:
    """Serialise a map (see the module docstring for the layout)."""
    from safetensors.numpy import save

    meta = {
        "detector": fmap.detector,
        "cameras": [c.to_dict() for c in fmap.cameras],
        "images": [
            {
                "file": i.file,
                "heading_deg": math.degrees(i.heading),
                "x": i.x,
                "y": i.y,
                "camera": i.camera,
                "n_features": i.n_features,
            }
            for i in fmap.images
        ],
        "mean_features_per_image": fmap.mean_features_per_image,
        "created": fmap.created,
        "package_version": fmap.package_version,
        "provenance": fmap.provenance,
        "build_options": fmap.build_options,
        "calibration": fmap.calibration,
    }
    meta_json = json.dumps(meta, sort_keys=True)
    arrays = {name: np.ascontiguousarray(getattr(fmap, name)) for name in _ARRAYS}
    table = fmap.landmarks if fmap.landmarks is not None else LandmarkTable.empty(len(fmap))
    arrays.update(
        landmark_ids=np.ascontiguousarray(table.ids, np.int32),
        landmarks=np.ascontiguousarray(table.xy, np.float64).reshape(-1, 2),
        landmark_cov=np.ascontiguousarray(table.cov, np.float64).reshape(-1, 3),
        landmark_rays=np.ascontiguousarray(table.rays, np.int32),
    )
    header = {
        "format": FORMAT_NAME,
        "format_version": str(FORMAT_VERSION),
        "viscompass": meta_json,
        "sha256": _digest(meta_json, arrays),
    }
    return save(arrays, metadata=header)


def save_map(fmap: FeatureMap, path: str | Path) -> None:
    """Write a map file atomically (temporary file + rename)."""
    write_bytes_atomic(path, map_to_bytes(fmap))


def _read_header(data: bytes, origin: str) -> dict[str, Any]:
    if len(data) < 8:
        raise MapFormatError(f"{origin} is not a viscompass map (file too short); rebuild it with 'viscompass map build'")
    (length,) = struct.unpack("<Q", data[:8])
    if length > len(data) - 8 or length > 100_000_000:
        raise MapFormatError(f"{origin} is truncated or not a viscompass map; rebuild or copy it again")
    try:
        header = json.loads(data[8 : 8 + length].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        raise MapFormatError(f"{origin} has a corrupt header; it is not a viscompass map or it is damaged") from None
    if not isinstance(header, dict):
        raise MapFormatError(f"{origin} has a corrupt header")
    return header


def map_from_bytes(data: bytes, origin: str = "map", detector: str | None = None) -> FeatureMap:
    """Parse and verify a map; refuse it if its detector is not ``detector`` (when given)."""
    from safetensors import SafetensorError
    from safetensors.numpy import load

    header = _read_header(data, origin)
    meta_block = header.get("__metadata__")
    if not isinstance(meta_block, dict) or meta_block.get("format") != FORMAT_NAME:
        raise MapFormatError(f"{origin} is not a viscompass map (no '{FORMAT_NAME}' marker)")
    try:
        version = int(meta_block.get("format_version", ""))
    except (TypeError, ValueError):
        raise MapFormatError(f"{origin} has an unreadable format version") from None
    if version > FORMAT_VERSION:
        raise MapFormatError(
            f"{origin} is map format {version}, newer than this viscompass reads ({FORMAT_VERSION}); upgrade viscompass"
        )
    if version < 1:
        raise MapFormatError(f"{origin} has an invalid format version {version}")
    try:
        arrays = load(data)
    except (SafetensorError, ValueError, TypeError) as exc:
        raise MapFormatError(f"{origin} is corrupt or truncated ({exc}); rebuild or copy it again") from None
    meta_json = meta_block.get("viscompass", "")
    names = _ARRAYS + (tuple(_LANDMARK_ARRAYS) if version >= 2 else ())
    missing = [n for n in names if n not in arrays]
    if missing or not isinstance(meta_json, str):
        raise MapFormatError(f"{origin} lacks {', '.join(missing) or 'metadata'}; it is damaged")
    if _digest(meta_json, {n: arrays[n] for n in names}) != meta_block.get("sha256"):
        raise MapFormatError(f"{origin} fails its integrity check (edited or damaged); rebuild it")
    try:
        meta = json.loads(meta_json)
        fmap = _assemble(meta, arrays)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, RecursionError, ViscompassError) as exc:
        raise MapFormatError(f"{origin} has inconsistent content ({exc}); rebuild it") from None
    if detector is not None and fmap.detector_name != detector.lower():
        raise MapMismatchError(
            f"{origin} was built with {fmap.detector_name}, not {detector}; rebuild the map with "
            f"--detector {detector} or drop the detector option"
        )
    return fmap


def _assemble(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> FeatureMap:
    """Build the map from parsed content, checking types, shapes and values; raises
    ``ValueError``/``TypeError``/``ViscompassError`` on anything inconsistent."""

    if not isinstance(meta, dict):
        raise TypeError("metadata must be a mapping")
    for name, dtype in _DTYPES.items():
        if arrays[name].dtype != dtype:
            raise ValueError(f"{name} has dtype {arrays[name].dtype}, expected {np.dtype(dtype)}")
    detector = meta["detector"]
    if (
        not isinstance(detector, dict)
        or not isinstance(detector.get("name"), str)
        or not isinstance(detector.get("params", {}), dict)
    ):
        raise ValueError("detector description missing or malformed")
    detector_from_spec(detector)  # the stored parameters must make a working detector
    desc = arrays["descriptors"]
    expected_dtype = np.float32 if detector["name"] == "sift" else np.uint8
    n = desc.shape[0] if desc.ndim else -1
    if desc.ndim != 2 or desc.dtype != expected_dtype or desc.shape[1] != descriptor_width(detector["name"]):
        raise ValueError(f"descriptors of shape {desc.shape} and type {desc.dtype} do not fit the {detector['name']} detector")
    for name in ("world_bearings", "image_bearings", "elevations", "image_ids"):
        if arrays[name].shape != (n,):
            raise ValueError(f"{name} has shape {arrays[name].shape}, expected ({n},)")
    if arrays["points"].shape != (n, 2):
        raise ValueError(f"points has shape {arrays['points'].shape}, expected ({n}, 2)")
    for name in ("world_bearings", "image_bearings", "elevations", "points"):
        if not np.all(np.isfinite(arrays[name])):
            raise ValueError(f"{name} holds values that are not finite")
    if not np.all(np.isfinite(desc)):
        raise ValueError("descriptors hold values that are not finite")
    images = [
        MapImage(
            file=str(i["file"]),
            heading=math.radians(_finite(i["heading_deg"], "heading_deg")),
            x=None if i.get("x") is None else _finite(i["x"], "x"),
            y=None if i.get("y") is None else _finite(i["y"], "y"),
            camera=int(i.get("camera", 0)),
            n_features=int(i.get("n_features", 0)),
        )
        for i in _list_of_dicts(meta["images"], "images")
    ]
    cameras = [CameraModel.from_dict(c) for c in _list_of_dicts(meta["cameras"], "cameras")]
    if not cameras:
        raise ValueError("the map has no camera")
    landmarks = None
    if "landmark_ids" in arrays:
        for name, dtype in _LANDMARK_ARRAYS.items():
            if arrays[name].dtype != dtype:
                raise ValueError(f"{name} has dtype {arrays[name].dtype}, expected {np.dtype(dtype)}")
        if not (np.all(np.isfinite(arrays["landmarks"])) and np.all(np.isfinite(arrays["landmark_cov"]))):
            raise ValueError("landmarks hold values that are not finite")
        landmarks = LandmarkTable(arrays["landmark_ids"], arrays["landmarks"], arrays["landmark_cov"], arrays["landmark_rays"])
        positions = {(i.x, i.y) for i in images if i.x is not None and i.y is not None}
        if len(landmarks) and len(positions) < 2:
            raise ValueError("the map has landmarks but fewer than two recording positions")
    return FeatureMap(
        detector=detector,
        descriptors=desc,
        world_bearings=arrays["world_bearings"],
        image_bearings=arrays["image_bearings"],
        elevations=arrays["elevations"],
        points=arrays["points"],
        image_ids=arrays["image_ids"],
        images=images,
        cameras=cameras,
        created=str(meta.get("created", "")),
        package_version=str(meta.get("package_version", "")),
        provenance=_list_of_dicts(meta.get("provenance", []), "provenance"),
        build_options=dict(meta.get("build_options", {})),
        calibration=_calibrations(meta.get("calibration", {})),
        landmarks=landmarks,
    )


def _finite(value: Any, name: str) -> float:
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} is not a finite number")
    return number


def _list_of_dicts(value: Any, name: str) -> list[dict[str, Any]]:
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise TypeError(f"{name} must be a list of mappings")
    return list(value)


def _calibrations(data: Any) -> dict[str, dict[str, Any]]:
    """Validated calibration entries (each must build a ConfidenceCalibration)."""

    if not isinstance(data, dict):
        raise ValueError("calibration must be a mapping")
    for name, entry in data.items():
        ConfidenceCalibration.from_dict(entry)  # raises on malformed content
        if name not in ("default", "seed"):
            raise ValueError(f"calibration for unknown estimator {name!r}")
    return dict(data)


def load_map(path: str | Path, detector: str | None = None) -> FeatureMap:
    """Load and verify a map file. See :func:`map_from_bytes`."""
    path = Path(path)
    if path.is_dir():
        raise MapFormatError(f"{path} is a folder, not a map file; give the .vcmap file 'map build' wrote")
    if not path.is_file():
        raise MapFormatError(f"map file {path} does not exist; build one with 'viscompass map build'")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MapFormatError(f"cannot read map file {path}: {exc.strerror or exc}") from exc
    return map_from_bytes(data, origin=str(path), detector=detector)
