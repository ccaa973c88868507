"""The paper's method (``pl``): clustered keypoints + EDLines segments, LK-ZNCC, hierarchical fusion.

Liu et al. 2022, section 3.1.2, steps (1)-(6): representatives of density clusters of ORB
keypoints (:mod:`.keypoints`) and EDLines segments (:mod:`.lines`) are found in the keyframe;
each frame, both are tracked coarse to fine (:mod:`.flow`), segments are matched by LK-ZNCC
(:mod:`.line_matching`), yaw increments come from line vectors and from point-pair vectors and
are fused (:mod:`.increments`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from .angles import segment_vectors
from .flow import FlowSettings, KeyframeImage, keyframe_image, track
from .increments import Tilt, confidence, fuse, line_yaw, point_yaw, tilt_rotation
from .keypoints import ClusterSettings, clustered_keypoints
from .line_matching import LineMatchSettings, match_lines, sample_points
from .lines import LineDetector, LineSettings
from .method import Increment, Overlay
from .similarity import Similarity, fit_similarity


@dataclass(frozen=True)
class PointLineSettings:
    clusters: ClusterSettings = field(default_factory=ClusterSettings)
    lines: LineSettings = field(default_factory=LineSettings)
    matching: LineMatchSettings = field(default_factory=LineMatchSettings)
    flow: FlowSettings = field(default_factory=FlowSettings)
    min_pair_length: float = 0.08  # point pairs shorter than this fraction of the width are too imprecise
    min_features: int = 6
    current_line_scale: float = 0.5  # current-frame segments only gate the matches: detect them at half size (4x fewer pixels)
    tilt: bool = True  # model the frames' own pitch/roll (see increments.point_yaw)
    carry_tilt: bool = True  # a keyframe made of an estimated frame inherits that frame's fitted tilt (else: level)
    stretch_std: float = 40.0  # a keyframe with too few features is looked at again stretched to this grey-level std (0: never)
    level_window: int = 300  # frames the carried tilts are averaged over as level (LevelMean); 0: not at all


@dataclass
class PointLineKeyframe:
    image: KeyframeImage
    points: NDArray[np.float32]  # (K, 2) clustered keypoints
    segments: NDArray[np.float32]  # (M, 4)
    samples: NDArray[np.float64]  # (M, S, 2) flow samples on the segments
    tilt: Tilt | None = None  # its own tilt as carried over (None: level)
    heading: float = 0.0  # its yaw from the first keyframe of the chain of carried tilts (rad)
    contrast: tuple[float, float] | None = None  # (gain, offset) its features were detected with (_contrast)

    @property
    def features(self) -> int:
        return int(self.points.shape[0] + self.segments.shape[0])


class PointLineMethod:
    """``pl``: see the module docstring."""

    name = "pl"

    def __init__(self, settings: PointLineSettings = PointLineSettings()) -> None:
        self.settings = settings
        self.detector = LineDetector(settings.lines)
        self._handover: tuple[NDArray[np.uint8], Tilt, float] | None = None  # the last frame, its carried tilt and heading
        self._level = LevelMean(settings.level_window)

    def keyframe(self, gray: NDArray[np.uint8]) -> PointLineKeyframe | None:
        points = clustered_keypoints(gray, self.settings.clusters).points
        segments = self.detector.detect(gray)
        contrast = None
        if points.shape[0] + segments.shape[0] < self.settings.min_features and self.settings.stretch_std > 0:
            contrast = _contrast(gray, self.settings.stretch_std)
            if contrast is not None:  # a dim, flat frame: the detectors' fixed thresholds see nothing; look again, stretched
                points = clustered_keypoints(_stretch(gray, contrast), self.settings.clusters).points
                segments = self.detector.detect(_stretch(gray, contrast))
        # a keyframe made from the frame just estimated inherits that frame's tilt; any other starts level
        handover = self._handover if self._handover is not None and self._handover[0] is gray else None
        key = PointLineKeyframe(keyframe_image(gray, self.settings.flow), points, segments, sample_points(segments))
        key.contrast = contrast
        if key.features < self.settings.min_features:
            return None
        if handover is None:
            self._level.reset()  # a new chain: its tilts are relative to a new level keyframe
        else:
            key.tilt, key.heading = handover[1], handover[2]
        return key

    def estimate(self, key: PointLineKeyframe, gray: NDArray[np.uint8], prior: Similarity) -> Increment | None:
        n_points = key.points.shape[0]
        n_samples = key.samples.shape[1] if key.samples.size else 0
        query = np.concatenate([key.points.astype(np.float64), key.samples.reshape(-1, 2)])
        tracked, ok = track(key.image, gray, query, prior, self.settings.flow)
        point_cur, point_ok = tracked[:n_points], ok[:n_points]
        sample_cur = tracked[n_points:].reshape(-1, n_samples, 2) if n_samples else np.empty((0, 0, 2))
        sample_ok = ok[n_points:].reshape(-1, n_samples) if n_samples else np.empty((0, 0), bool)
        pairs = match_lines(
            key.image.gray,
            key.segments,
            sample_cur,
            sample_ok,
            gray,
            self.detector.detect(
                gray if key.contrast is None else _stretch(gray, key.contrast), self.settings.current_line_scale, refine=False
            ),
            self.settings.matching,
        )
        # feature fusion: the line midpoints join the clustered keypoints as global keypoints
        kf_points = np.concatenate([key.points[point_ok].astype(np.float64), pairs.keyframe_mid])
        cur_points = np.concatenate([point_cur[point_ok], pairs.current_mid])
        centre = ((gray.shape[1] - 1) / 2.0, (gray.shape[0] - 1) / 2.0)  # the principal point, assumed central
        points = point_yaw(
            kf_points,
            cur_points,
            self.settings.min_pair_length * gray.shape[1],
            centre=centre if self.settings.tilt else None,
            key_tilt=self._level.remove(key.tilt, key.heading),
        )
        lines = None
        if len(pairs):
            increments = pairs.yaw_increments()
            if points is not None and points.tilt is not None and points.key_tilt is not None:
                # the tilts the point pairs measured turn the lines too (see point_yaw)
                c = np.asarray(centre)
                increments = increments - (
                    tilt_rotation(points.tilt.mean, pairs.current_mid - c, segment_vectors(pairs.current))
                    - tilt_rotation(points.key_tilt.mean, pairs.keyframe_mid - c, segment_vectors(pairs.keyframe))
                )
            lines = line_yaw(increments, pairs.weights())
        fused = fuse(points.measurement if points else None, lines)
        self._handover = None
        if fused is None:
            return None
        if points is not None and points.tilt is not None and self.settings.carry_tilt:
            heading = key.heading + fused.yaw
            carried = self._level.restore(points.tilt, heading)
            self._level.add(carried.mean, heading)
            self._handover = (gray, carried, heading)
        inlier_points = points.point_inliers if points else np.zeros(kf_points.shape[0], bool)
        if inlier_points.sum() >= 2:
            motion = fit_similarity(kf_points[inlier_points], cur_points[inlier_points], fused.yaw)
        else:
            motion = Similarity(fused.yaw, prior.scale, prior.tx, prior.ty)
        yaw = fused.yaw
        tracked_count = int(point_ok.sum()) + len(pairs)
        return Increment(
            yaw=yaw,
            std=fused.std,
            confidence=confidence(fused),
            motion=motion,
            tracked=tracked_count,
            inlier_ratio=fused.inlier_ratio,
            overlay=Overlay(cur_points[inlier_points], pairs.current),
        )


def _contrast(gray: NDArray[np.uint8], std: float) -> tuple[float, float] | None:
    """Gain and offset giving ``gray`` the grey-level ``std`` about mid-grey; ``None`` if it has it (or is flat)."""
    mean, spread = cv2.meanStdDev(gray)
    have = float(spread.ravel()[0])
    if have <= 1.0 or have >= std:
        return None
    gain = std / have
    return gain, 128.0 - gain * float(mean.ravel()[0])


def _stretch(gray: NDArray[np.uint8], contrast: tuple[float, float]) -> NDArray[np.uint8]:
    return cv2.convertScaleAbs(gray, alpha=contrast[0], beta=contrast[1]).astype(np.uint8, copy=False)


class LevelMean:
    """A vehicle that shakes about level is level on average: the offset of a chain of carried tilts.

    Each keyframe inherits the tilt fitted on the frame it is made of (:func:`~.increments.point_yaw`
    measures the frame's tilt *relative* to its keyframe's very precisely, 4e-6 / px against the
    renderer's attitude), so the chain is only as level as its first keyframe, which is taken as
    level. Its error is fixed in the world (it turns with the yaw in the image), and the true tilts
    of a shaking vehicle average to zero, so the mean of the carried tilts, each turned by its
    frame's heading into one world-fixed frame, is the chain's offset: it is removed from the
    keyframe's tilt before every fit (:meth:`remove`) and added back to the fitted one
    (:meth:`restore`), so the chain itself stays untouched. The mean runs over the last
    ``window`` frames (a sway of a few seconds averages out, a chain's slow drift is followed).
    A steady tilt (wind, a banked turn) is taken for level, as before.
    """

    def __init__(self, window: int) -> None:
        self.window = window
        self.reset()

    def reset(self) -> None:
        self.mean = np.zeros(2)
        self.count = 0

    def offset(self, heading: float) -> NDArray[np.float64]:
        """The offset in the pixels of a frame at ``heading`` (rad, from the chain's first keyframe)."""
        return np.asarray(Similarity(heading).matrix()[:, :2] @ self.mean)

    def add(self, tilt: NDArray[np.float64], heading: float) -> None:
        """One frame's carried tilt (1 / px, its pixels) at ``heading``."""
        if self.window <= 0:
            return
        self.count += 1
        world = Similarity(-heading).matrix()[:, :2] @ tilt
        self.mean = self.mean + (world - self.mean) / min(self.count, self.window)

    def remove(self, tilt: Tilt | None, heading: float) -> Tilt:
        """A carried tilt (``None``: the chain's first keyframe, level) less the offset: the keyframe's prior."""
        carried = tilt if tilt is not None else Tilt()
        return Tilt(carried.mean - self.offset(heading), carried.std)

    def restore(self, tilt: Tilt, heading: float) -> Tilt:
        """A fitted tilt plus the offset (as carried)."""
        return Tilt(tilt.mean + self.offset(heading), tilt.std)
