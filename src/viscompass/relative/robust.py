"""Robust filtering of yaw-increment samples (Liu et al. 2022, section 3.4.1).

Increments from many vectors are noisy and some are wrong (mismatches, moving vehicles, cloud
shadow edges). They are filtered by the median and the median absolute deviation (MAD), then
averaged with their precision weights. The paper leaves its filter open; a MAD rule is used here
because it needs no tuning to the noise level and tolerates up to half the samples being outliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..geometry import MAD_TO_SIGMA


@dataclass(frozen=True)
class RobustMean:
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

    @property
    def count(self) -> int:
        return int(self.inliers.sum())

    @property
    def inlier_ratio(self) -> float:
        return float(self.inliers.mean()) if self.inliers.size else 0.0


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
