"""Yaw increments as included angles of matched vectors (Liu et al. 2022, sections 3.1.1 and 3.4).

A downward-looking camera that yaws by ``theta`` about the vertical rotates every vector drawn
on the ground image by ``theta``, whatever the focal length and whatever the translation
("corresponding angles are equal", section 3.1.1): the yaw increment is the included angle of
a vector in the keyframe and the same vector in the current frame. No calibration is needed.

Sign convention: image x to the right, y down, image top = vehicle forward; yaw in radians,
counter-clockwise seen from above (REP 103), relative to the keyframe and unwrapped. A vehicle that turns left (yaw > 0) sees the
ground turn clockwise on screen, which in y-down image coordinates is a *positive* angle from
the keyframe vector to the current one, so ``yaw = atan2(k x c, k . c)`` with the image-coordinate
cross product.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def included_angle(keyframe_vectors: NDArray, current_vectors: NDArray) -> FloatArray:
    """Signed included angle from each keyframe vector to its current vector.

    Liu et al., section 3.1.1: the yaw increment of the camera equals the included angle of a
    ground vector in the keyframe and in the current frame.

    Parameters
    ----------
    keyframe_vectors, current_vectors : ndarray of float
        Image-coordinate vectors in pixels (x right, y down), reshaped to (N, 2).

    Returns
    -------
    ndarray of float64
        Shape (N,), yaw increments of the vehicle in radians, in ``[-pi, pi]``: positive when
        it turned counter-clockwise seen from above.

    Examples
    --------
    >>> included_angle(np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]])).round(9).tolist()
    [1.570796327]
    """
    k = np.asarray(keyframe_vectors, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(current_vectors, dtype=np.float64).reshape(-1, 2)
    cross = k[:, 0] * c[:, 1] - k[:, 1] * c[:, 0]
    dot = k[:, 0] * c[:, 0] + k[:, 1] * c[:, 1]
    return np.arctan2(cross, dot)


def segment_vectors(segments: NDArray) -> FloatArray:
    """Direction vectors ``(x2 - x1, y2 - y1)`` of line segments.

    Parameters
    ----------
    segments : ndarray of float
        Segments ``x1, y1, x2, y2`` in pixels, reshaped to (N, 4).

    Returns
    -------
    ndarray of float64
        Shape (N, 2), pixels.

    Examples
    --------
    >>> segment_vectors(np.array([[0.0, 0.0, 3.0, 4.0]])).tolist()
    [[3.0, 4.0]]
    """
    s = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    return s[:, 2:4] - s[:, 0:2]


def pair_indices(n: int, *, max_pairs: int | None = None, seed: int = 0) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs ``i < j`` of ``n`` points.

    Parameters
    ----------
    n : int
        Number of points.
    max_pairs : int, optional
        Largest number of pairs; beyond it a random subset (without replacement) is drawn.
    seed : int, optional
        Seed of that draw, so the subset is reproducible.

    Returns
    -------
    i, j : ndarray of intp
        Shape (P,) each, ``P = min(n (n - 1) / 2, max_pairs)``.

    Examples
    --------
    >>> [a.tolist() for a in pair_indices(3)]
    [[0, 0, 1], [1, 2, 2]]
    """
    i, j = np.triu_indices(n, k=1)
    if max_pairs is not None and i.size > max_pairs:
        pick = np.random.default_rng(seed).choice(i.size, size=max_pairs, replace=False)
        i, j = i[pick], j[pick]
    return i.astype(np.intp), j.astype(np.intp)


def pair_angles(
    keyframe_points: NDArray, current_points: NDArray, *, min_length: float = 0.0, max_pairs: int | None = None
) -> tuple[FloatArray, FloatArray, NDArray[np.intp], NDArray[np.intp]]:
    """Included angles of the vectors joining pairs of matched points.

    The point-pair increments of Liu et al., section 3.1.2 step (5) and section 3.4. The
    weight is the product of the two lengths: the angle of a vector of length ``d`` between
    points of pixel noise ``sigma`` has variance ``~2 sigma^2 / d^2``, and with this weight the
    weighted mean is the least-squares (Procrustes) rotation.

    Parameters
    ----------
    keyframe_points, current_points : ndarray of float
        Matched points in pixels (x right, y down), reshaped to (N, 2) each.
    min_length : float, optional
        Shortest vector (pixels, in both frames) to use.
    max_pairs : int, optional
        Largest number of pairs (a reproducible random subset beyond it).

    Returns
    -------
    angles : ndarray of float64
        Shape (P,), yaw increments (rad) of the kept pairs.
    weights : ndarray of float64
        Shape (P,), products of the two vector lengths (pixels^2).
    i, j : ndarray of intp
        Shape (P,), the point indices of each kept pair.

    Examples
    --------
    >>> k = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    >>> c = k @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # rotated by +90 deg in image coordinates
    >>> angles, weights, i, j = pair_angles(k, c)
    >>> np.degrees(angles).round(9).tolist(), weights.round(9).tolist()
    ([90.0, 90.0, 90.0], [100.0, 100.0, 200.0])
    """
    k = np.asarray(keyframe_points, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(current_points, dtype=np.float64).reshape(-1, 2)
    i, j = pair_indices(k.shape[0], max_pairs=max_pairs)
    vk, vc = k[j] - k[i], c[j] - c[i]
    lk, lc = np.hypot(vk[:, 0], vk[:, 1]), np.hypot(vc[:, 0], vc[:, 1])
    keep = (lk >= max(min_length, 1e-9)) & (lc >= max(min_length, 1e-9))
    return included_angle(vk[keep], vc[keep]), (lk * lc)[keep], i[keep], j[keep]
