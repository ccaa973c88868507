"""What every yaw-increment method gives the keyframe tracker (``pl``, ``affine``, ``phase``).

The keyframe logic (:mod:`.tracker`) is shared, so the methods compare fairly: a method only
turns a keyframe and a frame into an increment.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .similarity import Similarity


@dataclass(frozen=True)
class Overlay:
    """What the debug video draws: current-frame points (N, 2) and segments (M, 4)."""

    points: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 2)))
    segments: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 4)))


@dataclass(frozen=True)
class Increment:
    """Yaw of the current frame relative to the keyframe.

    Attributes
    ----------
    yaw, std : the increment and its standard deviation (rad).
    confidence : [0, 1].
    motion : the keyframe -> current similarity (the next frame's prior, the keyframe rule's input).
    tracked : features matched in this frame (``None`` for a method without features).
    inlier_ratio : the share of them that agreed.
    """

    yaw: float
    std: float
    confidence: float
    motion: Similarity
    tracked: int | None
    inlier_ratio: float
    overlay: Overlay = field(default_factory=Overlay)


class Keyframe(Protocol):
    features: int


class YawMethod(Protocol):
    """A keyframe-based yaw-increment method."""

    name: str

    def keyframe(self, gray: NDArray[np.uint8]) -> Any | None:
        """The keyframe state of this frame, or ``None`` when it has too few features to anchor on."""
        ...

    def estimate(self, key: Any, gray: NDArray[np.uint8], prior: Similarity) -> Increment | None:
        """The increment from ``key`` to ``gray``, or ``None`` when there is not enough evidence."""
        ...
