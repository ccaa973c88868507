"""One interface for "where does the robot face" over a stream of frames.

``bag run`` and the ROS node work on a :class:`HeadingSource`: the absolute map compass
(:class:`MapHeadingSource`) or the relative UAV tracker (:class:`RelativeHeadingSource`, a thin
adapter over ``viscompass.relative.RelativeTracker``). Both answer with a :class:`HeadingReading`
in radians, counter-clockwise (REP 103).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .absolute.compass import AbsoluteCompass
from .camera import CameraModel
from .errors import ViscompassError
from .io.images import to_gray


@dataclass(frozen=True)
class HeadingReading:
    """The answer for one frame.

    yaw : rad. Absolute: heading in ``[0, 2*pi)`` from the field's +x axis. Relative: unwrapped
        yaw since the first frame. ``None`` when there is no answer.
    confidence : in ``[0, 1]``.
    yaw_std : standard deviation of ``yaw`` (rad); ``inf`` without an answer.
    relative : ``True`` for a relative source (a filter fuses it as a differential measurement).
    p_opponent_half : P(facing the opponent half); ``None`` for a relative source.
    position, position_cov : field position (m) and its 2x2 covariance when a pose was solved.
    """

    yaw: float | None
    confidence: float
    yaw_std: float
    relative: bool
    matches: int = 0
    p_opponent_half: float | None = None
    position: tuple[float, float] | None = None
    position_cov: NDArray[np.float64] | None = None
    method: str = ""


class HeadingSource(Protocol):
    """Anything that turns frames into :class:`HeadingReading`\\ s."""

    relative: bool

    def read(self, image: NDArray, t: float, camera: CameraModel | None = None) -> HeadingReading:
        """The reading for ``image`` taken at ``t`` seconds; raises ``ViscompassError`` for a bad image."""
        ...


class MapHeadingSource:
    """The absolute compass against a feature map."""

    relative = False

    def __init__(self, compass: AbsoluteCompass, position_prior: tuple[float, float, float] | None = None):
        self.compass = compass
        self.position_prior = position_prior

    def read(self, image: NDArray, t: float, camera: CameraModel | None = None) -> HeadingReading:
        p = self.compass.predict(image, camera, self.position_prior)
        est = p.estimate
        return HeadingReading(
            yaw=est.heading,
            confidence=float(est.confidence),
            yaw_std=float(est.heading_std) if est.heading is not None else math.inf,
            relative=False,
            matches=int(est.matches),
            p_opponent_half=float(est.p_opponent_half),
            position=p.position,
            position_cov=p.position_cov,
            method=p.method,
        )


class RelativeHeadingSource:
    """Adapter over a relative tracker with ``update(gray_uint8, t) -> estimate``.

    The estimate needs ``yaw`` (rad, unwrapped, 0 at the first frame, CCW), ``confidence`` and
    ``yaw_std``; this is the API planned for ``viscompass.relative.RelativeTracker``.
    """

    relative = True

    def __init__(self, tracker: Any):
        self.tracker = tracker

    def read(self, image: NDArray, t: float, camera: CameraModel | None = None) -> HeadingReading:
        est = self.tracker.update(to_gray(image), t)
        yaw = getattr(est, "yaw", None)
        ok = yaw is not None and math.isfinite(float(yaw))
        return HeadingReading(
            yaw=float(yaw) if ok else None,
            confidence=float(getattr(est, "confidence", 0.0)) if ok else 0.0,
            yaw_std=float(getattr(est, "yaw_std", math.inf)) if ok else math.inf,
            relative=True,
            method="keyframe" if getattr(est, "keyframe", False) else "relative",
        )


RELATIVE_UNAVAILABLE = (
    "the relative compass is not available in this version; use --map MAP, or install a viscompass with viscompass.relative"
)


def relative_source(method: str = "pl") -> RelativeHeadingSource:
    """A :class:`RelativeHeadingSource` over ``viscompass.relative.RelativeTracker`` (imported lazily)."""
    try:
        from .relative import RelativeTracker, TrackerSettings  # type: ignore[attr-defined]
    except ImportError:
        raise ViscompassError(RELATIVE_UNAVAILABLE) from None
    return RelativeHeadingSource(RelativeTracker(TrackerSettings(method=method)))
