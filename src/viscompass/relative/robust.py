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
    """The value where the cumulative weight reaches half the total."""
    order = np.argsort(values)
    cum = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cum, 0.5 * cum[-1])])


def robust_mean(
    values: NDArray, weights: NDArray | None = None, *, k: float = 3.0, floor: float = 1e-4, min_count: int = 2
) -> RobustMean | None:
    """Median/MAD inlier selection, then the weighted mean of the inliers.

    Samples farther than ``k`` robust sigmas (at least ``floor`` rad) from the weighted median
    are outliers; two passes, the second around the first pass's mean. ``None`` when fewer than
    ``min_count`` samples remain.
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
