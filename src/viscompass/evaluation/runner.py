"""The evaluation protocol of the seed paper (section 4): a map from a map set, every image of
a test set predicted, per detector and estimator, with per-stage timings.

Detection is shared: each test image is read and its features detected once per detector, then
every estimator matches and estimates on the same features, so estimators are compared on
identical input and timed fairly.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..absolute.calibration import ConfidenceCalibration
from ..absolute.compass import AbsoluteCompass, CompassSettings
from ..absolute.estimators import field_side_probability
from ..absolute.feature_map import FeatureMap, build_feature_map
from ..absolute.landmarks import finished_map
from ..absolute.mapfile import save_map
from ..camera import CameraModel
from ..errors import ViscompassError
from ..features import create_detector
from ..images import read_image
from ..io.dataset import Dataset, map_views
from ..io.predictions import PredictionRow
from ..progress import Progress, no_progress
from .metrics import Scores, heading_errors_deg, score


@dataclass
class Record:
    """One test image's result for one detector/estimator."""

    file: str
    truth_deg: float
    x: float | None
    y: float | None
    heading_deg: float | None
    raw_confidence: float
    confidence: float
    matches: int
    heading_std_deg: float | None
    p_side_if_right: float  # field-side probability at confidence 1 (the heading is right)
    p_side_if_wrong: float  # ... and at confidence 0 (share of the votes)
    detect_s: float
    match_s: float
    estimate_s: float
    failed: bool = False
    position: tuple[float, float] | None = None  # solved position (multi-position maps)
    position_sigma: float | None = None
    method: str = "none"

    @property
    def p_opponent_half(self) -> float:
        """The field-side mixture at this record's confidence (linear in it)."""
        c = self.confidence
        return c * self.p_side_if_right + (1.0 - c) * self.p_side_if_wrong


@dataclass
class Run:
    """All records of one detector/estimator pair."""

    detector: str
    estimator: str
    records: list[Record]
    calibration: ConfidenceCalibration | None = None
    raw_scores: Scores | None = None
    scores: Scores | None = None
    timing_ms: dict[str, float] = field(default_factory=dict)
    #: views of scenes not in the map (every heading wrong): the calibration's negatives
    other_scenes: list[Record] = field(default_factory=list)

    @property
    def name(self) -> str:
        return f"{self.detector}_{self.estimator}"

    def prediction_rows(self) -> list[PredictionRow]:
        return [
            PredictionRow.failed(r.file)
            if r.failed
            else PredictionRow(
                r.file, r.heading_deg, r.confidence, r.matches, r.heading_std_deg, r.p_opponent_half, self.estimator
            )
            for r in self.records
        ]


def build_map(
    dataset: Dataset, detector: str, camera: CameraModel, features: int, on_skip: Callable[[str, str], object]
) -> FeatureMap:
    detect = create_detector(detector, features)
    return finished_map(build_feature_map(map_views(dataset), detect, camera, source=str(dataset.root), on_skip=on_skip))


def estimator_compasses(
    fmap: FeatureMap, estimators: Sequence[str], camera: CameraModel, settings: CompassSettings | None = None
) -> dict[str, AbsoluteCompass]:
    """One compass per estimator over ``fmap`` with ``settings`` (their ``estimator`` replaced),
    giving raw confidences: what :func:`run_detector` predicts with."""
    base = settings or CompassSettings()
    return {e: AbsoluteCompass(fmap, replace(base, estimator=e, calibrated=False), camera=camera) for e in estimators}


def run_detector(
    fmap: FeatureMap,
    test: Dataset,
    estimators: Sequence[str],
    camera: CameraModel,
    progress: Progress = no_progress,
    on_skip: Callable[[str, str], object] = lambda file, reason: None,
    settings: CompassSettings | None = None,
    *,
    compasses: Mapping[str, AbsoluteCompass] | None = None,
) -> list[Run]:
    """Predict every test image with each estimator on shared detections.

    ``settings`` (ratio, horizon, matcher, ...) apply to every estimator; their ``estimator`` and
    ``calibrated`` fields are replaced (raw confidences: the evaluation calibrates them itself).
    ``compasses``: those of :func:`estimator_compasses` for these arguments, built before.
    """
    if compasses is None:
        compasses = estimator_compasses(fmap, estimators, camera, settings)
    records: dict[str, list[Record]] = {e: [] for e in estimators}
    first = compasses[estimators[0]]
    for entry in progress(test.entries, f"eval {fmap.detector_name}", len(test.entries)):
        truth = float(entry.heading_deg) if entry.heading_deg is not None else math.nan
        try:
            image = read_image(entry.path)
            t0 = time.perf_counter()
            detections = first.detect(image, attitude=entry.attitude)  # the row's pitch_deg, roll_deg
            detect_s = time.perf_counter() - t0
        except ViscompassError as exc:
            on_skip(entry.file, str(exc))
            for e in estimators:
                records[e].append(Record(entry.file, truth, entry.x, entry.y, None, 0.0, 0.0, 0, None, 0.5, 0.5, 0, 0, 0, True))
            continue
        for e, compass in compasses.items():
            p = compass.predict_features(detections, detect_s)
            est = p.estimate
            heading = est.heading
            if heading is None:
                p_right = p_wrong = 0.5
            else:
                p_right = field_side_probability(heading, est.heading_std, 1.0, p.votes)
                p_wrong = field_side_probability(heading, est.heading_std, 0.0, p.votes)
            records[e].append(
                Record(
                    file=entry.file,
                    truth_deg=truth,
                    x=entry.x,
                    y=entry.y,
                    heading_deg=p.heading_deg,
                    raw_confidence=est.confidence,
                    confidence=est.confidence,
                    matches=est.matches,
                    heading_std_deg=math.degrees(est.heading_std) if heading is not None else None,
                    p_side_if_right=p_right,
                    p_side_if_wrong=p_wrong,
                    detect_s=detect_s,
                    match_s=p.match_s,
                    estimate_s=p.estimate_s,
                    position=p.position,
                    position_sigma=p.position_sigma,
                    method=p.method,
                )
            )
    return [Run(fmap.detector_name, e, records[e]) for e in estimators]


def correct_mask(records: Sequence[Record], window_deg: float) -> np.ndarray:
    pred = np.array([math.nan if r.heading_deg is None else r.heading_deg for r in records])
    truth = np.array([r.truth_deg for r in records])
    return heading_errors_deg(pred, truth) <= window_deg


def score_run(run: Run, threshold: float, window_deg: float) -> Scores:
    records = run.records
    return score(
        [r.heading_deg for r in records],
        [r.confidence for r in records],
        [r.truth_deg for r in records],
        [r.p_opponent_half for r in records],
        threshold,
        window_deg,
    )


def position_scores(run: Run) -> dict[str, float]:
    """Share of images with a solved pose and its position error (m) where the truth has x, y."""
    solved = [r for r in run.records if r.position is not None]
    errors = [math.dist(r.position, (r.x, r.y)) for r in solved if r.position is not None and r.x is not None and r.y is not None]
    n = max(1, len(run.records))
    return {
        "pose_share": len(solved) / n,
        "median_position_error_m": float(np.median(errors)) if errors else math.nan,
        "p90_position_error_m": float(np.percentile(errors, 90)) if errors else math.nan,
    }


def timing_ms(run: Run) -> dict[str, float]:
    """Mean per-frame stage times (ms) and frames per second over answered-or-not images."""
    ok = [r for r in run.records if not r.failed]
    if not ok:
        return {"detect_ms": math.nan, "match_ms": math.nan, "estimate_ms": math.nan, "fps": math.nan}
    detect = float(np.mean([r.detect_s for r in ok])) * 1e3
    match = float(np.mean([r.match_s for r in ok])) * 1e3
    estimate = float(np.mean([r.estimate_s for r in ok])) * 1e3
    return {"detect_ms": detect, "match_ms": match, "estimate_ms": estimate, "fps": 1e3 / (detect + match + estimate)}


def save_calibrated_map(fmap: FeatureMap, runs: Sequence[Run], path: Path) -> FeatureMap:
    """Store the runs' calibrations (one per estimator) in the map file."""
    calib = dict(fmap.calibration)
    for run in runs:
        if run.calibration is not None:
            calib[run.estimator] = run.calibration.to_dict()
    fmap = replace(fmap, calibration=calib)
    save_map(fmap, path)
    return fmap
