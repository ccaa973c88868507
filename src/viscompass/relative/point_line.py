"""The paper's method (``pl``): clustered keypoints + EDLines segments, LK-ZNCC, hierarchical fusion.

Liu et al. 2022, section 3.1.2, steps (1)-(6): representatives of density clusters of ORB
keypoints (:mod:`.keypoints`) and EDLines segments (:mod:`.lines`) are found in the keyframe;
each frame, both are tracked coarse to fine (:mod:`.flow`), segments are matched by LK-ZNCC
(:mod:`.line_matching`), yaw increments come from line vectors and from point-pair vectors and
are fused (:mod:`.increments`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .flow import FlowSettings, KeyframeImage, keyframe_image, track
from .increments import confidence, fuse, line_yaw, point_yaw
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
    tilt: bool = True  # model the first-order rotation field of a pitch/roll change (see increments.point_yaw)
    carry_tilt: bool = True  # read the increment at the frame's own centre, with its tilt field (PointLineMethod._level)


@dataclass
class PointLineKeyframe:
    image: KeyframeImage
    points: NDArray[np.float32]  # (K, 2) clustered keypoints
    segments: NDArray[np.float32]  # (M, 4)
    samples: NDArray[np.float64]  # (M, S, 2) flow samples on the segments
    tilt: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))  # its own field as carried over (rad / px)
    slope_sum: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))  # of the frames' fitted slopes
    slope_count: int = 0

    def own_tilt(self) -> NDArray[np.float64]:
        """The keyframe's own tilt field (rad / px): the carried one and each later frame's, taken as level."""
        return (self.tilt - self.slope_sum) / (self.slope_count + 1)

    @property
    def features(self) -> int:
        return int(self.points.shape[0] + self.segments.shape[0])


class PointLineMethod:
    """``pl``: see the module docstring."""

    name = "pl"

    def __init__(self, settings: PointLineSettings = PointLineSettings()) -> None:
        self.settings = settings
        self.detector = LineDetector(settings.lines)
        self._handover: tuple[NDArray[np.uint8], NDArray[np.float64]] | None = None  # last frame and its tilt field

    def keyframe(self, gray: NDArray[np.uint8]) -> PointLineKeyframe | None:
        points = clustered_keypoints(gray, self.settings.clusters).points
        segments = self.detector.detect(gray)
        # a keyframe made from the frame just estimated inherits that frame's tilt field; any other starts level
        tilt = self._handover[1] if self._handover is not None and self._handover[0] is gray else np.zeros(2)
        key = PointLineKeyframe(keyframe_image(gray, self.settings.flow), points, segments, sample_points(segments), tilt)
        return key if key.features >= self.settings.min_features else None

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
            self.detector.detect(gray, self.settings.current_line_scale, refine=False),
            self.settings.matching,
        )
        # feature fusion: the line midpoints join the clustered keypoints as global keypoints
        kf_points = np.concatenate([key.points[point_ok].astype(np.float64), pairs.keyframe_mid])
        cur_points = np.concatenate([point_cur[point_ok], pairs.current_mid])
        centre = ((gray.shape[1] - 1) / 2.0, (gray.shape[0] - 1) / 2.0)  # the principal point, assumed central
        points = point_yaw(
            kf_points, cur_points, self.settings.min_pair_length * gray.shape[1], centre=centre if self.settings.tilt else None
        )
        lines = None
        if len(pairs):
            # the tilt field the point pairs measured applies to the lines too (see point_yaw)
            tilt = (pairs.keyframe_mid - centre) @ points.slope if points is not None else 0.0
            lines = line_yaw(pairs.yaw_increments() - tilt, pairs.weights())
        fused = fuse(points.measurement if points else None, lines)
        self._handover = None
        if fused is None:
            return None
        inlier_points = points.point_inliers if points else np.zeros(kf_points.shape[0], bool)
        if inlier_points.sum() >= 2:
            motion = fit_similarity(kf_points[inlier_points], cur_points[inlier_points], fused.yaw)
        else:
            motion = Similarity(fused.yaw, prior.scale, prior.tx, prior.ty)
        yaw = fused.yaw
        if self.settings.tilt and self.settings.carry_tilt:
            yaw, own = self._level(key, points.slope if points is not None else np.zeros(2), motion, centre)
            motion = Similarity(yaw, motion.scale, motion.tx, motion.ty)
            self._handover = (gray, own)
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

    @staticmethod
    def _level(
        key: PointLineKeyframe, slope: NDArray[np.float64], motion: Similarity, centre: tuple[float, float]
    ) -> tuple[float, NDArray[np.float64]]:
        """The increment read at the current frame's own principal point, and that frame's tilt field.

        A frame tilted by ``delta`` from level sees the ground turned by the field ``s . (p - c)``
        about its principal point ``c`` (:func:`~.increments.point_yaw`), so its twist equals its
        yaw only at ``c``. The pair angles measure the difference of the frame's and the
        keyframe's fields, ``yaw + slope . (p - c_k)`` over keyframe pixels ``p``; the fit is read
        at the keyframe's centre ``c_k``, where the frame's own field adds ``-s . d``, ``d`` being
        where the frame's centre lies in the keyframe, less ``c_k``. Uncorrected, that term is
        frozen into the track at every keyframe switch (up to 0.3 of the diagonal away: 0.1-0.2
        degrees at 2-3 degrees of tilt).

        The frame's field in keyframe pixels is ``slope + s_k``. The keyframe's own field ``s_k``
        is not observable from one pair of frames, but a vehicle that shakes about level is level
        on average: every frame tracked against the keyframe gives ``s_k = -slope`` if it was
        level, and their mean (with the field carried from the frame the keyframe was made of as
        one more sample, :meth:`PointLineKeyframe.own_tilt`) averages the shake out. The relative
        slope follows the true one (r = 0.9 against the renderer's attitude); the mean is the weak
        part: a slow sway (0.5 Hz) does not average out over one keyframe's 1-2 s. A steady tilt
        (wind, a banked turn) is not removed, and is not made worse. The field is returned turned
        and scaled into the frame's pixels, for the keyframe that may be made of it.
        """
        if np.any(slope != 0.0):  # the tilt model was fitted (enough points)
            key.slope_sum = key.slope_sum + slope
            key.slope_count += 1
        c = np.asarray(centre, dtype=np.float64)
        m = motion.matrix()
        own = slope + key.own_tilt()  # the frame's field, keyframe pixels
        d = np.linalg.solve(m[:, :2], c - m[:, 2]) - c  # the frame's centre in the keyframe, from its centre
        yaw = motion.yaw + float(own @ d)
        return yaw, m[:, :2] @ own / max(motion.scale, 1e-6) ** 2
