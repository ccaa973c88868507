"""Angles and circular statistics: the package's angle conventions live here.

Conventions (``DESIGN.md`` section 2): radians inside the library, counter-clockwise positive
(REP 103); absolute headings are reported in ``[0, 2*pi)``, differences in ``[-pi, pi)``.

References
----------
K. V. Mardia and P. E. Jupp, *Directional Statistics*, Wiley 2000, sections 2.2-2.3
(mean direction, mean resultant length, circular standard deviation).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

TWO_PI = 2.0 * math.pi
#: The median absolute deviation of a normal distribution times this is its standard deviation.
MAD_TO_SIGMA = 1.4826

FloatArray = NDArray[np.float64]


def wrap_2pi(angle: ArrayLike) -> FloatArray:
    """Wrap angles (rad) into ``[0, 2*pi)``."""
    a = np.asarray(angle, dtype=np.float64)
    wrapped = a - TWO_PI * np.floor(a / TWO_PI)  # several times faster than np.mod
    # Rounding can give exactly 2*pi (or a hair below 0) for inputs next to a multiple of 2*pi.
    return np.where((wrapped >= TWO_PI) | (wrapped < 0.0), 0.0, wrapped)


def wrap_pi(angle: ArrayLike) -> FloatArray:
    """Wrap angles (rad) into ``[-pi, pi)``."""
    return wrap_2pi(np.asarray(angle, dtype=np.float64) + math.pi) - math.pi


def angle_diff(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Signed smallest difference ``a - b`` (rad) in ``[-pi, pi)``."""
    return wrap_pi(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))


def wrap_deg(angle_deg: ArrayLike) -> FloatArray:
    """Wrap angles in degrees into ``[0, 360)``."""
    return np.degrees(wrap_2pi(np.radians(angle_deg)))


def resultant(angles: ArrayLike, weights: ArrayLike | None = None) -> tuple[float, float]:
    """Sum of unit vectors ``(C, S) = sum_i w_i (cos a_i, sin a_i)`` (Mardia & Jupp eq. 2.2.1)."""
    a = np.asarray(angles, dtype=np.float64).ravel()
    if weights is None:
        return float(np.cos(a).sum()), float(np.sin(a).sum())
    w = np.asarray(weights, dtype=np.float64).ravel()
    if w.shape != a.shape:
        raise ValueError(f"weights shape {w.shape} differs from angles shape {a.shape}")
    return float((w * np.cos(a)).sum()), float((w * np.sin(a)).sum())


def circular_mean(angles: ArrayLike, weights: ArrayLike | None = None) -> tuple[float | None, float]:
    """Mean direction in ``[0, 2*pi)`` and mean resultant length ``R`` in ``[0, 1]``.

    ``R = |sum w_i e^{i a_i}| / sum w_i`` (Mardia & Jupp eq. 2.2.4). The mean direction is
    ``None`` when it is undefined (no angles, zero total weight, or a resultant of zero length).
    """
    a = np.asarray(angles, dtype=np.float64).ravel()
    w = np.ones_like(a) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    total = float(w.sum())
    if a.size == 0 or total <= 0.0:
        return None, 0.0
    c, s = resultant(a, w)
    length = math.hypot(c, s)
    if length <= 1e-12 * total:
        return None, 0.0
    return float(wrap_2pi(math.atan2(s, c))), min(1.0, length / total)


def circular_std(mean_resultant_length: float) -> float:
    """Circular standard deviation ``sqrt(-2 ln R)`` (rad), Mardia & Jupp eq. 2.3.11."""
    if mean_resultant_length <= 0.0:
        return math.inf
    return math.sqrt(max(0.0, -2.0 * math.log(min(1.0, mean_resultant_length))))


def normal_cdf(x: float) -> float:
    """Standard normal cumulative distribution function."""
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def probability_within(mean: float, std: float, center: float, half_width: float) -> float:
    """Probability that a wrapped-normal angle ``N(mean, std)`` lies within ``center +- half_width``.

    Sums the wrapped normal over the neighbouring windings, so it is exact for any ``std``
    that matters here (a few degrees up to ~90 degrees) and gives ``2*half_width/(2*pi)`` as
    ``std`` grows without bound. All arguments in radians.
    """
    if not math.isfinite(std) or std > math.pi:
        return min(1.0, 2.0 * half_width / TWO_PI)
    d = float(angle_diff(mean, center))
    std = max(std, 1e-9)
    total = 0.0
    for k in (-2, -1, 0, 1, 2):
        m = d + k * TWO_PI
        total += normal_cdf((half_width - m) / std) - normal_cdf((-half_width - m) / std)
    return min(1.0, max(0.0, total))
