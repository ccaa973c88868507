"""Yaw increments from points and lines and their hierarchical fusion (Liu et al. 2022, 3.4.1).

The paper fuses in two levels. *Feature fusion* creates new features: the midpoints of matched
line pairs join the clustered keypoints as "global keypoints", so a frame with few corners but
clear lines (roads, roofs) still has point pairs. *Application fusion* loosely couples the two
yaw estimates -- from line vectors and from point-pair vectors. The paper leaves both rules open;
here each estimate is a robust mean (:mod:`.robust`) with a standard deviation, points that
disagree with most of their pairs are marginalised (a car moving under the UAV makes every pair
it is in disagree), and the two estimates are averaged by inverse variance when they agree within
their uncertainty; when they do not, the better-supported one is kept and the confidence drops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .angles import pair_angles
from .robust import RobustPlane, robust_mean, robust_plane

FLOOR = math.radians(0.02)  # resolution floor of a single increment sample
TILT_CHANGE = math.radians(3.0)  # prior std of a pitch or roll change between keyframe and frame
MIN_TILT_POINTS = 15  # fewer global keypoints cannot fit the tilt field: the constant model is used


@dataclass(frozen=True)
class YawMeasurement:
    """One source's yaw increment (rad) with its standard deviation, inlier count and inlier ratio."""

    yaw: float
    std: float
    count: int
    inlier_ratio: float
    source: str


@dataclass(frozen=True)
class PointYaw:
    """The point-pair measurement, which global keypoints survived marginalisation, and the tilt field.

    ``slope`` (2,) is how the included angle changes per pixel across the image (rad / px, see
    :func:`point_yaw`); zero when no centre was given.
    """

    measurement: YawMeasurement
    point_inliers: NDArray[np.bool_]
    slope: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))


def line_yaw(increments: NDArray, weights: NDArray, min_lines: int = 2) -> YawMeasurement | None:
    """Robust weighted mean of the line-pair included angles.

    The line increments of Liu et al., section 3.4, eqs. (12) and (13) (section 3.1.2 step (3)).

    Parameters
    ----------
    increments : ndarray of float
        Included angle of each matched line pair (rad), shape (N,).
    weights : ndarray of float
        Non-negative precision weights, shape (N,).
    min_lines : int, optional
        Fewest lines, and fewest inliers, for an answer.

    Returns
    -------
    YawMeasurement or None
        Yaw increment and its standard deviation (rad), source ``"lines"``.

    Examples
    --------
    >>> m = line_yaw(np.array([0.010, 0.011, 0.009]), np.ones(3))
    >>> round(m.yaw, 9), m.count, m.source
    (0.01, 3, 'lines')
    """
    result = robust_mean(increments, weights, floor=FLOOR, min_count=min_lines)
    if result is None:
        return None
    return YawMeasurement(result.value, result.std, result.count, result.inlier_ratio, "lines")


def point_yaw(
    keyframe_points: NDArray,
    current_points: NDArray,
    min_length: float,
    *,
    centre: tuple[float, float] | None = None,
    min_points: int = 3,
    max_pairs: int = 4000,
) -> PointYaw | None:
    """Yaw from the included angles of point-pair vectors, with unreliable points marginalised.

    A point whose pairs are mostly outliers of the first robust pass is dropped (it moved on its
    own or was mistracked; Liu et al., section 1: "marginalize unreliable features") and
    the mean is taken again over the pairs of the remaining points. The standard deviation is
    the pair spread over sqrt(number of points): the pairs of N points carry only about N
    independent constraints.

    *Tilt.* Section 3.1.1's "corresponding angles are equal" holds for a camera that only yaws.
    When it also pitches or rolls by ``delta`` between keyframe and frame, the image moves by the
    homography ``K R K^-1``, whose local rotation at ``(x, y)`` pixels from the principal point is
    ``delta x / (2 f)`` (pitch) or ``delta y / (2 f)`` (roll) to first order: zero at the principal
    point, but 0.2 degrees at 150 px for 3 degrees of tilt at ``f = 700`` px. A pair's included
    angle is that rotation at its midpoint, so when the features sit on one side of the image
    (texture on one side, a uniform field on the other) their mean is biased. With ``centre``
    (the principal point, pixels) the angles are fitted as ``yaw + slope . (midpoint - centre)``
    (:func:`~viscompass.relative.robust.robust_plane`) and the yaw is the value at the principal
    point, which needs no focal length: the calibration-free property of the method stays. The
    slope has a prior, :data:`TILT_CHANGE` over ``2 f`` with ``f`` guessed as 0.7 of the width:
    a few clustered points cannot tell a slope from noise, and without the prior a keyframe switch
    on such a frame froze a wild extrapolation into the track (0.5 degrees on a shaky hover), and
    below :data:`MIN_TILT_POINTS` points the constant model is used.

    Parameters
    ----------
    keyframe_points, current_points : ndarray of float
        Matched global keypoints in pixels (x right, y down), reshaped to (N, 2) each.
    min_length : float
        Shortest pair vector (pixels) to use.
    centre : tuple of float, optional
        The principal point (pixels) of the keyframe; ``None`` fits a constant (no tilt model).
    min_points : int, optional
        Fewest points, and fewest surviving points, for an answer.
    max_pairs : int, optional
        Largest number of pairs (a reproducible random subset beyond it).

    Returns
    -------
    PointYaw or None
        Yaw increment and standard deviation (rad), source ``"points"``, the mask of the
        points that survived and the fitted slope.

    Examples
    --------
    >>> k = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0], [5.0, 3.0]])
    >>> c = k + [3.0, -2.0]  # pure translation: no yaw
    >>> c[4] += [4.0, 4.0]  # one point moved on its own
    >>> p = point_yaw(k, c, min_length=2.0)
    >>> round(p.measurement.yaw, 9), p.point_inliers.tolist()
    (0.0, [True, True, True, True, False])
    """
    k = np.asarray(keyframe_points, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(current_points, dtype=np.float64).reshape(-1, 2)
    n = k.shape[0]
    if n < min_points:
        return None
    angles, weights, i, j = pair_angles(k, c, min_length=min_length, max_pairs=max_pairs)
    mid = 0.5 * (k[i] + k[j]) - (np.asarray(centre, dtype=np.float64) if centre is not None else 0.0)
    # prior on the field's slope: TILT_CHANGE / (2 f), with f ~ 0.7 of the image width (a 70-degree lens)
    tilt = None if centre is None or n < MIN_TILT_POINTS else TILT_CHANGE / (2.0 * 0.7 * 2.0 * (centre[0] + 0.5))
    first = _pair_fit(angles, mid, weights, tilt, min_points, n)
    if first is None:
        return None
    bad = np.bincount(i[~first.inliers], minlength=n) + np.bincount(j[~first.inliers], minlength=n)
    total = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    keep_point = (total > 0) & (bad <= 0.5 * total)
    if keep_point.sum() < min_points:
        return None
    pair_kept = keep_point[i] & keep_point[j]
    second = _pair_fit(angles[pair_kept], mid[pair_kept], weights[pair_kept], tilt, min_points, int(keep_point.sum()))
    if second is None:
        return None
    inliers = np.zeros(n, dtype=bool)
    kept_pairs = np.flatnonzero(pair_kept)[second.inliers]
    inliers[i[kept_pairs]] = True
    inliers[j[kept_pairs]] = True
    inliers &= keep_point
    count = int(inliers.sum())
    # the pairs of N points carry about N constraints: the std is rescaled from pairs to points
    std = max(second.std * math.sqrt(_effective_count(weights[pair_kept][second.inliers]) / max(count, 1)), FLOOR / 2)
    return PointYaw(YawMeasurement(second.offset, std, count, count / n, "points"), inliers, second.slope)


def _effective_count(weights: NDArray) -> float:
    return float(weights.sum() ** 2 / max(float((weights**2).sum()), 1e-300))


def _pair_fit(
    angles: NDArray, mid: NDArray, weights: NDArray, tilt: float | None, min_count: int, points: int
) -> RobustPlane | None:
    """The robust plane of the pair angles over their midpoints (slope prior ``tilt`` rad / px), or a
    robust constant without one; the pairs of ``points`` points carry about that many constraints."""
    if tilt is not None:
        scale = max(angles.size / max(2 * points, 1), 1.0)  # N points: about 2 N coordinates
        return robust_plane(angles, mid, weights, floor=FLOOR, min_count=min_count, slope_sigma=tilt, noise_scale=scale)
    mean = robust_mean(angles, weights, floor=FLOOR, min_count=min_count)
    if mean is None:
        return None
    return RobustPlane(mean.value, np.zeros(2), mean.std, mean.spread, mean.inliers)


@dataclass(frozen=True)
class FusedYaw:
    """The fused increment: yaw and std (rad), the sources used, and whether points and lines agreed."""

    yaw: float
    std: float
    source: str
    agree: bool
    count: int
    inlier_ratio: float


def fuse(points: YawMeasurement | None, lines: YawMeasurement | None, gate: float = 3.0) -> FusedYaw | None:
    """Application fusion of the point and line increments (Liu et al., section 3.4.1).

    The inverse-variance mean when the two agree within ``gate`` combined sigmas; otherwise
    the better-supported one (inliers x inlier ratio), marked as a conflict.

    Parameters
    ----------
    points, lines : YawMeasurement or None
        The two measurements (rad); either may be missing.
    gate : float, optional
        Agreement threshold in combined standard deviations.

    Returns
    -------
    FusedYaw or None
        ``None`` when both are missing.

    Examples
    --------
    >>> p = YawMeasurement(0.010, 0.001, 10, 1.0, "points")
    >>> f = fuse(p, YawMeasurement(0.012, 0.001, 4, 1.0, "lines"))
    >>> round(f.yaw, 9), f.source, f.agree
    (0.011, 'points+lines', True)
    >>> fuse(p, YawMeasurement(0.05, 0.001, 4, 1.0, "lines")).source
    'points'
    """
    present = [m for m in (points, lines) if m is not None]
    if not present:
        return None
    if len(present) == 1:
        m = present[0]
        return FusedYaw(m.yaw, m.std, m.source, True, m.count, m.inlier_ratio)
    assert points is not None and lines is not None
    sigma = math.hypot(points.std, lines.std)
    count = points.count + lines.count
    ratio = (points.inlier_ratio * points.count + lines.inlier_ratio * lines.count) / max(count, 1)
    if abs(points.yaw - lines.yaw) <= gate * sigma + FLOOR:
        wp, wl = 1.0 / points.std**2, 1.0 / lines.std**2
        yaw = (wp * points.yaw + wl * lines.yaw) / (wp + wl)
        return FusedYaw(yaw, math.sqrt(1.0 / (wp + wl)), "points+lines", True, count, ratio)
    best = max((points, lines), key=lambda m: m.count * m.inlier_ratio)
    return FusedYaw(best.yaw, best.std, best.source, False, best.count, best.inlier_ratio)


REFERENCE_STD = math.radians(0.5)  # an increment this uncertain scores exp(-1/2) on precision
SUPPORT_SCALE = 8.0  # inliers for 1 - 1/e of the full evidence


def precision_score(std: float, reference_std: float = REFERENCE_STD) -> float:
    """``exp(-1/2 (std / reference)^2)``: 1 for a precise increment, 0 for a vague one.

    Parameters
    ----------
    std : float
        Standard deviation of the increment (rad).
    reference_std : float, optional
        The std (rad) that scores ``exp(-1/2)``.

    Returns
    -------
    float
        Score in ``(0, 1]``.

    Examples
    --------
    >>> precision_score(0.0), round(precision_score(REFERENCE_STD), 6)
    (1.0, 0.606531)
    """
    return math.exp(-0.5 * (std / reference_std) ** 2)


def evidence_confidence(count: float, inlier_ratio: float, std: float) -> float:
    """A [0, 1] score shared by the methods: evidence x agreement x precision.

    ``(1 - exp(-count / 8)) * inlier_ratio * precision_score(std)``.

    Parameters
    ----------
    count : float
        Number of inliers.
    inlier_ratio : float
        Share of inliers, in ``[0, 1]``.
    std : float
        Standard deviation of the increment (rad).

    Returns
    -------
    float
        Confidence in ``[0, 1]``.

    Examples
    --------
    >>> round(evidence_confidence(8, 1.0, 0.0), 6)  # 1 - exp(-1)
    0.632121
    """
    return float((1.0 - math.exp(-count / SUPPORT_SCALE)) * inlier_ratio * precision_score(std))


def confidence(fused: FusedYaw) -> float:
    """:func:`evidence_confidence` of the fused increment, halved on a point/line conflict."""
    return evidence_confidence(fused.count, fused.inlier_ratio, fused.std) * (1.0 if fused.agree else 0.5)
