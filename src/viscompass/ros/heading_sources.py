"""One interface for "where does the robot face" over a stream of frames.

``bag run`` and the ROS node work on a :class:`HeadingSource`: the absolute map compass
(:class:`MapHeadingSource`) or the relative UAV tracker (:class:`RelativeHeadingSource`, a thin
adapter over ``viscompass.relative.RelativeTracker``). Both answer with a :class:`HeadingReading`
in radians, counter-clockwise (REP 103).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..absolute.compass import AbsoluteCompass
from ..camera import CameraModel
from ..io.sequences import to_sequence_gray
from ..relative.tracker import RelativeTracker, TrackerSettings


@dataclass(frozen=True)
class HeadingReading:
    """The answer for one frame.

    angle : rad. From an absolute source the heading, in ``[0, 2*pi)`` from the field's +x axis;
        from a relative source the yaw, unwrapped, 0 at the first frame (``docs/conventions.md``).
        ``None`` when there is no answer.
    confidence : in ``[0, 1]``.
    angle_std : standard deviation of ``angle`` (rad); ``inf`` without an answer.
    relative : ``True`` for a relative source (a filter fuses it as a differential measurement).
    p_opponent_half : P(facing the opponent half); ``None`` for a relative source.
    position, position_cov : field position (m) and its 2x2 covariance when a pose was solved.
    points, votes : the matched features (pixels, (M, 2)) and the heading each votes for (rad, in
        the frame of ``angle``), for the debug views; ``None`` from a relative source.
    """

    angle: float | None
    confidence: float
    angle_std: float
    relative: bool
    matches: int = 0
    p_opponent_half: float | None = None
    position: tuple[float, float] | None = None
    position_cov: NDArray[np.float64] | None = None
    method: str = ""
    points: NDArray[np.float32] | None = field(default=None, repr=False, compare=False)
    votes: NDArray[np.float64] | None = field(default=None, repr=False, compare=False)


class HeadingSource(Protocol):
    """Anything that turns frames into :class:`HeadingReading`\\ s."""

    relative: bool

    def read(
        self,
        image: NDArray,
        t: float,
        camera: CameraModel | None = None,
        position_prior: tuple[float, float, float] | None = None,
        attitude: tuple[float, float] | None = None,
    ) -> HeadingReading:
        """The reading for ``image`` taken at ``t`` seconds; raises ``ViscompassError`` for a bad image.

        ``position_prior`` is ``(x, y, sigma)`` in metres, e.g. a localisation filter's estimate
        (sources without a field position ignore it); ``attitude`` is the camera's known
        ``(pitch, roll)`` for this frame (rad, e.g. from tf), replacing the camera mount's
        (sources without a camera model ignore it)."""
        ...


class MapHeadingSource:
    """The absolute compass against a feature map."""

    relative = False

    def __init__(self, compass: AbsoluteCompass, position_prior: tuple[float, float, float] | None = None):
        self.compass = compass
        self.position_prior = position_prior

    def read(
        self,
        image: NDArray,
        t: float,
        camera: CameraModel | None = None,
        position_prior: tuple[float, float, float] | None = None,
        attitude: tuple[float, float] | None = None,
    ) -> HeadingReading:
        p = self.compass.predict(image, camera, position_prior or self.position_prior, attitude=attitude)
        est = p.estimate
        return HeadingReading(
            angle=est.heading,
            confidence=float(est.confidence),
            angle_std=float(est.heading_std) if est.heading is not None else math.inf,
            relative=False,
            matches=int(est.matches),
            p_opponent_half=float(est.p_opponent_half),
            position=p.position,
            position_cov=p.position_cov,
            method=p.method,
            points=p.points,
            votes=p.votes,
        )


class RelativeHeadingSource:
    """Adapter over :class:`viscompass.relative.RelativeTracker` (the downward UAV compass).

    A frame without an increment (black, featureless) keeps the previous yaw with confidence 0,
    as ``viscompass track`` writes it.
    """

    relative = True

    def __init__(self, tracker: RelativeTracker):
        self.tracker = tracker

    def read(
        self,
        image: NDArray,
        t: float,
        camera: CameraModel | None = None,
        position_prior: tuple[float, float, float] | None = None,
        attitude: tuple[float, float] | None = None,
    ) -> HeadingReading:
        est = self.tracker.update(to_sequence_gray(image))
        return HeadingReading(
            angle=float(est.yaw),
            confidence=float(est.confidence),
            angle_std=float(est.yaw_std),
            relative=True,
            method=est.status,  # ok, keyframe, lost or reanchored
        )


def relative_source(method: str = "pl") -> RelativeHeadingSource:
    """A :class:`RelativeHeadingSource` over a new tracker with ``method`` (``pl``, ``affine``, ``phase``)."""
    return RelativeHeadingSource(RelativeTracker(TrackerSettings(method=method)))
