"""Yaw increments as included angles of matched vectors (Liu et al. 2022, sections 3.1.1 and 3.4).

A downward-looking camera that yaws by ``theta`` about the vertical rotates every vector drawn
on the ground image by ``theta``, whatever the focal length and whatever the translation
("corresponding angles are equal", section 3.1.1): the yaw increment is the included angle of
a vector in the keyframe and the same vector in the current frame. No calibration is needed.

Sign convention (``DESIGN.md`` section 2): image x to the right, y down, image top = vehicle
forward; yaw counter-clockwise seen from above. A vehicle that turns left (yaw > 0) sees the
ground turn clockwise on screen, which in y-down image coordinates is a *positive* angle from
the keyframe vector to the current one, so ``yaw = atan2(k x c, k . c)`` with the image-coordinate
cross product.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def included_angle(keyframe_vectors: NDArray, current_vectors: NDArray) -> FloatArray:
    """Signed angle (rad, in ``(-pi, pi]``) from each keyframe vector to its current vector.

    Parameters
    ----------
    keyframe_vectors, current_vectors : (N, 2) image-coordinate vectors (x right, y down).

    Returns
    -------
    (N,) yaw increments of the vehicle: positive when it turned counter-clockwise seen from above.
    """
    k = np.asarray(keyframe_vectors, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(current_vectors, dtype=np.float64).reshape(-1, 2)
    cross = k[:, 0] * c[:, 1] - k[:, 1] * c[:, 0]
    dot = k[:, 0] * c[:, 0] + k[:, 1] * c[:, 1]
    return np.arctan2(cross, dot)


def segment_vectors(segments: NDArray) -> FloatArray:
    """Direction vectors ``(x2 - x1, y2 - y1)`` of (N, 4) segments ``x1, y1, x2, y2``."""
    s = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    return s[:, 2:4] - s[:, 0:2]


def pair_indices(n: int, *, max_pairs: int | None = None, seed: int = 0) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs ``i < j`` of ``n`` points; a reproducible random subset when there are more than ``max_pairs``."""
    i, j = np.triu_indices(n, k=1)
    if max_pairs is not None and i.size > max_pairs:
        pick = np.random.default_rng(seed).choice(i.size, size=max_pairs, replace=False)
        i, j = i[pick], j[pick]
    return i.astype(np.intp), j.astype(np.intp)


def pair_angles(
    keyframe_points: NDArray, current_points: NDArray, *, min_length: float = 0.0, max_pairs: int | None = None
) -> tuple[FloatArray, FloatArray, NDArray[np.intp], NDArray[np.intp]]:
    """Included angles of the vectors joining pairs of matched points (section 3.4).

    Returns ``(angles, weights, i, j)`` for the pairs whose vector is at least ``min_length``
    pixels long in both frames. The weight is the product of the two lengths: the angle of a
    vector of length ``d`` between points of pixel noise ``sigma`` has variance ``~2 sigma^2 / d^2``,
    and with this weight the weighted mean is the least-squares (Procrustes) rotation.
    """
    k = np.asarray(keyframe_points, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(current_points, dtype=np.float64).reshape(-1, 2)
    i, j = pair_indices(k.shape[0], max_pairs=max_pairs)
    vk, vc = k[j] - k[i], c[j] - c[i]
    lk, lc = np.hypot(vk[:, 0], vk[:, 1]), np.hypot(vc[:, 0], vc[:, 1])
    keep = (lk >= max(min_length, 1e-9)) & (lc >= max(min_length, 1e-9))
    return included_angle(vk[keep], vc[keep]), (lk * lc)[keep], i[keep], j[keep]
