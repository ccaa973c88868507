"""Measurement model of an absolute compass fix, with outlier components.

A fix ``z`` with confidence ``c`` (the compass's calibrated probability of being right) and
standard deviation ``sigma`` is, for a true heading ``h``::

    p(z | h) = c' WN(z; h, sigma^2) + (1 - c') [rho WN(z; h + pi, sigma^2) + (1 - rho) / (2 pi)]

with ``c' = min(c, c_max)`` (0.9 by default: one fix alone then moves the odds between the two
halves by at most ``c' / ((1 - c') rho) = 18``, so a single fix right after a fall leaves a flip
probability above 5% -- it takes two agreeing fixes to be sure). The second term is the outlier
model: on a symmetric field a wrong fix is most often the mirror image (``rho`` of the wrong ones, 180 degrees off), otherwise
anywhere. Capping the confidence keeps a single confident fix from ever being certain. Because
consecutive fixes of a robot looking at the same scene are not independent (the same confusing
view gives the same wrong answer again), the likelihood is tempered -- raised to
``kappa = min(1, dt / correlation_time + turned / correlation_turn)`` (2 s, 15 degrees by
default), so that the fixes of one view count about as much as one fix until the robot turns or
time passes. Measured on the walk benchmark: with 0.4 s and no turn term, a robot facing one
parallax-biased view for 6 s (compass 27 degrees off, low confidence) was pulled into the
mirrored half, because the mirror component explains a biased fix better than the uniform one.

The mirror component models the symmetric field Baumann et al. describe in section 4.2 (the
same features found in both goals). Angles are in radians, counter-clockwise (REP 103),
headings from the field's +x axis.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

TWO_PI = 2.0 * math.pi
#: exp(-x^2 / 2) is exactly 0.0 in float64 for x beyond 38.6 (with a margin for rounding)
_UNDERFLOW_SIGMAS = 40.0


def wrapped_normal(delta: NDArray, sigma: float, terms: int = 2) -> NDArray[np.float64]:
    """Wrapped normal density ``WN(delta; 0, sigma^2)``, summed over ``2*terms+1`` windings.

    Parameters
    ----------
    delta : ndarray of float
        Angle differences (rad), any shape; wrapped to ``[-pi, pi)`` first.
    sigma : float
        Standard deviation (rad, > 0).
    terms : int, optional
        Windings summed on each side.

    Returns
    -------
    ndarray of float64
        Density (per radian), same shape as ``delta``.

    Examples
    --------
    >>> wrapped_normal(np.array([0.0, 2 * math.pi]), 1.0).round(6).tolist()  # 1 / sqrt(2 pi)
    [0.398942, 0.398942]
    """
    d = np.asarray(delta, dtype=np.float64)
    d = d - TWO_PI * np.floor((d + math.pi) / TWO_PI)
    total = np.zeros_like(d)
    for k in range(-terms, terms + 1):
        # |d + 2 pi k| >= (2 |k| - 1) pi: a winding that far in sigmas is exactly 0.0 in float64
        # everywhere (exp underflows below -745), so skipping it leaves the sum bit for bit the same
        if k != 0 and (2 * abs(k) - 1) * math.pi / sigma > _UNDERFLOW_SIGMAS:
            continue
        total += np.exp(-0.5 * ((d + TWO_PI * k) / sigma) ** 2)
    return total / (sigma * math.sqrt(TWO_PI))


def fix_likelihood(
    headings: NDArray,
    z: float,
    sigma: float,
    confidence: float,
    *,
    flip_share: float = 0.5,
    max_confidence: float = 0.9,
    kappa: float = 1.0,
) -> NDArray[np.float64]:
    """``p(z | h) ** kappa`` on the heading grid ``headings`` (see the module docstring).

    Parameters
    ----------
    headings : ndarray of float
        Candidate true headings ``h`` (rad), any shape.
    z : float
        The compass fix (rad).
    sigma : float
        Its standard deviation (rad, > 0).
    confidence : float
        Its confidence ``c``, clipped to ``[0, max_confidence]``.
    flip_share : float, optional
        ``rho``: share of wrong fixes that are the mirror image (``h + pi``).
    max_confidence : float, optional
        ``c_max``, the cap on the confidence.
    kappa : float, optional
        Tempering exponent in ``[0, 1]`` (1: an independent fix; 0: no information).

    Returns
    -------
    ndarray of float64
        Likelihood (per radian, to the power ``kappa``), same shape as ``headings``.

    Examples
    --------
    >>> h = np.array([0.0, math.pi / 2, math.pi])
    >>> fix_likelihood(h, 0.0, 0.1, 0.9).round(4).tolist()  # right, uniform, mirrored
    [3.5984, 0.008, 0.2074]
    >>> fix_likelihood(h, 0.0, 0.1, 0.9, kappa=0.0).tolist()
    [1.0, 1.0, 1.0]
    """
    c = min(max(confidence, 0.0), max_confidence)
    delta = np.asarray(headings, dtype=np.float64) - z
    p = c * wrapped_normal(delta, sigma) + (1.0 - c) * (
        flip_share * wrapped_normal(delta + math.pi, sigma) + (1.0 - flip_share) / TWO_PI
    )
    return p**kappa
