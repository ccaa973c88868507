"""The fusion filter end to end on a rendered walk through the hall (issue: fusion, targets).

The walk's compass frames are predicted against a map; the fixes and the simulated gyro are fused;
three answers are scored against the truth at every compass frame time:

* ``fused``: the heading filter (:mod:`viscompass.fusion`), told about the fall or not;
* ``compass``: the map compass alone, frame by frame;
* ``gyro``: the gyro integrated from the true initial heading (its bias and the fall's unseen
  turn accumulate).

"A confident wrong half" is an answer more than 90 degrees off while claiming otherwise: for the
filter a flip probability under 5%, for the compass alone a confidence of at least 0.5. The
recovery time is from the first good compass view after the robot stood up (an answer within
45 degrees) to the moment the filter's half is right and stays right.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from functools import partial
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..absolute.calibration import fit_calibration
from ..absolute.compass import AbsoluteCompass, CompassSettings, Prediction
from ..absolute.feature_map import MapView, build_feature_map
from ..absolute.landmarks import finished_map
from ..camera import CameraModel
from ..features import create_detector
from ..fusion.heading_filter import FilterSettings, HeadingBelief
from ..fusion.online import OnlineFusion
from ..fusion.streams import Fix, RateSample, run_fusion
from ..geometry import angle_diff
from ..synthetic.hall.game import random_game_conditions
from ..synthetic.hall.walk import Walk

if TYPE_CHECKING:  # imported where used: the learning compass and the hall renderer load on demand
    from ..absolute.feature_map import FeatureMap
    from ..absolute.learning import LearningCompass
    from ..synthetic.hall.scene import HallScene

F64 = NDArray[np.float64]


def wrapped_error_deg(estimate: NDArray, truth: NDArray) -> F64:
    return np.abs(np.degrees(angle_diff(estimate, truth)))


@dataclass(frozen=True)
class AnswerScore:
    """Errors (deg) over the walk's compass frame times, where the answer exists."""

    answered: int
    frames: int
    median_deg: float
    p90_deg: float
    max_deg: float
    confident_wrong_half: int
    recovery_s: float | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def _score(errors: F64, confident: NDArray[np.bool_], frames: int, recovery: float | None = None) -> AnswerScore:
    ok = np.isfinite(errors)
    e = errors[ok]
    return AnswerScore(
        int(ok.sum()),
        frames,
        float(np.median(e)) if e.size else math.nan,
        float(np.percentile(e, 90)) if e.size else math.nan,
        float(e.max()) if e.size else math.nan,
        int(np.sum((errors > 90.0) & confident & ok)),
        recovery,
    )


def compass_fixes(compass: AbsoluteCompass, frames: Iterable[tuple[float, NDArray[np.uint8]]]) -> list[tuple[float, Prediction]]:
    """``(t, Prediction)`` for every frame."""
    return [(t, compass.predict(image)) for t, image in frames]


def fixes_from_predictions(predictions: list[tuple[float, Prediction]]) -> list[Fix]:
    fixes = []
    for t, p in predictions:
        if p.heading is not None:
            fixes.append(Fix(t, p.heading, p.confidence, p.estimate.heading_std))
    return fixes


def gyro_samples(walk: Walk) -> list[RateSample]:
    # the sample at t[i] holds the rate over (t[i], t[i+1]]: the filter holds each sample until the next
    return [RateSample(float(t), float(r)) for t, r in zip(walk.t[:-1], walk.gyro[1:])]


def recovery_time(walk: Walk, fixes: list[Fix], times: F64, errors: F64) -> float | None:
    """Seconds from the first good view after standing up until the fused half is right for good."""
    if walk.stand_t is None:
        return None
    good = [
        f.t
        for f in fixes
        if f.t >= walk.stand_t and wrapped_error_deg(np.array([f.heading]), walk.heading_at(np.array([f.t])))[0] < 45.0
    ]
    if not good:
        return None
    first_good = good[0]
    after = times >= walk.stand_t
    wrong = np.flatnonzero(after & (errors > 90.0))
    right_from = walk.stand_t if wrong.size == 0 else times[wrong[-1]] + 1e-9
    later = times[(times >= right_from) & after]
    return max(0.0, float(later[0]) - first_good) if later.size else None


@dataclass(frozen=True)
class WalkResult:
    fused: AnswerScore
    fused_unsignalled: AnswerScore
    compass: AnswerScore
    gyro: AnswerScore
    times: F64
    truth: F64
    fused_heading: F64
    fused_flip: F64
    compass_heading: F64
    gyro_heading: F64


def evaluate_walk(
    walk: Walk, predictions: list[tuple[float, Prediction]], settings: FilterSettings = FilterSettings()
) -> WalkResult:
    times = np.array([t for t, _ in predictions])
    truth = walk.heading_at(times)
    fixes = fixes_from_predictions(predictions)
    gyro = gyro_samples(walk)
    scores = {}
    beliefs: list[HeadingBelief] = []
    for label, falls in (("signalled", [walk.fall_t] if walk.fall_t is not None else []), ("unsignalled", [])):
        result = run_fusion(fixes, (), gyro, falls, output_times=list(times), settings=settings)
        heading = np.array([b.heading for b in result])
        flip = np.array([b.flip_probability for b in result])
        errors = wrapped_error_deg(heading, truth)
        scores[label] = _score(errors, flip < 0.05, times.size, recovery_time(walk, fixes, times, errors))
        if label == "signalled":
            beliefs = result
    compass_heading = np.array([math.nan if p.heading is None else p.heading for _, p in predictions])
    compass_conf = np.array([p.confidence for _, p in predictions])
    compass_errors = wrapped_error_deg(compass_heading, truth)
    integrated = walk.heading[0] + np.concatenate([[0.0], np.cumsum(walk.gyro[1:] * np.diff(walk.t))])
    gyro_heading = np.interp(times, walk.t, integrated)
    gyro_errors = wrapped_error_deg(gyro_heading, truth)
    return WalkResult(
        fused=scores["signalled"],
        fused_unsignalled=scores["unsignalled"],
        compass=_score(compass_errors, compass_conf >= 0.5, times.size),
        gyro=_score(gyro_errors, np.ones(times.size, bool), times.size),
        times=times,
        truth=truth,
        fused_heading=np.array([b.heading for b in beliefs]),
        fused_flip=np.array([b.flip_probability for b in beliefs]),
        compass_heading=compass_heading,
        gyro_heading=gyro_heading,
    )


def hall_map(
    scene: HallScene, camera: CameraModel, positions: list[tuple[float, float]], headings: int = 16, detector: str = "orb"
) -> FeatureMap:
    """A map of the hall recorded at ``positions`` (``headings`` each), with landmarks when several."""

    views = [
        MapView(
            f"map_p{p}_{k:02d}",
            2 * math.pi * k / headings,
            partial(scene.render, camera, x, y, 2 * math.pi * k / headings),
            x,
            y,
        )
        for p, (x, y) in enumerate(positions)
        for k in range(headings)
    ]
    return finished_map(build_feature_map(views, create_detector(detector), camera, source="hall"))


def online_learning_walk(
    walk: Walk,
    frames: Iterable[tuple[float, NDArray[np.uint8]]],
    learner: LearningCompass,
    settings: FilterSettings = FilterSettings(),
) -> list[tuple[float, Prediction]]:
    """The compass with a learning map inside the loop: predict, fuse, then learn from the fused heading.

    Returns ``(t, Prediction)`` per frame (the learning compass's own answers, to score like the
    compass alone).
    """

    fusion = OnlineFusion(settings)
    gyro = gyro_samples(walk)
    g = 0
    fall_pending = walk.fall_t is not None
    out = []
    for t, image in frames:
        while g < len(gyro) and gyro[g].t <= t:
            fusion.gyro(gyro[g].t, gyro[g].rate)
            g += 1
        if fall_pending and walk.fall_t is not None and t >= walk.fall_t:
            fusion.fall(t)
            fall_pending = False
        p = learner.predict(image, t)
        b = fusion.fix(t, p.heading, p.confidence, p.estimate.heading_std)
        if b is not None:
            learner.learn(t, b.heading, b.std, b.flip_probability)
        out.append((t, p))
    return out


def calibrated_hall_map(
    fmap: FeatureMap, scene: HallScene, camera: CameraModel, views: int = 240, seed: int = 99, window_deg: float = 45.0
) -> FeatureMap:
    """``fmap`` with its confidence calibrated on views of the hall at random places and headings
    (game conditions; a set of its own, not the walk's): what ``eval --calibrate`` stores, so the
    filter gets the probability of being within ``window_deg`` that its measurement model assumes."""
    from dataclasses import replace as _replace

    rng = np.random.default_rng(seed)
    compass = AbsoluteCompass(fmap, CompassSettings(calibrated=False), camera=camera)
    half_x, half_y = scene.config.field_length / 2, scene.config.field_width / 2
    raw, correct = [], []
    for _ in range(views):
        x, y, h = rng.uniform(-half_x, half_x), rng.uniform(-half_y, half_y), rng.uniform(0, 2 * math.pi)
        p = compass.predict(scene.render(camera, x, y, h, random_game_conditions(rng, scene.config), rng))
        raw.append(p.raw_confidence)
        correct.append(p.heading is not None and wrapped_error_deg(np.array([p.heading]), np.array([h]))[0] <= window_deg)
    calibration = fit_calibration(raw, correct, window_deg)
    return _replace(fmap, calibration={**fmap.calibration, "default": calibration.to_dict()})
