"""Angles and circular statistics: the package's angle conventions live here.

Conventions: radians inside the library, counter-clockwise positive (REP 103); absolute
headings are reported in ``[0, 2*pi)`` from the field's +x axis, differences in ``[-pi, pi)``.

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
    """Wrap angles into ``[0, 2*pi)``.

    Parameters
    ----------
    angle : array_like of float
        Angles in radians, any shape.

    Returns
    -------
    ndarray of float64
        The angles modulo ``2*pi``, same shape (0-d for a scalar input).

    Examples
    --------
    >>> float(wrap_2pi(-math.pi / 2)) == 1.5 * math.pi
    True
    >>> wrap_2pi([0.0, 2 * math.pi, 7.0]).round(4).tolist()
    [0.0, 0.0, 0.7168]
    """
    a = np.asarray(angle, dtype=np.float64)
    wrapped = a - TWO_PI * np.floor(a / TWO_PI)  # several times faster than np.mod
    # Rounding can give exactly 2*pi (or a hair below 0) for inputs next to a multiple of 2*pi.
    return np.where((wrapped >= TWO_PI) | (wrapped < 0.0), 0.0, wrapped)


def wrap_pi(angle: ArrayLike) -> FloatArray:
    """Wrap angles into ``[-pi, pi)``.

    Parameters
    ----------
    angle : array_like of float
        Angles in radians, any shape.

    Returns
    -------
    ndarray of float64
        The angles wrapped to ``[-pi, pi)``, same shape; ``pi`` maps to ``-pi``.

    Examples
    --------
    >>> float(wrap_pi(1.5 * math.pi)) == -0.5 * math.pi
    True
    >>> float(wrap_pi(math.pi)) == -math.pi
    True
    """
    return wrap_2pi(np.asarray(angle, dtype=np.float64) + math.pi) - math.pi


def angle_diff(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Signed smallest difference ``a - b``.

    Parameters
    ----------
    a, b : array_like of float
        Angles in radians; broadcast against each other.

    Returns
    -------
    ndarray of float64
        ``wrap_pi(a - b)`` in ``[-pi, pi)``: positive when ``a`` is counter-clockwise of ``b``.

    Examples
    --------
    >>> round(math.degrees(float(angle_diff(math.radians(10), math.radians(350)))), 9)
    20.0
    """
    return wrap_pi(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))


def wrap_deg(angle_deg: ArrayLike) -> FloatArray:
    """Wrap angles in degrees into ``[0, 360)``.

    Parameters
    ----------
    angle_deg : array_like of float
        Angles in degrees, any shape.

    Returns
    -------
    ndarray of float64
        The angles modulo 360 degrees, same shape.

    Examples
    --------
    >>> wrap_deg([-90.0, 360.0]).tolist()
    [270.0, 0.0]
    """
    return np.degrees(wrap_2pi(np.radians(angle_deg)))


def resultant(angles: ArrayLike, weights: ArrayLike | None = None) -> tuple[float, float]:
    """Resultant (sum) of unit vectors, ``(C, S) = sum_i w_i (cos a_i, sin a_i)``.

    Mardia & Jupp, eq. 2.2.1; the seed compass's "sum of the directions as vectors"
    (Baumann et al., section 3.2).

    Parameters
    ----------
    angles : array_like of float
        Angles in radians, flattened to shape (N,).
    weights : array_like of float, optional
        Per-angle weights, same size as ``angles`` (default: all 1).

    Returns
    -------
    (float, float)
        ``C`` and ``S``, the x and y components of the resultant.

    Raises
    ------
    ValueError
        When ``weights`` and ``angles`` differ in shape.

    Examples
    --------
    >>> c, s = resultant([0.0, math.pi / 2])
    >>> round(c, 12), round(s, 12)
    (1.0, 1.0)
    """
    a = np.asarray(angles, dtype=np.float64).ravel()
    if weights is None:
        return float(np.cos(a).sum()), float(np.sin(a).sum())
    w = np.asarray(weights, dtype=np.float64).ravel()
    if w.shape != a.shape:
        raise ValueError(f"weights shape {w.shape} differs from angles shape {a.shape}")
    return float((w * np.cos(a)).sum()), float((w * np.sin(a)).sum())


def circular_mean(angles: ArrayLike, weights: ArrayLike | None = None) -> tuple[float | None, float]:
    """Mean direction and mean resultant length of angles.

    ``R = |sum w_i e^{i a_i}| / sum w_i`` (Mardia & Jupp, eq. 2.2.4): the seed compass's
    heading and normalised confidence before the feature-count factor (Baumann et al.,
    section 3.2).

    Parameters
    ----------
    angles : array_like of float
        Angles in radians, flattened to shape (N,).
    weights : array_like of float, optional
        Non-negative per-angle weights, same size as ``angles`` (default: all 1).

    Returns
    -------
    mean : float or None
        Mean direction in ``[0, 2*pi)`` rad; ``None`` when undefined (no angles, zero total
        weight, or a resultant of zero length).
    R : float
        Mean resultant length in ``[0, 1]`` (0 when the mean is undefined).

    Examples
    --------
    >>> mean, r = circular_mean([math.radians(350), math.radians(10)])
    >>> round(math.degrees(mean), 9) % 360, round(r, 6)
    (0.0, 0.984808)
    >>> circular_mean([0.0, math.pi])
    (None, 0.0)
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
    """Circular standard deviation ``sqrt(-2 ln R)`` (Mardia & Jupp, eq. 2.3.11).

    Parameters
    ----------
    mean_resultant_length : float
        ``R`` in ``[0, 1]`` (values above 1 are clipped).

    Returns
    -------
    float
        Standard deviation in radians; ``inf`` for ``R <= 0``, 0 for ``R = 1``.

    Examples
    --------
    >>> circular_std(1.0), circular_std(0.0)
    (0.0, inf)
    >>> round(circular_std(math.exp(-0.5)), 12)
    1.0
    """
    if mean_resultant_length <= 0.0:
        return math.inf
    return math.sqrt(max(0.0, -2.0 * math.log(min(1.0, mean_resultant_length))))


def normal_cdf(x: float) -> float:
    """Standard normal cumulative distribution function ``Phi(x)``.

    Examples
    --------
    >>> normal_cdf(0.0)
    0.5
    """
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def probability_within(mean: float, std: float, center: float, half_width: float) -> float:
    """Probability that a wrapped-normal angle lies within ``center +- half_width``.

    Sums the normal over five windings, so it is exact for any ``std`` that matters here
    (a few degrees up to ~90 degrees); for ``std > pi`` or a non-finite ``std`` it returns the
    uniform limit ``2*half_width/(2*pi)``.

    Parameters
    ----------
    mean : float
        Mean of the wrapped normal (rad).
    std : float
        Its standard deviation (rad).
    center : float
        Centre of the window (rad).
    half_width : float
        Half-width of the window (rad), in ``[0, pi]``.

    Returns
    -------
    float
        Probability in ``[0, 1]``.

    Examples
    --------
    >>> round(probability_within(0.0, 1.0, 0.0, 1.0), 4)  # +- one sigma
    0.6827
    >>> probability_within(0.0, math.inf, 0.0, math.pi / 2)
    0.5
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
