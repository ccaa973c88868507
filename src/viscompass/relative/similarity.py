"""2-D similarity transforms ``current = s R(theta) keyframe + t`` in image coordinates.

Used as the motion prior between a keyframe and the current frame (Liu et al., section 3.4.2,
tracks against keyframes; the prior keeps the optical flow small) and for the keyframe rule's displacement and
scale tests. ``R(theta) = [[cos, -sin], [sin, cos]]`` in y-down image coordinates, so ``theta``
is the vehicle's yaw increment (see :mod:`viscompass.relative.angles`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Similarity:
    """``current = scale * R(yaw) @ keyframe + (tx, ty)``."""

    yaw: float = 0.0
    scale: float = 1.0
    tx: float = 0.0
    ty: float = 0.0

    def matrix(self) -> NDArray[np.float64]:
        """The 2x3 matrix ``[s R(yaw) | t]`` mapping keyframe pixels to current pixels.

        Examples
        --------
        >>> (Similarity(0.0, 2.0, 1.0, -1.0).matrix() + 0.0).tolist()
        [[2.0, 0.0, 1.0], [0.0, 2.0, -1.0]]
        """
        c, s = self.scale * math.cos(self.yaw), self.scale * math.sin(self.yaw)
        return np.array([[c, -s, self.tx], [s, c, self.ty]], dtype=np.float64)

    def apply(self, points: NDArray) -> NDArray[np.float64]:
        """Map keyframe pixels, reshaped to (N, 2), to current pixels, shape (N, 2).

        Examples
        --------
        >>> Similarity(math.pi / 2).apply(np.array([[1.0, 0.0]])).round(9).tolist()
        [[0.0, 1.0]]
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        m = self.matrix()
        return p @ m[:, :2].T + m[:, 2]

    def extrapolate(self, previous: Similarity | None) -> Similarity:
        """Constant-velocity prediction one frame ahead from this and the previous estimate.

        Yaw and translation are extrapolated linearly; the scale too, but not below 0.5.
        Without a previous estimate this one is returned.
        """
        if previous is None:
            return self
        return Similarity(
            2 * self.yaw - previous.yaw,
            max(0.5, 2 * self.scale - previous.scale),
            2 * self.tx - previous.tx,
            2 * self.ty - previous.ty,
        )

    def displacement(self, width: int, height: int) -> float:
        """How far the image centre moved, as a fraction of the image diagonal.

        Examples
        --------
        >>> round(Similarity(tx=64.0, ty=48.0).displacement(640, 480), 9)
        0.1
        """
        centre = np.array([[width / 2.0, height / 2.0]])
        moved = self.apply(centre)[0] - centre[0]
        return float(np.hypot(*moved) / np.hypot(width, height))


def fit_similarity(keyframe_points: NDArray, current_points: NDArray, yaw: float) -> Similarity:
    """Scale and translation that best map keyframe onto current points for a given yaw.

    Least squares about the centroids; a scale of 0.2 or less (or an undetermined one) is
    replaced by 1.

    Parameters
    ----------
    keyframe_points, current_points : ndarray of float
        Matched points in pixels, reshaped to (N, 2) each.
    yaw : float
        The yaw increment (rad).

    Returns
    -------
    Similarity
        With the given yaw; the identity scale and no translation for no points.

    Examples
    --------
    >>> k = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    >>> s = fit_similarity(k, Similarity(0.1, 2.0, 5.0, 6.0).apply(k), 0.1)
    >>> round(s.scale, 9), round(s.tx, 9), round(s.ty, 9)
    (2.0, 5.0, 6.0)
    """
    k = np.asarray(keyframe_points, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(current_points, dtype=np.float64).reshape(-1, 2)
    if k.shape[0] == 0:
        return Similarity(yaw)
    rot = Similarity(yaw).matrix()[:, :2]
    mk, mc = k.mean(axis=0), c.mean(axis=0)
    rk = (k - mk) @ rot.T
    denom = float((rk**2).sum())
    scale = float(((c - mc) * rk).sum() / denom) if denom > 1e-9 else 1.0
    scale = scale if scale > 0.2 else 1.0
    t = mc - scale * (mk @ rot.T)
    return Similarity(yaw, scale, float(t[0]), float(t[1]))
