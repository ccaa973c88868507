"""Speed and accuracy benchmark of the absolute compass against the seed's loop, in one run.

Setup (issue "Absolute visual compass", item 9): a 16-image map of 640x480 views rendered from a
real 360-degree photograph, query views at random headings with tilt, light changes and blur.
For each detector the compass's per-frame detect / match / estimate times are measured, and in
the same run the seed's loop written plainly: the map descriptors kNN-matched against the
frame with OpenCV's brute-force matcher, then a Python loop over the matches (ratio test, unit
vectors summed). Results are medians; speed-ups are ratios measured in the same run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..absolute.compaction import compact_map
from ..absolute.compass import AbsoluteCompass, CompassSettings
from ..absolute.feature_map import FeatureMap, MapView, build_feature_map
from ..camera import CameraModel
from ..data import DEFAULT_PANORAMA, data_path
from ..errors import ViscompassError
from ..features import DETECTOR_NAMES, create_detector
from ..geometry import angle_diff
from ..images import read_image
from ..progress import Progress
from ..synthetic.panorama.views import random_jitter, render_view


@dataclass(frozen=True)
class DetectorBench:
    detector: str
    seed_map_features: int
    map_features: int
    matcher: str
    detect_ms: float
    match_ms: float
    estimate_ms: float
    compass_fps: float
    seed_loop_ms: float
    seed_loop_fps: float
    speedup: float
    match_estimate_over_detect: float
    median_error_default_deg: float
    median_error_seed_deg: float
    error_ratio_seed_over_default: float


def seed_loop(
    frame: NDArray[np.uint8],
    detector,
    map_descriptors: NDArray,
    map_bearings: Sequence[float],
    norm: int,
    ratio: float,
    scale: float,
) -> tuple[float | None, float]:
    """The seed's prediction loop written plainly (the baseline)."""
    feats = detector.detect(frame)
    matcher = cv2.BFMatcher(norm)
    if len(feats) < 2:
        return None, 0.0
    knn = matcher.knnMatch(map_descriptors, feats.descriptors, k=2)
    x = y = 0.0
    n = 0
    for pair in knn:
        if len(pair) == 2 and pair[0].distance < ratio * pair[1].distance:
            angle = map_bearings[pair[0].queryIdx]
            x += math.cos(angle)
            y += math.sin(angle)
            n += 1
    if n == 0:
        return None, 0.0
    r = math.hypot(x, y) / n
    return math.atan2(y, x) % (2 * math.pi), r * (1 - math.exp(-n / scale))


def render_set(
    panorama: NDArray[np.uint8], camera: CameraModel, n_frames: int, seed: int
) -> tuple[list[MapView], list[tuple[NDArray[np.uint8], float]]]:
    """16 map views at 22.5-degree steps and ``n_frames`` disturbed views at random headings."""
    views = [
        MapView(f"map_{i:02d}", math.radians(22.5 * i), partial(render_view, panorama, camera, math.radians(22.5 * i)))
        for i in range(16)
    ]
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(n_frames):
        heading = float(rng.uniform(0.0, 2.0 * math.pi))
        frames.append((render_view(panorama, camera, heading, random_jitter(rng), rng), heading))
    return views, frames


def bench_detector(
    name: str,
    views: list[MapView],
    frames: list[tuple[NDArray[np.uint8], float]],
    camera: CameraModel,
    *,
    features: int = 1000,
    matcher: str = "auto",
    repeats: int = 3,
    on_step: Callable[[], object] | None = None,
) -> DetectorBench:
    """Time and score one detector on a rendered set (compass vs seed loop, same frames)."""
    detector = create_detector(name, features)
    full_map: FeatureMap = build_feature_map(views, detector, camera)  # the seed's map: every copy kept
    fmap = compact_map(full_map)
    compass = AbsoluteCompass(fmap, CompassSettings(matcher=matcher))
    seed_compass = AbsoluteCompass(fmap, CompassSettings(estimator="seed", matcher=matcher))
    norm = cv2.NORM_HAMMING if detector.norm == "hamming" else cv2.NORM_L2
    bearings = [float(b) for b in full_map.world_bearings]
    scale = full_map.mean_features_per_image
    stage: list[tuple[float, float, float]] = []
    seed_times: list[float] = []
    err_default: list[float] = []
    err_seed: list[float] = []
    for frame, heading in frames:
        for _ in range(repeats):  # interleave ours and the baseline so load changes hit both
            p = compass.predict(frame)
            stage.append((p.detect_s, p.match_s, p.estimate_s))
            t0 = time.perf_counter()
            seed_loop(frame, detector, full_map.descriptors, bearings, norm, 0.8, scale)
            seed_times.append(time.perf_counter() - t0)
        err_default.append(_error_deg(p.heading, heading))
        err_seed.append(_error_deg(seed_compass.predict(frame).heading, heading))
        if on_step is not None:
            on_step()
    detect, match, estimate = (float(np.median(col)) * 1e3 for col in zip(*stage))
    total = float(np.median([sum(s) for s in stage])) * 1e3
    seed_ms = float(np.median(seed_times)) * 1e3
    med_default, med_seed = float(np.median(err_default)), float(np.median(err_seed))
    return DetectorBench(
        detector=name,
        seed_map_features=len(full_map),
        map_features=len(fmap),
        matcher=compass.index.method,
        detect_ms=detect,
        match_ms=match,
        estimate_ms=estimate,
        compass_fps=1e3 / total,
        seed_loop_ms=seed_ms,
        seed_loop_fps=1e3 / seed_ms,
        speedup=seed_ms / total,
        match_estimate_over_detect=(match + estimate) / detect,
        median_error_default_deg=med_default,
        median_error_seed_deg=med_seed,
        error_ratio_seed_over_default=med_seed / max(med_default, 1e-9),
    )


def _error_deg(estimate: float | None, truth: float) -> float:
    return 180.0 if estimate is None else abs(math.degrees(float(angle_diff(estimate, truth))))


def format_table(results: Sequence[DetectorBench]) -> str:
    head = (
        f"{'detector':8} {'map seed/ours':>13} {'matcher':7} {'detect':>7} {'match':>6} {'estim':>6} {'fps':>6} "
        f"{'seed fps':>8} {'speedup':>7} {'(m+e)/d':>7} {'err def':>7} {'err seed':>8} {'seed/def':>8}"
    )
    lines = [head, "-" * len(head)]
    for r in results:
        lines.append(
            f"{r.detector:8} {f'{r.seed_map_features}/{r.map_features}':>13} {r.matcher:7} "
            f"{r.detect_ms:6.1f}ms {r.match_ms:5.1f}ms {r.estimate_ms:5.2f}ms "
            f"{r.compass_fps:6.1f} {r.seed_loop_fps:8.1f} {r.speedup:6.2f}x {r.match_estimate_over_detect:7.2f} "
            f"{r.median_error_default_deg:6.3f}° {r.median_error_seed_deg:7.3f}° {r.error_ratio_seed_over_default:7.1f}x"
        )
    return "\n".join(lines)


def results_dict(results: Sequence[DetectorBench], setup: dict) -> dict:
    return {"setup": setup, "results": [asdict(r) for r in results]}


#: The size of the benchmark's views (the seed's camera).
BENCH_SIZE = (640, 480)
#: Map views rendered per benchmark (see :func:`render_set`).
BENCH_MAP_IMAGES = 16


def run_bench(
    panorama_path: Path | None = None,
    *,
    detectors: Sequence[str] = DETECTOR_NAMES,
    features: int = 1000,
    frames: int = 30,
    repeats: int = 3,
    hfov_deg: float = 70.0,
    matcher: str = "auto",
    seed: int = 7,
    progress: Progress | None = None,
    info: Callable[[str], object] | None = None,
) -> tuple[list[DetectorBench], dict[str, Any]]:
    """Bench every detector on views of ``panorama_path`` (default: the shipped courtyard);
    returns the results and the setup (for :func:`results_dict`)."""

    if frames < 1 or repeats < 1 or features < 1:
        raise ViscompassError("--frames, --repeats and --features must be at least 1")
    panorama_path = panorama_path or data_path(DEFAULT_PANORAMA)
    panorama = read_image(panorama_path)
    camera = CameraModel.from_fov(BENCH_SIZE[0], BENCH_SIZE[1], hfov_deg)
    if info is not None:
        info(f"rendering {BENCH_MAP_IMAGES} map views and {frames} query views from {panorama_path}")
    views, queries = render_set(panorama, camera, frames, seed)
    results = []
    for name in detectors:
        bar = iter(range(frames)) if progress is None else progress(range(frames), f"bench {name}", frames)
        results.append(
            bench_detector(
                name,
                views,
                queries,
                camera,
                features=features,
                matcher=matcher,
                repeats=repeats,
                on_step=partial(next, bar, None),
            )
        )
    setup = {
        "panorama": str(panorama_path),
        "frames": frames,
        "features": features,
        "hfov_deg": hfov_deg,
        "size": list(BENCH_SIZE),
        "map_images": BENCH_MAP_IMAGES,
    }
    return results, setup
