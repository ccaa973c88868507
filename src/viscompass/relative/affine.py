"""Baseline ``affine``: ORB matches + RANSAC similarity, yaw = atan2 of the rotation part.

The textbook way (e.g. OpenCV's ``estimateAffinePartial2D``): ORB descriptors of the keyframe
and the frame, Lowe's ratio test, a RANSAC fit of ``current = s R k + t``; the yaw is
``atan2(A[1, 0], A[0, 0])`` (y-down image coordinates, see :mod:`.angles`). Its standard
deviation is the least-squares one: inlier residual RMS over the root of the summed squared
distances of the inliers from their centroid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from .increments import evidence_confidence
from .method import Increment, Overlay
from .similarity import Similarity


@dataclass(frozen=True)
class AffineSettings:
    features: int = 1000
    ratio: float = 0.8
    ransac_threshold: float = 2.0  # pixels at 640 px width
    min_inliers: int = 8


@dataclass
class AffineKeyframe:
    points: NDArray[np.float32]
    descriptors: NDArray[np.uint8]

    @property
    def features(self) -> int:
        return int(self.points.shape[0])


class AffineMethod:
    name = "affine"

    def __init__(self, settings: AffineSettings = AffineSettings()) -> None:
        self.settings = settings
        self.orb = cv2.ORB.create(nfeatures=settings.features)
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING)

    def _features(self, gray: NDArray[np.uint8]) -> AffineKeyframe:
        keypoints, descriptors = self.orb.detectAndCompute(gray, None)
        if descriptors is None or not keypoints:
            return AffineKeyframe(np.empty((0, 2), np.float32), np.empty((0, 32), np.uint8))
        return AffineKeyframe(np.array([k.pt for k in keypoints], np.float32), cast(NDArray[np.uint8], descriptors))  # ORB: uint8

    def keyframe(self, gray: NDArray[np.uint8]) -> AffineKeyframe | None:
        key = self._features(gray)
        return key if key.features >= self.settings.min_inliers else None

    def estimate(self, key: AffineKeyframe, gray: NDArray[np.uint8], prior: Similarity) -> Increment | None:
        cur = self._features(gray)
        if cur.features < 2:
            return None
        pairs = self.matcher.knnMatch(key.descriptors, cur.descriptors, k=2)
        good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < self.settings.ratio * p[1].distance]
        if len(good) < self.settings.min_inliers:
            return None
        k = key.points[[m.queryIdx for m in good]]
        c = cur.points[[m.trainIdx for m in good]]
        threshold = self.settings.ransac_threshold * gray.shape[1] / 640.0
        matrix, mask = cv2.estimateAffinePartial2D(k, c, method=cv2.RANSAC, ransacReprojThreshold=threshold, confidence=0.999)
        if matrix is None:
            return None
        inliers = mask.ravel().astype(bool)
        n = int(inliers.sum())
        if n < self.settings.min_inliers:
            return None
        yaw = math.atan2(matrix[1, 0], matrix[0, 0])
        scale = math.hypot(matrix[0, 0], matrix[1, 0])
        motion = Similarity(yaw, scale, float(matrix[0, 2]), float(matrix[1, 2]))
        ki, ci = k[inliers].astype(np.float64), c[inliers].astype(np.float64)
        residual = ci - motion.apply(ki)
        spread = float(((ki - ki.mean(axis=0)) ** 2).sum())
        rms = float(np.sqrt((residual**2).sum(axis=1).mean()))
        std = max(rms / math.sqrt(max(spread, 1e-9)) * scale, math.radians(0.01))
        ratio = n / len(good)
        conf = evidence_confidence(n, ratio, std)
        return Increment(yaw, std, conf, motion, n, ratio, Overlay(points=ci))
