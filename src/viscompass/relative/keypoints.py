"""Clustered keypoints (Liu et al. 2022, section 3.2).

ORB keypoints scored by the Harris response are detected in a keyframe and the strongest are
kept ("strengthen the raw keypoints"). They are clustered by density (DBSCAN, Ester et al. 1996);
only a cluster's *core* points define its centre, so sparse points without enough neighbours are
ignored ("make the cluster smaller but more robust"); and the keypoint closest to that centre
represents the cluster in the keyframe ("find more precise representative points"). One point per
cluster spreads the evidence over the image instead of letting one textured patch (or one moving
car) dominate, and a real corner next to the centre can be tracked precisely, which the centre
itself (an average position) cannot.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class ClusterSettings:
    """Keypoint detection and clustering, in pixels of a 640-pixel-wide image (scaled with the width).

    ``eps`` and ``min_samples`` are DBSCAN's radius and core-point count; the paper leaves them
    open. On nadir drone frames (480 kept keypoints on 640x480, mean spacing ~25 px) a radius of
    24 px lets the clusters percolate into one or two giant ones; 12 px with 3 neighbours gives
    30-60 compact clusters, i.e. as many well-spread representatives.
    """

    max_keypoints: int = 800
    keep_strongest: float = 0.6
    eps: float = 12.0
    min_samples: int = 3
    max_clusters: int = 80
    fast_threshold: int = 12


@dataclass(frozen=True)
class ClusteredKeypoints:
    """Representatives of one keyframe: (K, 2) float32 points and (K,) cluster sizes."""

    points: NDArray[np.float32]
    cluster_sizes: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.points.shape[0])


def detect_strong_keypoints(
    gray: NDArray[np.uint8], settings: ClusterSettings
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """ORB (FAST + Harris score) keypoints; the strongest ``keep_strongest`` fraction, as (N, 2) points and (N,) responses."""
    scale = gray.shape[1] / 640.0
    orb = cv2.ORB.create(
        nfeatures=settings.max_keypoints,
        nlevels=1,
        scoreType=cv2.ORB_HARRIS_SCORE,
        edgeThreshold=max(8, int(round(16 * scale))),
        fastThreshold=settings.fast_threshold,
    )
    keypoints = orb.detect(gray, None)
    if not keypoints:
        return np.empty((0, 2), np.float32), np.empty(0, np.float32)
    points = np.array([k.pt for k in keypoints], dtype=np.float32)
    responses = np.array([k.response for k in keypoints], dtype=np.float32)
    keep = np.argsort(-responses)[: max(1, int(round(settings.keep_strongest * len(keypoints))))]
    return points[keep], responses[keep]


def cluster_representatives(points: NDArray, eps: float, min_samples: int, max_clusters: int) -> ClusteredKeypoints:
    """DBSCAN core points -> cluster centres -> the point nearest each centre (section 3.2).

    Parameters
    ----------
    points : (N, 2) keypoint coordinates.

    Returns the representatives of the largest ``max_clusters`` clusters.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] < min_samples:
        return ClusteredKeypoints(np.empty((0, 2), np.float32), np.empty(0, np.int64))
    from sklearn.cluster import DBSCAN  # scikit-learn takes about a second to import: only when clustering

    model = DBSCAN(eps=eps, min_samples=min_samples).fit(pts)
    core = np.zeros(pts.shape[0], dtype=bool)
    core[model.core_sample_indices_] = True
    labels = model.labels_
    reps, sizes = [], []
    for label in np.unique(labels[core]):
        members = np.flatnonzero(core & (labels == label))
        centre = pts[members].mean(axis=0)
        nearest = members[np.argmin(((pts[members] - centre) ** 2).sum(axis=1))]
        reps.append(pts[nearest])
        sizes.append(members.size)
    if not reps:
        return ClusteredKeypoints(np.empty((0, 2), np.float32), np.empty(0, np.int64))
    order = np.argsort(-np.asarray(sizes), kind="stable")[:max_clusters]
    return ClusteredKeypoints(np.asarray(reps, dtype=np.float32)[order], np.asarray(sizes, dtype=np.int64)[order])


def clustered_keypoints(gray: NDArray[np.uint8], settings: ClusterSettings) -> ClusteredKeypoints:
    """The clustered keypoints of a keyframe; radii scale with the image width."""
    scale = gray.shape[1] / 640.0
    points, _ = detect_strong_keypoints(gray, settings)
    return cluster_representatives(points, settings.eps * scale, settings.min_samples, settings.max_clusters)
