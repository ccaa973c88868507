"""2-D similarity transforms ``current = s R(theta) keyframe + t`` in image coordinates.

Used as the motion prior between a keyframe and the current frame (section 3.4.2 tracks against
keyframes; the prior keeps the optical flow small) and for the keyframe rule's displacement and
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
        """The 2x3 matrix mapping keyframe pixels to current pixels."""
        c, s = self.scale * math.cos(self.yaw), self.scale * math.sin(self.yaw)
        return np.array([[c, -s, self.tx], [s, c, self.ty]], dtype=np.float64)

    def apply(self, points: NDArray) -> NDArray[np.float64]:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        m = self.matrix()
        return p @ m[:, :2].T + m[:, 2]

    def extrapolate(self, previous: Similarity | None) -> Similarity:
        """Constant-velocity prediction one frame ahead from this and the previous estimate."""
        if previous is None:
            return self
        return Similarity(
            2 * self.yaw - previous.yaw,
            max(0.5, 2 * self.scale - previous.scale),
            2 * self.tx - previous.tx,
            2 * self.ty - previous.ty,
        )

    def displacement(self, width: int, height: int) -> float:
        """How far the image centre moved, as a fraction of the image diagonal."""
        centre = np.array([[width / 2.0, height / 2.0]])
        moved = self.apply(centre)[0] - centre[0]
        return float(np.hypot(*moved) / np.hypot(width, height))


def fit_similarity(keyframe_points: NDArray, current_points: NDArray, yaw: float) -> Similarity:
    """Scale and translation that best map ``keyframe_points`` onto ``current_points`` for a given yaw (least squares)."""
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
