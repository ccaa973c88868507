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
TILT = math.radians(3.0)  # prior std of a frame's own pitch or roll (from looking straight down)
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
class Tilt:
    """A frame's own tilt as the projective term ``t`` (1 / px) of its view of the ground, and its std.

    A camera pitched and rolled by ``delta`` from looking straight down maps the level view ``r``
    (pixels from the principal point) to ``r + (t . r) r`` to second order, plus a shift, with
    ``|t| = delta / f`` (the third row of ``K R K^-1``). ``t`` needs no focal length to be
    estimated or used: :func:`tilt_rotation` is linear in it.
    """

    mean: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    std: NDArray[np.float64] | None = None  # (2,), None: the prior of a level frame (:func:`level_tilt_std`)


@dataclass(frozen=True)
class PointYaw:
    """The point-pair measurement, which global keypoints survived marginalisation, and the tilts.

    ``tilt`` is the current frame's own tilt and ``key_tilt`` the keyframe's, as fitted with the
    yaw (:func:`point_yaw`); ``None`` when no centre was given or too few points fit them.
    """

    measurement: YawMeasurement
    point_inliers: NDArray[np.bool_]
    tilt: Tilt | None = None
    key_tilt: Tilt | None = None


FOCAL_GUESS = 0.7  # focal length over image width (a 70-degree lens), where one is needed


def level_tilt_std(width: float) -> float:
    """Prior std of a tilt component (1 / px): :data:`TILT` over ``f``, ``f`` guessed as :data:`FOCAL_GUESS` of the width."""
    return TILT / (FOCAL_GUESS * width)


def tilt_rotation(tilt: NDArray, positions: NDArray, directions: NDArray) -> NDArray[np.float64]:
    """How much a frame's own tilt ``t`` (:class:`Tilt`) turns a short vector of the ground (rad).

    The map ``r -> r + (t . r) r`` has the Jacobian ``r t^T + (t . r) I`` at ``r``; it turns a unit
    vector ``u`` by ``(n . r)(t . u)``, ``n`` being ``u`` turned by +90 degrees. For a pair of
    points or a segment the midpoint rule is exact (the map is quadratic). Averaged over all
    directions this is the rotation field ``(t_x y - t_y x) / 2`` of a pitch or roll.

    Parameters
    ----------
    tilt : ndarray of float
        ``t`` (1 / px), shape (2,); or (N, 2) per vector.
    positions : ndarray of float
        Midpoints, pixels from the principal point, (N, 2).
    directions : ndarray of float
        Vectors (any length), (N, 2).

    Returns
    -------
    ndarray of float
        The rotation of each vector (rad, image coordinates), (N,).

    Examples
    --------
    >>> tilt_rotation(np.array([1e-4, 0.0]), np.array([[0.0, 100.0]]), np.array([[1.0, 0.0]]))
    array([0.01])
    """
    return (tilt_regressors(positions, directions) * np.asarray(tilt, dtype=np.float64)).sum(axis=-1)


def tilt_regressors(positions: NDArray, directions: NDArray) -> NDArray[np.float64]:
    """``(n . r) u`` per vector (:func:`tilt_rotation`): the rotation is this dotted with ``t``, (N, 2)."""
    r = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(directions, dtype=np.float64).reshape(-1, 2)
    u = v / np.maximum(np.hypot(v[:, 0], v[:, 1]), 1e-12)[:, None]
    lever = u[:, 0] * r[:, 1] - u[:, 1] * r[:, 0]  # n . r with n = (-u_y, u_x)
    return lever[:, None] * u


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
    key_tilt: Tilt | None = None,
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
    A camera pitched or rolled from straight down sees the ground through ``r -> r + (t . r) r``
    about its principal point (:class:`Tilt`), which turns each pair vector by
    :func:`tilt_rotation`: zero at the principal point, but 0.2 degrees at 150 px for 3 degrees of
    tilt at ``f = 700`` px, and different for vectors of different directions. So when the
    features sit on one side of the image their mean is biased. With ``centre`` (the principal
    point, pixels; the same in both frames) each included angle is fitted as
    ``yaw + tilt_rotation(t, current pair) - tilt_rotation(t_k, keyframe pair)``: ``t`` the
    frame's own tilt, ``t_k`` the keyframe's, and ``yaw`` the turn between the two principal
    points, which needs no focal length (the calibration-free property of the method stays).
    The two tilts are told apart where the frame moved or turned from the keyframe (a tilted view
    of moving ground shears, and a level one does not); ``key_tilt`` is the keyframe's as carried
    over from earlier frames (default: level, :func:`level_tilt_std`), and ``t`` has the prior of
    a level frame, which keeps a chain of carried tilts from drifting. A few clustered points
    cannot tell tilt from noise: below :data:`MIN_TILT_POINTS` points the constant model is used.

    Parameters
    ----------
    keyframe_points, current_points : ndarray of float
        Matched global keypoints in pixels (x right, y down), reshaped to (N, 2) each.
    min_length : float
        Shortest pair vector (pixels) to use.
    centre : tuple of float, optional
        The principal point (pixels) of both frames; ``None`` fits a constant (no tilt model).
    key_tilt : Tilt, optional
        The keyframe's own tilt (prior); default level.
    min_points : int, optional
        Fewest points, and fewest surviving points, for an answer.
    max_pairs : int, optional
        Largest number of pairs (a reproducible random subset beyond it).

    Returns
    -------
    PointYaw or None
        Yaw increment and standard deviation (rad), source ``"points"``, the mask of the
        points that survived and the fitted tilts.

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
    model = None
    if centre is not None and n >= MIN_TILT_POINTS:
        model = _TiltModel(k, c, i, j, np.asarray(centre, dtype=np.float64), key_tilt)
        angles = angles + model.key_term
    first = _pair_fit(angles, weights, model, None, min_points, n)
    if first is None:
        return None
    bad = np.bincount(i[~first.inliers], minlength=n) + np.bincount(j[~first.inliers], minlength=n)
    total = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    keep_point = (total > 0) & (bad <= 0.5 * total)
    if keep_point.sum() < min_points:
        return None
    pair_kept = keep_point[i] & keep_point[j]
    second = _pair_fit(angles, weights, model, pair_kept, min_points, int(keep_point.sum()))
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
    measurement = YawMeasurement(second.offset, std, count, count / n, "points")
    if model is None:
        return PointYaw(measurement, inliers)
    tilt, key = model.tilts(second)
    return PointYaw(measurement, inliers, tilt, key)


class _TiltModel:
    """The regressors of :func:`point_yaw`'s tilt fit: the frame's own tilt, and the keyframe's
    as a correction to its carried value (which is subtracted from the angles, ``key_term``)."""

    def __init__(
        self,
        k: NDArray,
        c: NDArray,
        i: NDArray,
        j: NDArray,
        centre: NDArray[np.float64],
        key_tilt: Tilt | None,
    ) -> None:
        width = 2.0 * (float(centre[0]) + 0.5)
        level = level_tilt_std(width)
        self.key = key_tilt if key_tilt is not None else Tilt()
        key_std = self.key.std if self.key.std is not None else np.full(2, level)
        own = tilt_regressors(0.5 * (c[i] + c[j]) - centre, c[j] - c[i])
        # a view tilted by t is also shifted by f^2 t (the constant part of K R K^-1), so the keyframe's
        # quadratic is centred there; f is guessed (FOCAL_GUESS). The frame's own shift is left out:
        # taken from the frame before, it made the development flights worse (0.055 against 0.043)
        shift = (FOCAL_GUESS * width) ** 2 * self.key.mean
        theirs = tilt_regressors(0.5 * (k[i] + k[j]) - centre - shift, k[j] - k[i])
        self.key_term = theirs @ self.key.mean  # the carried keyframe tilt's rotation, added back to the angles
        self.design = np.concatenate([own, -theirs], axis=1)
        self.sigma = np.concatenate([np.full(2, level), np.maximum(key_std, 1e-3 * level)])

    def tilts(self, fit: RobustPlane) -> tuple[Tilt, Tilt]:
        """The frame's and the keyframe's tilt from a fit over :attr:`design`."""
        return (
            Tilt(fit.slope[:2].copy(), fit.slope_std[:2].copy()),
            Tilt(self.key.mean + fit.slope[2:], fit.slope_std[2:].copy()),
        )


def _effective_count(weights: NDArray) -> float:
    return float(weights.sum() ** 2 / max(float((weights**2).sum()), 1e-300))


def _pair_fit(
    angles: NDArray, weights: NDArray, model: _TiltModel | None, rows: NDArray | None, min_count: int, points: int
) -> RobustPlane | None:
    """The robust fit of the pair angles (of ``rows``, default all) over the tilt ``model``, or a
    robust constant without one; the pairs of ``points`` points carry about that many constraints."""
    pick = slice(None) if rows is None else rows
    if model is not None:
        a = angles[pick]
        scale = max(a.size / max(2 * points, 1), 1.0)  # N points: about 2 N coordinates
        return robust_plane(
            a, model.design[pick], weights[pick], floor=FLOOR, min_count=min_count, slope_sigma=model.sigma, noise_scale=scale
        )
    mean = robust_mean(angles[pick], weights[pick], floor=FLOOR, min_count=min_count)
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
