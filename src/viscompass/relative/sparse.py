"""Sparse sequences: yaw between frames seconds apart, from rotation-invariant descriptors.

Survey flights and low frame rates give frames with tens of degrees of rotation and half an image
of translation between them, where the optical flow of the ``pl`` method (Liu et al. 2022,
section 3.2) cannot follow. Here the correspondences come from descriptors instead, and the yaw
still comes from the included angles of point-pair and line vectors (section 3.1.1: rotation
invariant, no calibration):

1. **Features.** ORB keypoints with their rotation-invariant BRIEF descriptors (Rublee et al.
   2011) in both frames.
2. **Tentative matches.** Hamming k-nearest neighbours both ways; Lowe's ratio test (2004) and a
   mutual check (the best match of the best match is the query).
3. **Guidance by the predicted motion.** When those are too few (little overlap, repetitive
   texture), the matches are searched again only near where the predicted motion (the
   tracker's prior, or the last frame-to-frame motion at constant velocity) puts each keyframe
   feature, with a looser ratio test among those candidates.
4. **Robust fit.** A homography by USAC/MAGSAC++ (``cv2.USAC_MAGSAC``; Barath et al. 2020): the
   ground is close to a plane, and a homography absorbs the tilt of a banking aircraft. Fits
   that mirror, shrink or grow the image by more than ``max_scale`` are rejected. Then
   *guided matching* (Hartley & Zisserman 2004, section 4.8): every keyframe feature is matched
   again near its image under the fit, which brings back correct matches that failed the ratio
   test, and the homography is refitted.
5. **Yaw.** The inliers are the global keypoints of :func:`~.increments.point_yaw` (point-pair
   included angles, section 3.4.1); keyframe segments mapped by the fit are matched to the
   frame's segments by :func:`~.line_matching.match_lines` (LK-ZNCC with the fit in place of
   the flow, section 3.3) and give the line estimate; both are fused (:func:`~.increments.fuse`).
6. **Confidence** (:func:`sparse_confidence`): evidence (inlier count), spread of the inliers
   over the image, precision (the increment's std) and point/line agreement. An answer is
   only withheld (``None``) when there is no consistent geometry at all; when the current frame
   is rich in features nevertheless, the frames *do not overlap*
   (:attr:`SparseMethod.no_overlap`), and the tracker re-anchors at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ..features import NORM_HAMMING
from ..matching import DescriptorIndex, ratio_test
from .increments import FusedYaw, YawMeasurement, fuse, line_yaw, point_yaw, precision_score
from .line_matching import LineMatchSettings, match_lines, sample_points
from .lines import LineDetector, LineSettings
from .method import Increment, Overlay, YawMethod
from .similarity import Similarity, fit_similarity

WIDTH = 960.0  # pixel thresholds are given at this width and scaled with the frame's
POPCOUNT = np.array([bin(v).count("1") for v in range(256)], np.uint8)  # set bits of each byte value


@dataclass(frozen=True)
class SparseSettings:
    """Parameters of the sparse matcher (pixels at 960 px width, scaled with the frame).

    ``features``: ORB keypoints per frame. ``ratio``: Lowe's ratio of the first matching,
    ``guided_ratio`` of the matching near a prediction (fewer, nearer candidates). ``threshold``:
    the USAC inlier threshold. ``guide_radius``: how far from the predicted motion a match may
    lie, as a fraction of the image diagonal. ``min_inliers``: fewest homography inliers for an
    answer. ``max_scale``: the largest scale change between the frames. ``rich_frame``: a frame
    with at least this many keypoints that matches nothing does not overlap the keyframe.
    """

    features: int = 3000
    ratio: float = 0.8
    guided_ratio: float = 0.9
    threshold: float = 3.0
    guide_radius: float = 0.12
    min_inliers: int = 12
    max_scale: float = 2.0
    min_pair_length: float = 0.08
    rich_frame: int = 300
    full_spread: float = 0.2  # inlier RMS distance from their centroid (of the diagonal) that counts as well spread
    lines: LineSettings = field(default_factory=LineSettings)
    line_matching: LineMatchSettings = field(default_factory=LineMatchSettings)


@dataclass
class SparseKeyframe:
    """ORB keypoints ``points`` (N, 2) and ``descriptors`` (N, 32), segments (M, 4) of one frame.

    ``velocity`` is the frame-to-frame motion that ended at this frame, when it is known (the
    previous frame was the keyframe): the constant-velocity prediction for the next frame.
    """

    gray: NDArray[np.uint8]
    points: NDArray[np.float32]
    descriptors: NDArray[np.uint8]
    segments: NDArray[np.float32]
    velocity: Similarity | None = None
    estimates: int = 0

    @property
    def features(self) -> int:
        return int(self.points.shape[0])


def hamming(a: NDArray[np.uint8], b: NDArray[np.uint8]) -> NDArray[np.int64]:
    """Hamming distances of the rows of two binary descriptor arrays, row by row.

    Parameters
    ----------
    a, b : ndarray of uint8
        Shape (N, B) each.

    Returns
    -------
    ndarray of int64
        Shape (N,), the number of differing bits.

    Examples
    --------
    >>> hamming(np.array([[0, 255]], np.uint8), np.array([[1, 15]], np.uint8)).tolist()
    [5]
    """
    return POPCOUNT[np.bitwise_xor(a, b)].sum(axis=1, dtype=np.int64)


def mutual_ratio_matches(
    query: NDArray[np.uint8], train: NDArray[np.uint8], ratio: float
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Matches that pass Lowe's ratio test and are each other's nearest neighbour.

    Exact Hamming search both ways (:class:`viscompass.matching.DescriptorIndex`, faiss brute
    force); Lowe's test (2004, section 7.1) on the forward neighbours.

    Parameters
    ----------
    query, train : ndarray of uint8
        Binary descriptors, shape (N, B) and (M, B).
    ratio : float
        Lowe's ratio: the nearest neighbour must be nearer than ``ratio`` times the second.

    Returns
    -------
    i, j : ndarray of intp
        Shape (K,) each: ``query[i[k]]`` matches ``train[j[k]]``. Empty for fewer than two
        descriptors on either side (no ratio test is possible).

    Examples
    --------
    >>> a = np.array([[0], [255], [15]], np.uint8)
    >>> [x.tolist() for x in mutual_ratio_matches(a, a[[2, 0, 1]], 0.8)]
    [[0, 1, 2], [1, 2, 0]]
    """
    empty = np.empty(0, np.intp)
    if query.shape[0] < 2 or train.shape[0] < 2:
        return empty, empty
    forward = DescriptorIndex(train, NORM_HAMMING, method="exact").knn(query, k=2)
    backward = DescriptorIndex(query, NORM_HAMMING, method="exact").knn(train, k=1)
    i = np.flatnonzero(ratio_test(forward.distances, ratio=ratio) & (forward.indices[:, 0] >= 0))
    j = forward.indices[i, 0]
    mutual = backward.indices[j, 0] == i
    return i[mutual].astype(np.intp), j[mutual].astype(np.intp)


def guided_matches(
    predicted: NDArray,
    query: NDArray[np.uint8],
    points: NDArray,
    train: NDArray[np.uint8],
    radius: float,
    ratio: float,
    candidates: int = 32,
    max_distance: float = 0.25,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Matches searched only near where a predicted motion puts each query feature.

    Guided matching (Hartley & Zisserman 2004, section 4.8): among the train features within
    ``radius`` of a query feature's predicted position (at most the ``candidates`` nearest ones),
    the nearest descriptor is its match when
    it passes the ratio test against the second nearest of those candidates (a lone candidate
    passes) and differs in at most ``max_distance`` of the bits; a train feature claimed twice
    keeps its nearer query.

    Parameters
    ----------
    predicted : ndarray of float
        Predicted positions of the query features in the train image, pixels, (N, 2).
    query : ndarray of uint8
        Their descriptors, (N, B).
    points, train : ndarray
        Positions (M, 2) and descriptors (M, B) of the train features.
    radius : float
        Search radius (pixels).
    ratio : float
        Lowe's ratio among the candidates.
    candidates : int, optional
        Most candidates per query feature (the spatially nearest), which bounds the cost.
    max_distance : float, optional
        Largest Hamming distance of a match, as a share of the descriptor's bits (ORB: 64 of 256).

    Returns
    -------
    i, j : ndarray of intp
        Shape (K,) each, query and train indices.

    Examples
    --------
    >>> d = np.array([[0], [255], [15]], np.uint8)
    >>> p = np.array([[0.0, 0.0], [50.0, 0.0], [0.0, 2.0]])
    >>> [a.tolist() for a in guided_matches(p[:1] + 1.0, d[:1], p, d, radius=5.0, ratio=0.9)]
    [[0], [0]]
    """
    empty = np.empty(0, np.intp)
    pred = np.asarray(predicted, dtype=np.float64).reshape(-1, 2)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if pred.shape[0] == 0 or pts.shape[0] == 0:
        return empty, empty
    k = min(candidates, pts.shape[0])
    _, near = cKDTree(pts).query(pred, k=k, distance_upper_bound=radius)
    near = np.asarray(near).reshape(pred.shape[0], k)
    found = near < pts.shape[0]  # missing neighbours come back as the number of points
    qi, tj = np.nonzero(found)[0].astype(np.intp), near[found].astype(np.intp)
    if qi.size == 0:
        return empty, empty
    dist = hamming(query[qi], train[tj])
    order = np.lexsort((dist, qi))  # by query, nearest first
    qi, tj, dist = qi[order], tj[order], dist[order]
    first = np.flatnonzero(np.r_[True, qi[1:] != qi[:-1]])
    has_second = np.r_[qi[first[:-1] + 1] == qi[first[:-1]], first[-1] + 1 < qi.size] if first.size else np.empty(0, bool)
    second = np.where(has_second, dist[np.minimum(first + 1, qi.size - 1)], np.iinfo(np.int64).max)
    keep = (dist[first] < ratio * second) & (dist[first] <= max_distance * 8 * query.shape[1])
    i, j, d = qi[first][keep], tj[first][keep], dist[first][keep]
    if i.size == 0:
        return empty, empty
    order = np.lexsort((d, j))  # one query per train feature: the nearest
    i, j = i[order], j[order]
    unique = np.r_[True, j[1:] != j[:-1]]
    return i[unique].astype(np.intp), j[unique].astype(np.intp)


def fit_homography(
    keyframe_points: NDArray, current_points: NDArray, threshold: float, max_scale: float
) -> tuple[NDArray[np.float64], NDArray[np.bool_]] | None:
    """Robust homography ``current ~ H keyframe`` by USAC/MAGSAC++, or ``None``.

    Parameters
    ----------
    keyframe_points, current_points : ndarray of float
        Tentative correspondences in pixels, (N, 2) each.
    threshold : float
        Inlier threshold (pixels).
    max_scale : float
        A fit whose linear part mirrors the image, or scales it by more than ``max_scale`` or less
        than its inverse, is rejected (consecutive frames of one flight).

    Returns
    -------
    (H, inliers) or None
        H (3, 3) and the inlier mask (N,).
    """
    k = np.asarray(keyframe_points, dtype=np.float32).reshape(-1, 2)
    c = np.asarray(current_points, dtype=np.float32).reshape(-1, 2)
    if k.shape[0] < 4:
        return None
    h, mask = cv2.findHomography(k, c, cv2.USAC_MAGSAC, threshold, maxIters=5000, confidence=0.999)
    if h is None or mask is None:
        return None
    det = float(np.linalg.det(h[:2, :2] / h[2, 2]))
    if not (det > 0 and 1.0 / max_scale**2 <= det <= max_scale**2):
        return None
    return np.asarray(h, np.float64), mask.ravel().astype(bool)


def apply_homography(h: NDArray, points: NDArray) -> NDArray[np.float64]:
    """Map pixels (reshaped to (N, 2)) by the homography ``h`` (3, 3); shape (N, 2).

    Examples
    --------
    >>> apply_homography(np.diag([2.0, 2.0, 1.0]), np.array([[1.0, 3.0]])).tolist()
    [[2.0, 6.0]]
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 1, 2)
    if p.shape[0] == 0:
        return np.empty((0, 2))
    return np.asarray(cv2.perspectiveTransform(p, np.asarray(h, np.float64)), np.float64).reshape(-1, 2)


def inlier_spread(points: NDArray, width: int, height: int) -> float:
    """RMS distance of points from their centroid, as a fraction of the image diagonal.

    Examples
    --------
    >>> round(inlier_spread(np.array([[0.0, 0.0], [60.0, 80.0]]), 60, 80), 9)
    0.5
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] == 0:
        return 0.0
    return float(np.sqrt(((p - p.mean(axis=0)) ** 2).sum(axis=1).mean()) / math.hypot(width, height))


def sparse_confidence(inliers: int, spread: float, fused: FusedYaw, full_spread: float = 0.2) -> float:
    """Confidence of a sparse increment: evidence x coverage x precision x agreement, in [0, 1].

    ``(1 - exp(-inliers / 16)) * min(1, spread / full_spread) * precision_score(std)``, halved when
    the point and line estimates disagree (Liu et al. 2022, section 3.4.1, application fusion).
    Inliers bunched in one corner fix the rotation poorly and may be one repeated texture; a
    well-spread set of a few dozen homography inliers almost never arises by chance.

    Parameters
    ----------
    inliers : int
        Homography inliers.
    spread : float
        Their :func:`inlier_spread`.
    fused : FusedYaw
        The fused increment (its std and agreement are used).
    full_spread : float, optional
        The spread that counts as covering the image.

    Examples
    --------
    >>> f = FusedYaw(0.1, 0.0, "points", True, 40, 1.0)
    >>> round(sparse_confidence(16, 0.2, f), 6)  # 1 - exp(-1)
    0.632121
    """
    support = 1.0 - math.exp(-inliers / 16.0)
    coverage = min(1.0, spread / full_spread)
    return float(support * coverage * precision_score(fused.std) * (1.0 if fused.agree else 0.5))


class SparseMethod:
    """Yaw increments from descriptor matches (see the module docstring); a :class:`~.method.YawMethod`.

    After :meth:`estimate` returned ``None``, :attr:`no_overlap` says whether that was because the
    frames do not overlap (a feature-rich frame without consistent geometry) rather than a poor
    frame (dark, blurred, featureless): the tracker then re-anchors on the frame at once.
    """

    name = "sparse"

    def __init__(self, settings: SparseSettings = SparseSettings()) -> None:
        self.settings = settings
        self.orb = cv2.ORB.create(nfeatures=settings.features)
        self.lines = LineDetector(settings.lines)
        self.no_overlap = False
        self._last: tuple[NDArray[np.uint8], SparseKeyframe, Similarity] | None = None  # frame, its key, key->frame
        self._current: tuple[NDArray[np.uint8], SparseKeyframe] | None = None

    def features(self, gray: NDArray[np.uint8]) -> SparseKeyframe:
        """ORB keypoints and descriptors (and segments) of a frame."""
        keypoints, descriptors = self.orb.detectAndCompute(gray, None)
        if descriptors is None or not keypoints:
            points, desc = np.empty((0, 2), np.float32), np.empty((0, 32), np.uint8)
        else:
            points, desc = np.array([k.pt for k in keypoints], np.float32), cast(NDArray[np.uint8], descriptors)
        return SparseKeyframe(gray, points, desc, np.empty((0, 4), np.float32))

    def keyframe(self, gray: NDArray[np.uint8]) -> SparseKeyframe | None:
        cached = self._current
        key = cached[1] if cached is not None and cached[0] is gray else self.features(gray)
        if key.features < self.settings.min_inliers:
            return None
        key.segments = self.lines.detect(gray)
        last = self._last
        if last is not None and last[0] is gray and last[1].estimates == 1:  # the previous frame was the keyframe
            key.velocity = last[2]
        return key

    def estimate(self, key: SparseKeyframe, gray: NDArray[np.uint8], prior: Similarity) -> Increment | None:
        s = self.settings
        self.no_overlap = False
        cur = self.features(gray)
        self._current = (gray, cur)  # the next keyframe is often this frame: detect once
        h, w = gray.shape[:2]
        scale = w / WIDTH
        fit = self._fit(key, cur, prior if key.estimates else (key.velocity or prior), scale, math.hypot(w, h))
        key.estimates += 1
        if fit is None:
            self.no_overlap = cur.features >= s.rich_frame * (w * h) / (WIDTH * WIDTH * 0.75)
            return None
        homography, k_in, c_in, tentative = fit
        points = point_yaw(k_in, c_in, s.min_pair_length * w)
        lines = self._line_yaw(key, gray, homography)
        fused = fuse(points.measurement if points else None, lines)
        if fused is None:
            return None
        inliers = points.point_inliers if points else np.ones(k_in.shape[0], bool)
        motion = fit_similarity(k_in[inliers], c_in[inliers], fused.yaw)
        self._last = (gray, key, motion)
        conf = sparse_confidence(k_in.shape[0], inlier_spread(c_in, w, h), fused, s.full_spread)
        return Increment(fused.yaw, fused.std, conf, motion, k_in.shape[0], k_in.shape[0] / max(tentative, 1), Overlay(c_in))

    def _fit(
        self, key: SparseKeyframe, cur: SparseKeyframe, prior: Similarity, scale: float, diagonal: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int] | None:
        """Tentative matches (unguided, else guided by ``prior``), USAC, guided re-matching, refit."""
        s = self.settings
        threshold = s.threshold * scale
        i, j = mutual_ratio_matches(key.descriptors, cur.descriptors, s.ratio)
        fit = fit_homography(key.points[i], cur.points[j], threshold, s.max_scale) if i.size >= s.min_inliers else None
        if fit is None or fit[1].sum() < s.min_inliers:
            predicted = prior.apply(key.points)
            i, j = guided_matches(
                predicted, key.descriptors, cur.points, cur.descriptors, s.guide_radius * diagonal, s.guided_ratio
            )
            fit = fit_homography(key.points[i], cur.points[j], threshold, s.max_scale) if i.size >= s.min_inliers else None
            if fit is None or fit[1].sum() < s.min_inliers:
                return None
        tentative = int(i.size)
        predicted = apply_homography(fit[0], key.points)
        gi, gj = guided_matches(predicted, key.descriptors, cur.points, cur.descriptors, 2.0 * threshold, s.guided_ratio)
        refit = fit_homography(key.points[gi], cur.points[gj], threshold, s.max_scale) if gi.size >= s.min_inliers else None
        if refit is not None and refit[1].sum() >= fit[1].sum():
            fit, i, j, tentative = refit, gi, gj, max(tentative, int(gi.size))
        mask = fit[1]
        return fit[0], key.points[i][mask].astype(np.float64), cur.points[j][mask].astype(np.float64), tentative

    def _line_yaw(self, key: SparseKeyframe, gray: NDArray[np.uint8], homography: NDArray[np.float64]) -> YawMeasurement | None:
        """The line estimate: keyframe segments mapped by the fit, matched by ZNCC (section 3.3)."""
        if key.segments.shape[0] == 0:
            return None
        samples = sample_points(key.segments)
        mapped = apply_homography(homography, samples).reshape(samples.shape)
        h, w = gray.shape[:2]
        ok = (mapped[..., 0] >= 0) & (mapped[..., 0] <= w - 1) & (mapped[..., 1] >= 0) & (mapped[..., 1] <= h - 1)
        current = self.lines.detect(gray, 0.5, refine=False)
        pairs = match_lines(key.gray, key.segments, mapped, ok, gray, current, self.settings.line_matching)
        return line_yaw(pairs.yaw_increments(), pairs.weights()) if len(pairs) else None


@dataclass
class FallbackKeyframe:
    """A keyframe of :class:`SparseFallback`: the dense and the sparse state, each made when first needed."""

    gray: NDArray[np.uint8]
    dense: Any | None = None
    sparse: SparseKeyframe | None = None
    tried: set[str] = field(default_factory=set)

    @property
    def features(self) -> int:
        if self.dense is not None:
            return int(getattr(self.dense, "features", 0))
        return self.sparse.features if self.sparse is not None else 0


class SparseFallback:
    """A dense method (``pl``, ``affine``, ``phase``) with the sparse matcher where it fails.

    Each frame goes to the dense method first; only when it finds no increment, or one with a
    confidence below ``trust`` (the flow could not follow: a jump of tens of degrees, a frame
    seconds later), are descriptors matched (:class:`SparseMethod`), and the more confident
    answer is kept. When the descriptors find that the frames do not overlap, a weak dense answer
    is dropped and :attr:`no_overlap` is set.

    Once the descriptors had to answer, the sequence is taken to be sparse: the following frames
    go to the descriptors alone until the motion between keyframe and frame is again small
    enough for the flow (below ``flow_rotation_deg`` and ``flow_displacement`` of the diagonal).
    So a dense video gets the dense method's results and a survey sequence the sparse
    matcher's, without the dense method's cost on every photograph.
    """

    def __init__(
        self,
        dense: YawMethod,
        sparse: SparseMethod | None = None,
        trust: float = 0.1,
        flow_rotation_deg: float = 10.0,
        flow_displacement: float = 0.1,
    ) -> None:
        self.dense = dense
        self.sparse = sparse if sparse is not None else SparseMethod()
        self.trust = trust
        self.flow_rotation = math.radians(flow_rotation_deg)
        self.flow_displacement = flow_displacement
        self.name = f"{dense.name}+sparse"
        self.no_overlap = False
        self.sparse_mode = False  # the last frames needed descriptors: skip the dense method

    def _key(self, key: FallbackKeyframe, which: str) -> Any | None:
        if which not in key.tried:
            key.tried.add(which)
            if which == "dense":
                key.dense = self.dense.keyframe(key.gray)
            else:
                key.sparse = self.sparse.keyframe(key.gray)
        return key.dense if which == "dense" else key.sparse

    def keyframe(self, gray: NDArray[np.uint8]) -> FallbackKeyframe | None:
        key = FallbackKeyframe(gray)
        first, second = ("sparse", "dense") if self.sparse_mode else ("dense", "sparse")
        if self._key(key, first) is None and self._key(key, second) is None:
            return None
        return key

    def estimate(self, key: FallbackKeyframe, gray: NDArray[np.uint8], prior: Similarity) -> Increment | None:
        self.no_overlap = False
        dense = None
        if not self.sparse_mode:
            dense_key = self._key(key, "dense")
            dense = self.dense.estimate(dense_key, gray, prior) if dense_key is not None else None
            if dense is not None and dense.confidence >= self.trust:
                return dense
        sparse_key = self._key(key, "sparse")
        sparse = self.sparse.estimate(sparse_key, gray, prior) if sparse_key is not None else None
        if sparse is None:
            self.no_overlap = sparse_key is not None and self.sparse.no_overlap
            return None if self.no_overlap else dense  # a weak dense answer across frames that share nothing is noise
        if dense is not None and dense.confidence >= sparse.confidence:
            return dense
        h, w = gray.shape[:2]
        self.sparse_mode = abs(sparse.yaw) > self.flow_rotation or sparse.motion.displacement(w, h) > self.flow_displacement
        return sparse
