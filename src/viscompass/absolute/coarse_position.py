"""A coarse position from where the matched map features were recorded.

Seed paper section 3.1: the map is recorded at several field positions to "reduce the effect
of the robot's translation". A view shares most of its features with the map images taken
nearest to it, so the recording position that supplies most of the *agreeing* matches (votes
within the bearing estimate's window) is a rough estimate of where the robot stands. Its
uncertainty is half the spacing of the recording positions: the robot may stand anywhere
between them.

The same spacing bounds what the bearing votes cannot see: a robot that far from the
recording position sees a landmark at range ``r`` shifted by up to ``atan(sigma / r)``, so a
bearing-only answer's heading std is widened by the median of that over its matched
landmarks (the fountain case: votes that agree with each other but are all shifted).

The pose solver uses the coarse position as a weak Gaussian prior when no localisation filter gives one,
which lets two landmarks (instead of three) seed RANSAC; the landmark bearings then decide the
position, the prior only breaks the near-degeneracies of few, clustered landmarks.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..geometry import angle_diff
from .feature_map import FeatureMap


class RecordingPositions:
    """Per map feature, the index of its recording position; and the positions' spacing."""

    def __init__(self, fmap: FeatureMap, rows: NDArray[np.intp]):
        positions = fmap.positions
        self.xy = np.array(positions, dtype=np.float64).reshape(-1, 2)
        index = {p: k for k, p in enumerate(positions)}
        per_image = np.array(
            [index.get((img.x, img.y), -1) if img.x is not None and img.y is not None else -1 for img in fmap.images],
            dtype=np.intp,
        )
        self.of_row = per_image[fmap.image_ids[rows]] if per_image.size else np.zeros(0, np.intp)
        self.sigma = _half_spacing(self.xy)

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def area(self) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """Where a robot may stand: the recording positions' box grown by their spacing (the
        map covers the ground around where it was recorded); ``None`` below two positions."""
        if len(self) < 2:
            return None
        lo, hi = self.xy.min(axis=0) - 2.0 * self.sigma, self.xy.max(axis=0) + 2.0 * self.sigma
        return (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))

    def parallax_std(self, matched: NDArray[np.intp], landmarks: NDArray[np.float64]) -> float:
        """Heading error the bearing votes cannot see (rad): a robot ``sigma`` away from the
        recording position sees a point at range ``r`` shifted by up to ``atan(sigma / r)``;
        the median over the matched landmarks (``matched`` rows of the searched map, their
        landmark positions ``landmarks`` (K, 2)), 0 without any."""
        if len(self) < 2 or matched.size == 0:
            return 0.0
        pos = self.of_row[matched]
        known = pos >= 0
        if not known.any():
            return 0.0
        ranges = np.linalg.norm(landmarks[known] - self.xy[pos[known]], axis=1)
        return float(np.median(np.arctan(self.sigma / np.maximum(ranges, self.sigma))))

    def typical_parallax_std(self, landmarks: NDArray[np.float64]) -> float:
        """:meth:`parallax_std` for a view whose matches name no landmark: the median over
        all of the map's landmarks (``landmarks`` (L, 2), metres) of ``atan(sigma / r)``, ``r``
        the distance to the nearest recording position; 0 without landmarks."""
        if len(self) < 2 or landmarks.shape[0] == 0:
            return 0.0
        ranges = np.linalg.norm(landmarks[:, None, :] - self.xy[None, :, :], axis=2).min(axis=1)
        return float(np.median(np.arctan(self.sigma / np.maximum(ranges, self.sigma))))

    def coarse(
        self, matched: NDArray[np.intp], votes: NDArray[np.float64], heading: float, window: float, min_votes: int = 3
    ) -> tuple[float, float, float] | None:
        """``(x, y, sigma)``: the recording position with most votes within ``window`` of
        ``heading`` (``matched`` are rows of the searched map), or ``None`` with fewer than
        ``min_votes`` such votes or fewer than two recording positions."""
        if len(self) < 2 or matched.size == 0:
            return None
        pos = self.of_row[matched]
        agree = (np.abs(angle_diff(votes, heading)) < window) & (pos >= 0)
        if int(agree.sum()) < min_votes:
            return None
        best = int(np.argmax(np.bincount(pos[agree], minlength=len(self))))
        return float(self.xy[best, 0]), float(self.xy[best, 1]), self.sigma


def _half_spacing(xy: NDArray[np.float64]) -> float:
    """Half the median distance from a recording position to its nearest neighbour (m)."""
    if xy.shape[0] < 2:
        return math.inf
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    return 0.5 * float(np.median(d.min(axis=1)))
