"""Heading and position from matched landmarks of a multi-position map (the parallax fix).

Matches whose map feature belongs to a triangulated landmark give robot-frame bearings to known
field points; :func:`planar.ransac_pose` solves the planar pose, then the refinement is
repeated with each bearing's sigma widened by its landmark's position uncertainty seen from the
solved position (``sigma_i^2 = sigma_b^2 + n_i^T C_i n_i / r_i^2``).

A pose outside the area the map covers is refused (a mirror image of the configuration, or a
fit to wrong matches): by default the bounding box of the map's landmarks, or the ``area``
the caller gives (the compass: around the recording positions). The covariance is scaled by
the a-posteriori variance factor (the inliers' chi-square per degree of freedom, when above 1):
bearings that disagree more than their sigmas allow (camera tilt, parallax of badly
triangulated points) give a wider heading std instead of a confident wrong one.

Confidence: the inliers beyond a minimal set are the evidence (a minimal set explains itself
and verifies nothing), and the heading's standard deviation is the geometry: a near-degenerate
configuration (landmarks in a narrow cone, or on the danger circle) has a large one, so it
gets a low confidence instead of a confident wrong answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .estimators import DEFAULT_STD_FLOOR
from .feature_map import LandmarkTable
from .planar import DegenerateGeometry, Pose, predicted_bearings, ransac_pose, refine_pose

BEARING_SIGMA = math.radians(0.5)
INLIER_THRESHOLD = math.radians(2.0)
EVIDENCE_SCALE = 3.0  # verifying inliers
GEOMETRY_SCALE = math.radians(3.0)  # heading std at which the geometry factor is 1/e
#: The map's landmarks were triangulated assuming a bearing error of 0.5 degree (the default of
#: :func:`planar.triangulate`); the map's bearings carry the same model error as a view's
#: (camera model, the recording camera's tilt: :data:`DEFAULT_STD_FLOOR`, 1 degree), so their
#: covariances are widened by the squared ratio when a pose is solved.
LANDMARK_COV_SCALE = (DEFAULT_STD_FLOOR / math.radians(0.5)) ** 2
#: Inliers from which a pose outvotes disagreeing bearing votes whatever their confidence: the
#: votes of a view away from the recording positions are biased by parallax, the pose is not.
VERIFIED_INLIERS = 7


@dataclass(frozen=True)
class PoseAnswer:
    """A solved pose, its confidence in ``[0, 1]`` and the number of distinct landmarks matched."""

    pose: Pose
    confidence: float
    landmarks_matched: int


def solve_pose(
    table: LandmarkTable,
    map_rows: NDArray[np.intp],
    bearings: NDArray[np.float64],
    *,
    prior: tuple[float, float, float] | None = None,
    area: tuple[tuple[float, float], tuple[float, float]] | None = None,
) -> PoseAnswer | None:
    """Pose from matches (map feature rows and their robot-frame bearings), or ``None``.

    Several image features matched to one landmark count once (the first is kept).
    ``confidence = (1 - exp(-extra / 3)) * exp(-(heading_std / 3 deg)^2)`` with ``extra`` the
    inliers beyond a minimal set (3, or 2 with a prior).

    Parameters
    ----------
    table : LandmarkTable
        The map's landmarks (positions in metres, covariances in m^2).
    map_rows : ndarray of intp
        Map feature row of each match, shape (N,).
    bearings : ndarray of float64
        Robot-frame bearing of each match's image feature (rad, CCW), shape (N,).
    prior : (float, float, float), optional
        ``(x, y, sigma)`` position prior (metres).
    area : ((float, float), (float, float)), optional
        ``((x_lo, y_lo), (x_hi, y_hi))`` where a pose may lie (metres; default: the
        landmarks' bounding box).

    Returns
    -------
    PoseAnswer or None
        The pose (heading in ``[0, 2*pi)`` rad) with its covariance scaled by the a-posteriori
        variance factor, a confidence in ``[0, 1]`` and the number of distinct landmarks
        matched; ``None`` with too few landmarks (a minimal set plus one), no consistent pose,
        or a pose outside ``area``.

    Examples
    --------
    >>> from .planar import predicted_bearings
    >>> xy = np.array([[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [1.0, -2.0], [-1.0, -3.0]])
    >>> table = LandmarkTable(
    ...     np.arange(5, dtype=np.int32), xy, np.tile([1e-4, 0.0, 1e-4], (5, 1)), np.full(5, 2, np.int32)
    ... )
    >>> answer = solve_pose(table, np.arange(5), predicted_bearings(xy, 0.5, 0.25, 0.3))
    >>> round(answer.pose.x, 6), round(answer.pose.y, 6), round(answer.pose.heading, 6)
    (0.5, 0.25, 0.3)
    >>> answer.landmarks_matched, round(answer.confidence, 3)
    (5, 0.415)
    """
    lo, hi = (table.xy.min(axis=0), table.xy.max(axis=0)) if area is None else (np.asarray(area[0]), np.asarray(area[1]))

    def inside(x: float, y: float) -> bool:
        return bool(lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1])

    ids = table.ids[map_rows]
    on_landmark = np.flatnonzero(ids >= 0)
    if on_landmark.size == 0:
        return None
    _, first = np.unique(ids[on_landmark], return_index=True)
    pick = on_landmark[np.sort(first)]
    lm_ids = ids[pick]
    xy = table.xy[lm_ids]
    b = bearings[pick]
    minimal = 2 if prior is not None else 3
    if b.size < minimal + 1:  # a minimal set alone verifies nothing
        return None
    pose = ransac_pose(xy, b, np.full(b.size, BEARING_SIGMA), threshold=INLIER_THRESHOLD, prior=prior)
    if pose is None or int(pose.inliers.sum()) < minimal + 1 or not inside(pose.x, pose.y):
        return None
    inl = pose.inliers
    sigmas = _bearing_sigmas(xy[inl], table.cov[lm_ids[inl]], pose.x, pose.y)
    try:
        (x, y, h), cov = refine_pose(xy[inl], b[inl], (pose.x, pose.y, pose.heading), sigmas, prior=prior)
    except DegenerateGeometry:
        return None
    res = np.abs(predicted_bearings(xy, x, y, h) - b)
    res = np.minimum(res, 2 * math.pi - res)
    inliers = res < INLIER_THRESHOLD
    if not inside(x, y):
        return None
    dof = int(inl.sum()) - 3 + (2 if prior is not None else 0)
    everyone = res / _bearing_sigmas(xy, table.cov[lm_ids], x, y)
    refined = Pose(x, y, h, honest_covariance(cov, res[inl] / sigmas, dof, everyone), inliers)
    extra = int(inliers.sum()) - minimal
    confidence = (1.0 - math.exp(-extra / EVIDENCE_SCALE)) * math.exp(-((refined.heading_std / GEOMETRY_SCALE) ** 2))
    return PoseAnswer(refined, float(confidence), int(b.size))


#: Two-sided 95% quantiles of Student's t for 1..10 degrees of freedom (beyond: the normal's 1.96 + 2.5/dof).
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228)


def small_sample_factor(dof: int) -> float:
    """How much wider a 95% interval is when the scale is estimated from ``dof`` residuals:
    ``t_0.975(dof) / 1.96`` (Student's t), capped at 4 for no or one degree of freedom.

    Examples
    --------
    >>> round(small_sample_factor(2), 3), round(small_sample_factor(40), 3)
    (2.195, 1.032)
    """
    if dof <= 1:
        return 4.0
    t = _T975[dof - 1] if dof <= len(_T975) else 1.96 + 2.5 / dof
    return min(4.0, t / 1.96)


def honest_covariance(
    cov: NDArray[np.float64], normalised: NDArray[np.float64], dof: int, matched: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """The pose covariance made to cover the real error, not only the assumed bearing noise.

    1. *Scale*: the a-posteriori variance factor, the larger of the chi-square per degree of
       freedom and a robust one, ``(1.4826 MAD)^2`` of the normalised residuals of *all*
       matched landmarks (the inlier threshold truncates the inliers' residuals, so they alone
       understate a noise as wide as the threshold; the MAD ignores up to half as outliers),
       never below 1 (Hartley & Zisserman, *Multiple View
       Geometry*, 2nd ed., section 5.2.3: the covariance of an estimate scales with the
       estimated noise).
    2. *Few inliers*: with the scale estimated from ``dof`` residuals, the interval widens by
       Student's t (:func:`small_sample_factor`), squared here.
    3. *Model error*: the heading variance gains the floor the bearing votes have
       (:data:`~viscompass.absolute.estimators.DEFAULT_STD_FLOOR`): camera-model error and the
       camera's unknown tilt shift every bearing alike, so they do not average away.

    Narrow cones of bearings and far landmarks need no extra term: the Jacobian's normal matrix
    already grows the covariance there.

    Parameters
    ----------
    cov : ndarray of float64
        Covariance of ``(x, y, heading)`` from the normal matrix, shape (3, 3).
    normalised : ndarray of float64
        The inliers' residuals divided by their sigmas, shape (K,).
    dof : int
        Degrees of freedom (inliers minus unknowns, plus the prior's two).
    matched : ndarray of float64, optional
        The normalised residuals of every matched landmark, shape (M,), for the MAD (default:
        ``normalised``).

    Returns
    -------
    ndarray of float64
        Shape (3, 3).
    """
    r = np.abs(np.asarray(normalised, dtype=np.float64))
    everyone = r if matched is None else np.abs(np.asarray(matched, dtype=np.float64))
    factor = 1.0
    if dof > 0 and r.size:
        chi2 = float(np.sum(r * r)) / dof
        robust = (1.4826 * float(np.median(everyone))) ** 2
        factor = max(1.0, chi2, robust)
    out = cov * factor * small_sample_factor(dof) ** 2
    out[2, 2] += DEFAULT_STD_FLOOR**2
    return out


def _bearing_sigmas(xy: NDArray[np.float64], cov: NDArray[np.float64], x: float, y: float) -> NDArray[np.float64]:
    d = xy - np.array([x, y])
    r2 = np.maximum(np.sum(d * d, axis=1), 1e-6)
    n = np.column_stack([-d[:, 1], d[:, 0]]) / np.sqrt(r2)[:, None]
    sideways = n[:, 0] ** 2 * cov[:, 0] + 2 * n[:, 0] * n[:, 1] * cov[:, 1] + n[:, 1] ** 2 * cov[:, 2]
    return np.sqrt(BEARING_SIGMA**2 + LANDMARK_COV_SCALE * sideways / r2)
