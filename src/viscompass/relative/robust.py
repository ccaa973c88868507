"""Robust filtering of yaw-increment samples (Liu et al. 2022, section 3.4.1).

Increments from many vectors are noisy and some are wrong (mismatches, moving vehicles, cloud
shadow edges). They are filtered by the median and the median absolute deviation (MAD), then
averaged with their precision weights. The paper leaves its filter open; a MAD rule is used here
because it needs no tuning to the noise level and tolerates up to half the samples being outliers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..geometry import MAD_TO_SIGMA


class _Inliers:
    """``count`` and ``inlier_ratio`` of a fit's ``inliers`` mask."""

    inliers: NDArray[np.bool_]

    @property
    def count(self) -> int:
        return int(self.inliers.sum())

    @property
    def inlier_ratio(self) -> float:
        return float(self.inliers.mean()) if self.inliers.size else 0.0


@dataclass(frozen=True)
class RobustMean(_Inliers):
    """A robust weighted mean of small angles (rad).

    Attributes
    ----------
    value : the weighted mean of the inliers.
    std : standard deviation of that mean (inlier spread / sqrt of the effective sample count).
    spread : robust standard deviation of a single sample.
    inliers : (N,) bool, the samples kept.
    """

    value: float
    std: float
    spread: float
    inliers: NDArray[np.bool_]


def weighted_median(values: NDArray, weights: NDArray) -> float:
    """The value where the cumulative weight reaches half the total.

    Parameters
    ----------
    values : ndarray of float
        Samples, shape (N,), N >= 1.
    weights : ndarray of float
        Non-negative weights, shape (N,), positive total.

    Returns
    -------
    float
        The weighted (lower) median.

    Examples
    --------
    >>> weighted_median(np.array([1.0, 2.0, 3.0]), np.array([1.0, 1.0, 1.0]))
    2.0
    >>> weighted_median(np.array([1.0, 2.0, 3.0]), np.array([1.0, 1.0, 5.0]))
    3.0
    """
    order = np.argsort(values)
    cum = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cum, 0.5 * cum[-1])])


def robust_mean(
    values: NDArray, weights: NDArray | None = None, *, k: float = 3.0, floor: float = 1e-4, min_count: int = 2
) -> RobustMean | None:
    """Median/MAD inlier selection, then the weighted mean of the inliers.

    The filtering step of Liu et al., section 3.1.2 step (6) ("filter and fuse"), with a rule
    the paper leaves open. Samples farther than ``k`` robust sigmas (``1.4826 * MAD``, at least
    ``floor``) from the weighted median are outliers; two passes, the second around the first
    pass's mean.

    Parameters
    ----------
    values : ndarray of float
        Samples (rad, small angles, no wrapping), flattened to (N,).
    weights : ndarray of float, optional
        Non-negative precision weights, shape (N,) (default: all 1).
    k : float, optional
        Inlier threshold in robust sigmas.
    floor : float, optional
        Smallest robust sigma and sample spread (rad).
    min_count : int, optional
        Fewest samples, and fewest inliers, for an answer.

    Returns
    -------
    RobustMean or None
        Mean (rad), its standard deviation (sample spread over the square root of the
        effective sample count), the spread and the inlier mask; ``None`` when fewer than
        ``min_count`` samples remain.

    Examples
    --------
    >>> r = robust_mean(np.array([0.010, 0.011, 0.009, 0.010, 0.5]))
    >>> round(r.value, 9), r.inliers.tolist()
    (0.01, [True, True, True, True, False])
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    w = np.ones_like(v) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    if v.size < min_count:
        return None
    centre = weighted_median(v, w)
    keep = np.ones(v.size, dtype=bool)
    spread = floor
    for _ in range(2):
        residual = np.abs(v - centre)
        spread = max(MAD_TO_SIGMA * float(np.median(residual[keep])), floor)
        keep = residual <= k * spread
        if keep.sum() < min_count:
            return None
        centre = float(np.average(v[keep], weights=w[keep]))
    wk = w[keep]
    n_eff = float(wk.sum() ** 2 / max(float((wk**2).sum()), 1e-300))
    sample_std = float(np.sqrt(np.average((v[keep] - centre) ** 2, weights=wk)))
    sample_std = max(sample_std, floor)
    return RobustMean(value=centre, std=sample_std / np.sqrt(n_eff), spread=sample_std, inliers=keep)


@dataclass(frozen=True)
class RobustPlane(_Inliers):
    """A robust weighted fit ``value ~ offset + slope . position`` of small angles (rad).

    Attributes
    ----------
    offset : the fitted value at position 0 (rad).
    slope : (2,) change per pixel of x and y (rad / px).
    std : standard deviation of ``offset`` (the sample spread over the root of the effective sample
        count, inflated by how far position 0 lies from the weighted centroid of the samples).
    spread : robust standard deviation of a single sample's residual.
    inliers : (N,) bool, the samples kept.
    slope_std : standard deviation of each slope component (the posterior one under a prior).
    """

    offset: float
    slope: NDArray[np.float64]
    std: float
    spread: float
    inliers: NDArray[np.bool_]
    slope_std: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))

    def at(self, positions: NDArray) -> NDArray[np.float64]:
        """The fitted value at ``positions`` (reshaped to (N, 2), pixels from the origin)."""
        return self.offset + np.asarray(positions, dtype=np.float64).reshape(-1, 2) @ self.slope


def robust_plane(
    values: NDArray,
    positions: NDArray,
    weights: NDArray | None = None,
    *,
    k: float = 3.0,
    floor: float = 1e-4,
    min_count: int = 3,
    slope_sigma: float | NDArray | None = None,
    noise_scale: float = 1.0,
) -> RobustPlane | None:
    """Median/MAD inlier selection around a weighted least-squares plane, refitted on the inliers.

    The filtering of Liu et al., section 3.1.2 step (6), generalised from a constant to a
    first-order field: a tilt of the camera between two frames adds a rotation to the image that
    grows linearly across it (see :func:`viscompass.relative.increments.point_yaw`), so samples
    from different parts of the image disagree by more than their noise and a constant's MAD
    filter would discard the ones far from the middle. Three passes: the inliers around the
    weighted median, then twice a weighted plane fitted to the inliers and the inliers chosen
    again from its residuals.

    Parameters
    ----------
    values : ndarray of float
        Samples (rad, small angles), flattened to (N,).
    positions : ndarray of float
        Where each sample was taken, pixels from the point the offset is wanted at, (N, 2); or
        any other (N, m) regressors, the slope then being (m,).
    weights : ndarray of float, optional
        Non-negative precision weights, shape (N,) (default: all 1).
    k : float, optional
        Inlier threshold in robust sigmas.
    floor : float, optional
        Smallest robust sigma and sample spread (rad).
    min_count : int, optional
        Fewest samples, and fewest inliers, for an answer.
    slope_sigma : float or ndarray of float, optional
        Prior standard deviation of each slope component (rad / px; or one per column, (m,)): the fit is then the
        maximum a posteriori one (ridge regression), and few or clustered samples, which cannot
        tell a slope from noise, give nearly the robust constant instead of a wild extrapolation.
        ``None``: no prior.
    noise_scale : float, optional
        How many samples share one sample's worth of independent noise (the pairs of N points
        carry about N constraints): scales the noise variance the prior is weighed against.

    Returns
    -------
    RobustPlane or None
        ``None`` when fewer than ``min_count`` samples remain or (without a prior) the positions do
        not determine a plane.

    Examples
    --------
    >>> xy = np.array([[-100.0, 0.0], [100.0, 0.0], [0.0, -80.0], [0.0, 80.0], [50.0, 50.0], [-40.0, 60.0]])
    >>> v = 0.01 + 1e-5 * xy[:, 0]
    >>> v[4] = 0.5  # an outlier
    >>> p = robust_plane(v, xy)
    >>> round(p.offset, 9), (p.slope.round(9) + 0.0).tolist(), p.inliers.tolist()
    (0.01, [1e-05, 0.0], [True, True, True, True, False, True])
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    w = np.ones_like(v) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    if v.size < min_count:
        return None
    xy = np.asarray(positions, dtype=np.float64).reshape(v.size, -1)
    residual = np.abs(v - weighted_median(v, w))
    spread = max(MAD_TO_SIGMA * float(np.median(residual)), floor)
    keep = residual <= k * spread
    design = np.column_stack([np.ones_like(v), xy])

    sigma = None if slope_sigma is None else np.broadcast_to(np.asarray(slope_sigma, dtype=np.float64), (xy.shape[1],))

    def ridge() -> NDArray[np.float64]:  # noise variance per unit weight over the prior variance of each slope
        zero = np.zeros(xy.shape[1])
        return zero if sigma is None else noise_scale * spread**2 * float(w[keep].mean()) / sigma**2

    for _ in range(2):
        solved = _weighted_plane(design, v, w, keep, ridge())
        if solved is None:
            return None
        residual = np.abs(v - design @ solved[0])
        spread = max(MAD_TO_SIGMA * float(np.median(residual[keep])), floor)
        keep = residual <= k * spread
        if keep.sum() < min_count:
            return None
    solved = _weighted_plane(design, v, w, keep, ridge())
    if solved is None:
        return None
    coef, normal = solved
    wk = w[keep]
    sample_std = max(float(np.sqrt(np.average((v[keep] - design[keep] @ coef) ** 2, weights=wk))), floor)
    # variance of the offset relative to that of a plain weighted mean: the extrapolation factor
    inflation = float(np.linalg.inv(normal)[0, 0] * wk.sum())
    n_eff = float(wk.sum() ** 2 / max(float((wk**2).sum()), 1e-300))
    std = sample_std * math.sqrt(max(inflation, 1.0) / n_eff)
    # the noise variance per unit weight, as the ridge weighs it, times the inverse normal matrix
    slope_var = noise_scale * sample_std**2 * float(wk.mean()) * np.diag(np.linalg.inv(normal))[1:]
    return RobustPlane(float(coef[0]), coef[1:].copy(), std, sample_std, keep, np.sqrt(slope_var))


def _weighted_plane(
    design: NDArray, values: NDArray, weights: NDArray, keep: NDArray[np.bool_], ridge: NDArray | float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Weighted (ridge) least squares on the kept rows: coefficients and the normal matrix, or ``None`` if degenerate."""
    wd = design * np.where(keep, weights, 0.0)[:, None]
    normal = wd.T @ design
    if not np.isfinite(normal).all() or normal[0, 0] <= 0:
        return None
    normal[1:, 1:] += np.diag(np.broadcast_to(ridge, (design.shape[1] - 1,)))
    scatter = normal[1:, 1:] - np.outer(normal[0, 1:], normal[0, 1:]) / normal[0, 0]  # of the positions about their centroid
    extent = np.linalg.eigvalsh(scatter)
    if extent[0] <= 1e-9 * extent[-1]:
        return None  # collinear (or coincident) positions and no prior: no plane
    return np.linalg.solve(normal, wd.T @ values), normal
