"""Local feature detectors behind one interface, chosen by name (``orb``, ``akaze``, ``sift``).

The seed paper (section 2.2) compares SIFT, ORB and AKAZE; like the OpenCV sample
``find_obj.py``, each detector is paired here with the norm its descriptors are compared in.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .errors import ViscompassError
from .images import to_gray
from .orb_levels import LevelwiseOrb
from .parallel import thread_count

NORM_HAMMING = "hamming"
NORM_L2 = "l2"
#: ORB runs its pyramid levels on several threads (:mod:`viscompass.orb_levels`) from this image size up.
LEVELWISE_MIN_PIXELS = 160 * 120


@dataclass(frozen=True)
class Features:
    """Keypoints and descriptors of one image.

    Attributes
    ----------
    points : (N, 2) float32 pixel coordinates (x, y).
    descriptors : (N, D) uint8 (binary) or float32 descriptors.
    responses : (N,) float32 detector responses.
    sizes : (N,) float32 keypoint diameters in pixels.
    """

    points: NDArray[np.float32]
    descriptors: NDArray[Any]
    responses: NDArray[np.float32]
    sizes: NDArray[np.float32]

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def subset(self, keep: NDArray[np.bool_]) -> Features:
        """The features where ``keep`` is true."""
        return Features(self.points[keep], self.descriptors[keep], self.responses[keep], self.sizes[keep])


@dataclass(frozen=True)
class DetectorSpec:
    """Name and parameters of a detector: enough to recreate it and to check compatibility."""

    name: str
    params: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "params": dict(self.params)}


class FeatureDetector:
    """An OpenCV detector+descriptor with a feature budget.

    Use :func:`create_detector` to make one. ``detect`` accepts colour or grey images of any
    supported dtype and an optional 8-bit mask (non-zero = keep).
    """

    def __init__(self, spec: DetectorSpec, impl: Any, norm: str, descriptor_dtype: type, max_features: int):
        self.spec = spec
        self._impl = impl
        self.norm = norm
        self.descriptor_dtype = descriptor_dtype
        self.max_features = max_features
        self._levelwise = (
            LevelwiseOrb(
                max_features,
                float(spec.params["scale_factor"]),
                int(spec.params["n_levels"]),
                int(spec.params["edge_threshold"]),
                int(spec.params["fast_threshold"]),
            )
            if spec.name == "orb"
            else None
        )

    @property
    def name(self) -> str:
        return self.spec.name

    def detect(self, image: NDArray, mask: NDArray[np.uint8] | None = None) -> Features:
        """Detect keypoints and compute descriptors, strongest ``max_features`` first."""
        gray = to_gray(image)
        if mask is not None and mask.shape != gray.shape:
            raise ViscompassError(
                f"mask is {mask.shape[1]}x{mask.shape[0]} but the image is "
                f"{gray.shape[1]}x{gray.shape[0]}; give a mask of the image size"
            )
        try:
            found = self._detect(gray, mask)
        except cv2.error as exc:  # parameters OpenCV accepts alone but not together (or for this size)
            params = ", ".join(f"{k}={v}" for k, v in self.spec.params.items() if k != "max_features")
            hint = "use fewer n_levels or a smaller scale_factor" if self.spec.name == "orb" else "change the parameters"
            raise ViscompassError(
                f"OpenCV cannot run the {self.spec.name} detector with {params} on a {gray.shape[1]}x{gray.shape[0]} "
                f"image ({_cv2_reason(exc)}); {hint}"
            ) from None
        if found is None or len(found.points) == 0:
            return empty_features(self.descriptor_dtype, descriptor_width(self.spec.name))
        if len(found) > self.max_features:
            order = np.argsort(-found.responses, kind="stable")[: self.max_features]
            return Features(found.points[order], found.descriptors[order], found.responses[order], found.sizes[order])
        return found

    def _detect(self, gray: NDArray[np.uint8], mask: NDArray[np.uint8] | None) -> Features | None:
        """All the backend's features, or None when it found none."""
        threads = thread_count()
        if self._levelwise is not None and threads > 1 and gray.size >= LEVELWISE_MIN_PIXELS:
            return Features(*self._levelwise.detect(gray, mask, threads))
        keypoints, descriptors = self._impl.detectAndCompute(gray, mask)
        if descriptors is None or len(keypoints) == 0:
            return None
        points = np.asarray(cv2.KeyPoint.convert(keypoints), dtype=np.float32).reshape(-1, 2)  # 50x a list of k.pt
        responses = np.array([k.response for k in keypoints], dtype=np.float32)
        sizes = np.array([k.size for k in keypoints], dtype=np.float32)
        return Features(points, np.ascontiguousarray(descriptors, dtype=self.descriptor_dtype), responses, sizes)


def _cv2_reason(exc: BaseException) -> str:
    """The last line of an OpenCV error, which names the failed check."""
    lines = str(exc).strip().splitlines()
    reason = (lines[-1] if lines else type(exc).__name__).rsplit("error: ", 1)[-1]
    return reason[:200]


def empty_features(dtype: type, width: int) -> Features:
    """A typed empty feature set."""
    return Features(np.zeros((0, 2), np.float32), np.zeros((0, width), dtype), np.zeros(0, np.float32), np.zeros(0, np.float32))


def descriptor_norm(descriptors: NDArray[Any]) -> str:
    """The norm descriptors of this dtype are compared in: Hamming for uint8, L2 for float."""
    return NORM_HAMMING if descriptors.dtype == np.uint8 else NORM_L2


def descriptor_width(name: str) -> int:
    """Descriptor length in elements (bytes for binary descriptors)."""
    return {"orb": 32, "akaze": 61, "sift": 128}[name]


def _akaze_factory() -> Callable[..., Any]:
    # AKAZE lives in the main module on OpenCV 4 and in xfeatures2d (contrib) on OpenCV 5.
    if hasattr(cv2, "AKAZE_create"):
        return cv2.AKAZE_create
    xf = getattr(cv2, "xfeatures2d", None)
    if xf is not None and hasattr(xf, "AKAZE_create"):
        return xf.AKAZE_create
    raise ViscompassError(  # pragma: no cover - depends on the OpenCV build
        "this OpenCV build has no AKAZE; install opencv-contrib-python-headless"
    )


def _make_orb(max_features: int, params: dict[str, Any]) -> Any:
    return cv2.ORB.create(
        nfeatures=max_features,
        scaleFactor=float(params.get("scale_factor", 1.2)),
        nlevels=int(params.get("n_levels", 8)),
        edgeThreshold=int(params.get("edge_threshold", 31)),
        fastThreshold=int(params.get("fast_threshold", 20)),
    )


def _make_akaze(max_features: int, params: dict[str, Any]) -> Any:
    return _akaze_factory()(threshold=float(params.get("threshold", 0.001)))


def _make_sift(max_features: int, params: dict[str, Any]) -> Any:
    return cv2.SIFT.create(
        nfeatures=max_features,
        contrastThreshold=float(params.get("contrast_threshold", 0.04)),
        edgeThreshold=float(params.get("edge_threshold", 10.0)),
    )


_BACKENDS: dict[str, tuple[Callable[[int, dict[str, Any]], Any], str, type, dict[str, Any]]] = {
    "orb": (_make_orb, NORM_HAMMING, np.uint8, {"scale_factor": 1.2, "n_levels": 8, "edge_threshold": 31, "fast_threshold": 20}),
    "akaze": (_make_akaze, NORM_HAMMING, np.uint8, {"threshold": 0.001}),
    "sift": (_make_sift, NORM_L2, np.float32, {"contrast_threshold": 0.04, "edge_threshold": 10.0}),
}

DETECTOR_NAMES: tuple[str, ...] = tuple(_BACKENDS)
DEFAULT_MAX_FEATURES = 1000


def create_detector(name: str = "orb", max_features: int = DEFAULT_MAX_FEATURES, **params: Any) -> FeatureDetector:
    """Create a detector by name with a feature budget and backend parameters.

    Parameters not given take the backend's defaults; unknown ones are refused so a typo is
    not silently ignored. ``max_features`` keeps the strongest responses (AKAZE has no budget
    of its own, so it is applied after detection).
    """
    key = name.lower()
    if key not in _BACKENDS:
        raise ViscompassError(f"unknown detector {name!r}; choose one of {', '.join(DETECTOR_NAMES)}")
    if not isinstance(max_features, (int, np.integer)) or not 1 <= max_features <= 1_000_000:
        raise ViscompassError(f"feature count must be a positive integer, got {max_features!r}")
    make, norm, dtype, defaults = _BACKENDS[key]
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise ViscompassError(f"unknown {key} parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(defaults))}")
    merged = {**defaults, **params}
    _check_ranges(key, merged)
    for param, default in defaults.items():  # integer parameters: stored as used
        if isinstance(default, int):
            if float(merged[param]) != int(merged[param]):
                raise ViscompassError(f"{key} parameter {param}={merged[param]!r} must be a whole number")
            merged[param] = int(merged[param])
    spec = DetectorSpec(key, {"max_features": int(max_features), **merged})
    try:
        impl = make(int(max_features), merged)
    except (cv2.error, ValueError, TypeError, OverflowError) as exc:
        raise ViscompassError(f"OpenCV refuses the {key} parameters {merged}: {_cv2_reason(exc)}") from exc
    return FeatureDetector(spec, impl, norm, dtype, int(max_features))


_RANGES: dict[str, tuple[float, float]] = {
    "scale_factor": (1.0001, 4.0),
    "n_levels": (1, 32),
    "edge_threshold": (0, 255),
    "fast_threshold": (0, 255),
    "threshold": (0.0, 1.0),
    "contrast_threshold": (0.0, 1.0),
}


def _check_ranges(name: str, params: dict[str, Any]) -> None:
    for key, value in params.items():
        lo, hi = _RANGES[key]
        if not isinstance(value, (int, float, np.integer, np.floating)) or not lo <= float(value) <= hi:
            raise ViscompassError(f"{name} parameter {key}={value!r} is out of range; give {lo:g} to {hi:g}")


def detector_from_spec(spec: DetectorSpec | dict[str, Any]) -> FeatureDetector:
    """Recreate a detector from a stored :class:`DetectorSpec` (or its dict)."""
    if isinstance(spec, dict):
        spec = DetectorSpec(str(spec.get("name", "")), dict(spec.get("params", {})))
    params = dict(spec.params)
    count = params.pop("max_features", DEFAULT_MAX_FEATURES)
    if isinstance(count, float) and count.is_integer():
        count = int(count)  # a whole number stored as 1000.0
    return create_detector(spec.name, count, **params)  # refuses counts that are not whole numbers
