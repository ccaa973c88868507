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
from ..inputs import read_regular_file, stat_regular_file
from . import signing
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


def map_to_bytes(fmap: FeatureMap, key: bytes | None = None) -> bytes:
    """Serialise a map (see the module docstring for the layout), signed with ``key`` when given
    (:mod:`viscompass.absolute.signing`)."""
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
                **(
                    {}
                    if i.attitude is None
                    else {"pitch_deg": math.degrees(i.attitude[0]), "roll_deg": math.degrees(i.attitude[1])}
                ),
                **({} if i.z is None else {"z": i.z}),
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
    digest = _digest(meta_json, arrays)
    header = {"format": FORMAT_NAME, "format_version": str(FORMAT_VERSION), "viscompass": meta_json, "sha256": digest}
    if key is not None:
        header.update(signing.signature_fields(key, digest))
    return save(arrays, metadata=header)


def save_map(fmap: FeatureMap, path: str | Path, key: bytes | None = None) -> None:
    """Write a map file atomically (temporary file + rename), signed with ``key``, else with the
    key of ``VISCOMPASS_MAP_KEY`` when that is set (:mod:`viscompass.absolute.signing`)."""
    write_bytes_atomic(path, map_to_bytes(fmap, key if key is not None else signing.key_from_environment()))


#: Largest header (JSON) a map may declare: real maps have a few kB of metadata per image.
MAX_HEADER_BYTES = 16 * 1024 * 1024
#: The largest map file :func:`load_map` reads (it reads the whole file into memory): 2 GB, a
#: 1120-view SIFT map with 1000 features a view is about 0.6 GB.
MAX_MAP_BYTES = 2 << 30
#: safetensors dtypes a map's arrays may have, with their item sizes (see _ARRAYS, _DTYPES).
_TENSOR_DTYPES = {"U8": 1, "I32": 4, "F32": 4, "F64": 8}
_MAX_REASON = 200  # characters of a reason quoted in an error message


class _BadMap(ValueError):
    """Inconsistent map content; :func:`map_from_bytes` turns it into a MapFormatError."""


def _short(text: object) -> str:
    """``text`` on one line, cut to a length an error message can quote."""
    line = " ".join(str(text).split())
    return line if len(line) <= _MAX_REASON else line[: _MAX_REASON - 3] + "..."


def _read_header(data: bytes, origin: str) -> dict[str, Any]:
    if len(data) < 8:
        raise MapFormatError(f"{origin} is not a viscompass map (file too short); rebuild it with 'viscompass map build'")
    (length,) = struct.unpack("<Q", data[:8])
    if length > MAX_HEADER_BYTES:
        raise MapFormatError(
            f"{origin} declares a header of {length} bytes, more than a map has ({MAX_HEADER_BYTES}); "
            "it is not a viscompass map or it is damaged"
        )
    if length > len(data) - 8:
        raise MapFormatError(f"{origin} is truncated or not a viscompass map; rebuild or copy it again")
    try:
        header = json.loads(data[8 : 8 + length].decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):  # ValueError: bad JSON, a number of > 4300 digits
        raise MapFormatError(f"{origin} has a corrupt header; it is not a viscompass map or it is damaged") from None
    if not isinstance(header, dict):
        raise MapFormatError(f"{origin} has a corrupt header")
    return header


def _check_tensors(header: dict[str, Any], data_size: int, names: tuple[str, ...]) -> None:
    """The header's array entries: expected names, supported dtypes, shapes that fit their
    byte ranges inside the file (``data_size`` bytes after the header). Raises ``_BadMap``."""
    for name, entry in header.items():
        if name == "__metadata__":
            continue
        if name not in names:
            raise _BadMap(f"unexpected array {_short(name)!r}")
        if not isinstance(entry, dict):
            raise _BadMap(f"array {name} has a malformed description")
        dtype, shape, offsets = entry.get("dtype"), entry.get("shape"), entry.get("data_offsets")
        if not isinstance(dtype, str) or dtype not in _TENSOR_DTYPES:
            raise _BadMap(f"array {name} has unsupported dtype {_short(dtype)!r}; a map holds {', '.join(_TENSOR_DTYPES)}")
        if not (isinstance(shape, list) and len(shape) <= 2 and all(_is_int(v) and v >= 0 for v in shape)):
            raise _BadMap(f"array {name} has a malformed shape {_short(shape)}")
        if not (isinstance(offsets, list) and len(offsets) == 2 and all(_is_int(v) for v in offsets)):
            raise _BadMap(f"array {name} has malformed data offsets {_short(offsets)}")
        begin, end = offsets
        if not 0 <= begin <= end <= data_size:
            raise _BadMap(f"array {name} declares bytes {begin}..{end} of a {data_size}-byte data section")
        if math.prod(shape) * _TENSOR_DTYPES[dtype] != end - begin:
            raise _BadMap(f"array {name} of shape {shape} and dtype {dtype} does not fit its {end - begin} bytes")


def map_from_bytes(data: bytes, origin: str = "map", detector: str | None = None, key: bytes | None = None) -> FeatureMap:
    """Parse and verify a map; refuse it if its detector is not ``detector``, or if it lacks a
    valid signature under ``key`` (each when given).

    Every problem with the file (truncation, a corrupt or oversized header, unsupported
    dtypes, arrays that disagree, metadata of the wrong type, non-finite or absurd numbers)
    raises :class:`~viscompass.errors.MapFormatError` naming ``origin`` and the reason.
    """
    from safetensors import SafetensorError
    from safetensors.numpy import load

    header = _read_header(data, origin)
    meta_block = header.get("__metadata__")
    if not isinstance(meta_block, dict) or meta_block.get("format") != FORMAT_NAME:
        raise MapFormatError(f"{origin} is not a viscompass map (no '{FORMAT_NAME}' marker)")
    raw_version = meta_block.get("format_version", "")
    if not isinstance(raw_version, str) or not (raw_version.isascii() and raw_version.isdigit()) or len(raw_version) > 6:
        raise MapFormatError(f"{origin} has an unreadable format version")
    version = int(raw_version)
    if version > FORMAT_VERSION:
        raise MapFormatError(
            f"{origin} is map format {version}, newer than this viscompass reads ({FORMAT_VERSION}); upgrade viscompass"
        )
    if version < 1:
        raise MapFormatError(f"{origin} has an invalid format version {version}")
    names = _ARRAYS + (tuple(_LANDMARK_ARRAYS) if version >= 2 else ())
    (length,) = struct.unpack("<Q", data[:8])
    try:
        _check_tensors(header, len(data) - 8 - length, names)
    except _BadMap as exc:
        raise MapFormatError(f"{origin} is corrupt or truncated ({exc}); rebuild or copy it again") from None
    try:
        arrays = load(data)
    except (SafetensorError, ValueError, TypeError) as exc:
        raise MapFormatError(f"{origin} is corrupt or truncated ({_short(exc)}); rebuild or copy it again") from None
    meta_json = meta_block.get("viscompass", "")
    missing = [n for n in names if n not in arrays]
    if missing or not isinstance(meta_json, str):
        raise MapFormatError(f"{origin} lacks {', '.join(missing) or 'metadata'}; it is damaged")
    digest = _digest(meta_json, {n: arrays[n] for n in names})
    if digest != meta_block.get("sha256"):
        raise MapFormatError(f"{origin} fails its integrity check (edited or damaged); rebuild it")
    if key is not None:
        signing.verify(meta_block, digest, key, origin)
    try:
        meta = json.loads(meta_json)
    except (ValueError, RecursionError):  # ValueError: bad JSON, a number of > 4300 digits
        raise MapFormatError(f"{origin} has corrupt metadata (not JSON); rebuild it") from None
    try:
        fmap = _assemble(meta, arrays)
    except (_BadMap, ViscompassError) as exc:
        raise MapFormatError(f"{origin} has inconsistent content ({_short(exc)}); rebuild it") from None
    if detector is not None and fmap.detector_name != detector.lower():
        raise MapMismatchError(
            f"{origin} was built with {fmap.detector_name}, not {detector}; rebuild the map with "
            f"--detector {detector} or drop the detector option"
        )
    return fmap


# Limits of plausible map content: beyond them a number is damage or forgery, not a map.
_MAX_ABS_HEADING_DEG = 3600.0
_MAX_ABS_POSITION_M = 1e7
_MAX_ABS_MOUNT_DEG = 360.0
_MAX_IMAGE_SIDE = 100_000
_MAX_COUNT = 100_000_000
_MAX_CAMERAS = 10_000


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _number(value: Any, name: str, limit: float) -> float:
    """A finite JSON number with ``|value| <= limit``."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise _BadMap(f"{name} must be a number, not {_short(type(value).__name__)}")
    number = float(value) if abs(value) <= 1e308 else math.inf  # float(10**400) would overflow
    if not math.isfinite(number):
        raise _BadMap(f"{name} is not a finite number")
    if abs(number) > limit:
        raise _BadMap(f"{name}={number:g} is out of range (at most {limit:g} in size)")
    return number


def _integer(value: Any, name: str, low: int, high: int) -> int:
    """A whole JSON number (``3`` or ``3.0``) in ``[low, high]``."""
    number = _number(value, name, math.inf)
    if not (low <= number <= high and number == int(number)):
        raise _BadMap(f"{name}={_short(value)} must be a whole number from {low} to {high}")
    return int(number)


def _mapping(value: Any, name: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _BadMap(f"{name} must be a mapping")
    return value


def _list_of_dicts(value: Any, name: str) -> list[dict[str, Any]]:
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise _BadMap(f"{name} must be a list of mappings")
    return list(value)


def _numbers(value: Any, name: str, limit: float, max_len: int) -> list[float]:
    if not isinstance(value, list) or len(value) > max_len:
        raise _BadMap(f"{name} must be a list of at most {max_len} numbers")
    return [_number(v, name, limit) for v in value]


def _text(value: Any, name: str) -> str:
    if not isinstance(value, str):
        raise _BadMap(f"{name} must be text")
    return value


def _check_detector(detector: Any) -> dict[str, Any]:
    detector = _mapping(detector, "detector")
    name = _text(detector.get("name"), "detector name")
    params = _mapping(detector.get("params", {}), "detector params")
    for key, value in params.items():
        limit = float(_MAX_COUNT) if key == "max_features" else 1e6
        _number(value, f"detector parameter {_short(key)}", limit)
    if "max_features" in params:
        _integer(params["max_features"], "detector parameter max_features", 1, _MAX_COUNT)
    detector_from_spec({"name": name, "params": params})  # the stored parameters make a detector
    return detector


def _check_camera(data: dict[str, Any]) -> CameraModel:
    """A camera description (see ``CameraModel.to_dict``) with plausible numbers."""
    _integer(data.get("width"), "camera width", 2, _MAX_IMAGE_SIDE)
    _integer(data.get("height"), "camera height", 2, _MAX_IMAGE_SIDE)
    if len(_numbers(data.get("camera_matrix"), "camera_matrix", 1e9, 9)) != 9:
        raise _BadMap("camera_matrix must have 9 values")
    _numbers(data.get("distortion_coefficients", []), "distortion_coefficients", 1e6, 14)
    if len(_numbers(data.get("mount_rpy_deg", [0, 0, 0]), "mount_rpy_deg", _MAX_ABS_MOUNT_DEG, 3)) != 3:
        raise _BadMap("mount_rpy_deg must have 3 angles")
    for key in ("distortion_model", "name", "source"):
        if key in data:
            _text(data[key], f"camera {key}")
    return CameraModel.from_dict(data)


def _check_image(data: dict[str, Any], n_cameras: int) -> MapImage:
    x, y, z = data.get("x"), data.get("y"), data.get("z")
    attitude = None
    if "pitch_deg" in data or "roll_deg" in data:
        pitch = _number(data.get("pitch_deg"), "pitch_deg", 90.0)
        roll = _number(data.get("roll_deg"), "roll_deg", 180.0)
        attitude = (math.radians(pitch), math.radians(roll))
    return MapImage(
        file=_text(data.get("file"), "image file"),
        heading=math.radians(_number(data.get("heading_deg"), "heading_deg", _MAX_ABS_HEADING_DEG)),
        x=None if x is None else _number(x, "x", _MAX_ABS_POSITION_M),
        y=None if y is None else _number(y, "y", _MAX_ABS_POSITION_M),
        camera=_integer(data.get("camera", 0), "image camera", 0, n_cameras - 1),
        n_features=_integer(data.get("n_features", 0), "n_features", 0, _MAX_COUNT),
        attitude=attitude,
        z=None if z is None else _number(z, "z", _MAX_ABS_POSITION_M),
    )


def _check_arrays(arrays: dict[str, np.ndarray], detector_name: str) -> None:
    """Dtypes, shapes that agree, finite values."""
    for name, dtype in _DTYPES.items():
        if arrays[name].dtype != dtype:
            raise _BadMap(f"{name} has dtype {arrays[name].dtype}, expected {np.dtype(dtype)}")
    desc = arrays["descriptors"]
    expected_dtype = np.float32 if detector_name == "sift" else np.uint8
    n = desc.shape[0] if desc.ndim else -1
    if desc.ndim != 2 or desc.dtype != expected_dtype or desc.shape[1] != descriptor_width(detector_name):
        raise _BadMap(f"descriptors of shape {desc.shape} and type {desc.dtype} do not fit the {detector_name} detector")
    for name in ("world_bearings", "image_bearings", "elevations", "image_ids"):
        if arrays[name].shape != (n,):
            raise _BadMap(f"{name} has shape {arrays[name].shape}, expected ({n},)")
    if arrays["points"].shape != (n, 2):
        raise _BadMap(f"points has shape {arrays['points'].shape}, expected ({n}, 2)")
    for name in ("world_bearings", "image_bearings", "elevations", "points", "descriptors"):
        if not np.all(np.isfinite(arrays[name])):
            raise _BadMap(f"{name} holds values that are not finite")
    if "landmark_ids" in arrays:
        for name, dtype in _LANDMARK_ARRAYS.items():
            if arrays[name].dtype != dtype:
                raise _BadMap(f"{name} has dtype {arrays[name].dtype}, expected {np.dtype(dtype)}")
        if not (np.all(np.isfinite(arrays["landmarks"])) and np.all(np.isfinite(arrays["landmark_cov"]))):
            raise _BadMap("landmarks hold values that are not finite")


def _assemble(meta: Any, arrays: dict[str, np.ndarray]) -> FeatureMap:
    """Build the map from parsed content, checking types, shapes and values once; raises
    ``_BadMap`` or a ``ViscompassError`` naming what is wrong."""
    meta = _mapping(meta, "metadata")
    detector = _check_detector(meta.get("detector"))
    _check_arrays(arrays, detector["name"])
    cameras = [_check_camera(c) for c in _list_of_dicts(meta.get("cameras"), "cameras")[:_MAX_CAMERAS]]
    if not cameras:
        raise _BadMap("the map has no camera")
    images = [_check_image(i, len(cameras)) for i in _list_of_dicts(meta.get("images"), "images")]
    landmarks = None
    if "landmark_ids" in arrays:
        landmarks = LandmarkTable(arrays["landmark_ids"], arrays["landmarks"], arrays["landmark_cov"], arrays["landmark_rays"])
        positions = {(i.x, i.y) for i in images if i.x is not None and i.y is not None}
        if len(landmarks) and len(positions) < 2:
            raise _BadMap("the map has landmarks but fewer than two recording positions")
    try:
        return FeatureMap(
            detector=detector,
            descriptors=arrays["descriptors"],
            world_bearings=arrays["world_bearings"],
            image_bearings=arrays["image_bearings"],
            elevations=arrays["elevations"],
            points=arrays["points"],
            image_ids=arrays["image_ids"],
            images=images,
            cameras=cameras,
            created=_text(meta.get("created", ""), "created"),
            package_version=_text(meta.get("package_version", ""), "package_version"),
            provenance=_list_of_dicts(meta.get("provenance", []), "provenance"),
            build_options=dict(_mapping(meta.get("build_options", {}), "build_options")),
            calibration=_calibrations(meta.get("calibration", {})),
            landmarks=landmarks,
        )
    except ValueError as exc:  # FeatureMap's own consistency checks (indices, row counts)
        raise _BadMap(str(exc)) from None


def _calibrations(data: Any) -> dict[str, dict[str, Any]]:
    """Validated calibration entries (each must build a ConfidenceCalibration)."""
    for name, entry in _mapping(data, "calibration").items():
        if name not in ("default", "seed"):
            raise _BadMap(f"calibration for unknown estimator {_short(name)!r}")
        entry = _mapping(entry, f"calibration {name}")
        for key in ("raw", "calibrated"):
            _numbers(entry.get(key), f"calibration {key}", 1e6, 100_000)
        _number(entry.get("window_deg"), "calibration window_deg", 360.0)
        _integer(entry.get("n_samples"), "calibration n_samples", 0, 10**12)
        _text(entry.get("method", "isotonic"), "calibration method")
        try:
            ConfidenceCalibration.from_dict(entry)
        except ValueError as exc:
            raise _BadMap(f"calibration {name}: {exc}") from None
    return dict(data)


def load_map(path: str | Path, detector: str | None = None, key: bytes | None = None) -> FeatureMap:
    """Load and verify a map file (:func:`map_from_bytes`); with ``key``, or else with the key of
    ``VISCOMPASS_MAP_KEY`` when that is set, only a map signed under it loads."""
    path = Path(path)
    if path.is_dir():
        raise MapFormatError(f"{path} is a folder, not a map file; give the .vcmap file 'map build' wrote")
    if not path.exists():
        raise MapFormatError(f"map file {path} does not exist; build one with 'viscompass map build'")
    size = stat_regular_file(path, "map file", MapFormatError).st_size
    if size > MAX_MAP_BYTES:
        raise MapFormatError(
            f"map file {path} is {size / 1e6:.0f} MB, more than the {MAX_MAP_BYTES / 1e6:.0f} MB a map may have; "
            "check the file, or raise viscompass.absolute.mapfile.MAX_MAP_BYTES for a map this large"
        )
    key = key if key is not None else signing.key_from_environment()
    data = read_regular_file(path, "map file", MapFormatError, max_bytes=MAX_MAP_BYTES)
    return map_from_bytes(data, origin=str(path), detector=detector, key=key)


def sign_map(path: str | Path, key: bytes, output: str | Path | None = None) -> FeatureMap:
    """Sign the map file ``path`` with ``key``, in place or into ``output`` (atomically); the map.

    The map is verified by its digest first, not by a signature it may carry: signing is how a
    team vouches for a map, whoever signed it before."""
    data = read_regular_file(path, "map file", MapFormatError, max_bytes=MAX_MAP_BYTES)
    fmap = map_from_bytes(data, origin=str(path))
    save_map(fmap, output or path, key=key)
    return fmap
