"""Keyframe tracking of relative yaw (Liu et al. 2022, section 3.4.2, and 3.1.2 steps (7)-(8)).

The yaw of a frame is the keyframe's yaw plus the increment from the keyframe; increments are
measured against a keyframe rather than the previous frame so that errors do not accumulate frame
by frame, only keyframe by keyframe. The paper names the rule's ingredients but not their values;
here a new keyframe is taken at the current frame when any of these holds:

* the rotation since the keyframe exceeds ``max_rotation_deg`` (45: the coarse-to-fine flow
  handles the rotation, the limit is the shrinking overlap and the perspective of a tilted frame),
* the displacement of the image centre exceeds ``max_displacement`` (0.3) of the diagonal, or the
  scale (altitude) changed by more than ``max_scale_change``,
* fewer than ``min_tracked`` features matched, or fewer than ``min_tracked_ratio`` of the keyframe's,
* the inlier ratio fell below ``min_inlier_ratio`` (poor agreement: a moving scene, blur).

Each keyframe switch freezes the error of that frame's increment into every later yaw, so the
limits are as wide as tracking allows: on 20-second rendered turning flights, 45 degrees and 0.3
gave 11 keyframes and a mean error of 0.015-0.030 degrees, against 17 keyframes and 0.04-0.10
degrees with 30 degrees and 0.2 (60 degrees and 0.35 was worse again: 0.03-0.10).

A frame with no usable estimate (black, featureless, blurred) yields *no increment*: the last yaw
is repeated with confidence 0 and the keyframe is kept. Only after ``max_lost`` such frames in a
row is the tracker re-anchored on the next frame that has features; the rotation during the gap is
unobservable, and those frames say so with confidence 0.

Frames too far apart for the method's flow (survey photographs, low frame rates) are matched by
descriptors (:mod:`.sparse`, ``TrackerSettings.sparse``). When the descriptors find that a
feature-rich frame shares nothing with the keyframe (a turn between two survey photographs),
waiting cannot help: the frame is the new keyframe at once, with status ``no-overlap`` and
confidence 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ViscompassError
from ..geometry import wrap_2pi, wrap_pi
from .affine import AffineMethod
from .method import Increment, Overlay, YawMethod
from .phase import PhaseMethod
from .point_line import PointLineMethod
from .similarity import Similarity
from .sparse import SparseFallback, SparseMethod

METHODS = ("pl", "affine", "phase")
#: ``auto``: descriptor matching (:mod:`.sparse`) where the method finds no increment; ``on``: only
#: descriptor matching (survey photographs); ``off``: the method alone.
SPARSE_MODES = ("auto", "on", "off")


@dataclass(frozen=True)
class KeyframeRule:
    max_rotation_deg: float = 45.0
    max_displacement: float = 0.3
    max_scale_change: float = 0.15
    min_tracked: int = 8
    min_tracked_ratio: float = 0.4
    min_inlier_ratio: float = 0.5
    max_lost: int = 15


@dataclass(frozen=True)
class TrackerSettings:
    """``method`` is one of :data:`METHODS`; ``initial_heading`` (rad, CCW) makes headings absolute;
    ``sparse`` is one of :data:`SPARSE_MODES`."""

    method: str = "pl"
    keyframes: KeyframeRule = field(default_factory=KeyframeRule)
    initial_heading: float | None = None
    sparse: str = "auto"


@dataclass(frozen=True)
class YawEstimate:
    """The tracker's answer for one frame.

    ``yaw`` is relative to the first frame (rad, unwrapped, CCW); ``heading`` is absolute in
    ``[0, 2 pi)`` when an initial heading was given. ``status`` is ``ok``, ``keyframe``, ``lost``
    (no increment: yaw repeated, confidence 0), ``reanchored`` (after a long loss) or
    ``no-overlap`` (the frame shares nothing with the keyframe, e.g. across a turn between survey
    photographs: yaw repeated, confidence 0, and the frame is the new keyframe at once) or
    ``no-overlap-heading`` (such a frame whose yaw was then set from outside, :meth:`RelativeTracker.anchor_yaw`:
    the heading a survey photograph carries).
    """

    yaw: float
    confidence: float
    yaw_std: float
    keyframe: bool
    status: str
    tracked: int = 0
    heading: float | None = None
    overlay: Overlay = field(default_factory=Overlay)


def create_method(name: str, sparse: str = "off") -> YawMethod:
    """The yaw-increment method called ``name``, with the sparse matcher as ``sparse`` says (:data:`SPARSE_MODES`)."""
    methods: dict[str, type[YawMethod]] = {"pl": PointLineMethod, "affine": AffineMethod, "phase": PhaseMethod}
    if name not in methods:
        raise ViscompassError(f"unknown tracking method {name!r}; choose one of {', '.join(METHODS)}")
    if sparse not in SPARSE_MODES:
        raise ViscompassError(f"unknown sparse mode {sparse!r}; choose one of {', '.join(SPARSE_MODES)}")
    if sparse == "on":
        return SparseMethod()
    return SparseFallback(methods[name]()) if sparse == "auto" else methods[name]()


class RelativeTracker:
    """Feeds frames in order; :meth:`update` returns each frame's :class:`YawEstimate`."""

    def __init__(self, settings: TrackerSettings = TrackerSettings(), method: YawMethod | None = None) -> None:
        self.settings = settings
        self.method = method if method is not None else create_method(settings.method, settings.sparse)
        self._key: Any | None = None
        self._key_yaw = 0.0
        self._key_std = 0.0
        self._yaw = 0.0
        self._std = 0.0  # of the yaw relative to the first frame
        self._last: Similarity | None = None
        self._before_last: Similarity | None = None
        self._lost = 0
        self._size: tuple[int, int] | None = None
        self.keyframe_count = 0

    def _estimate(
        self, yaw: float, conf: float, std: float, keyframe: bool, status: str, tracked: int = 0, overlay: Overlay | None = None
    ) -> YawEstimate:
        heading = None if self.settings.initial_heading is None else float(wrap_2pi(self.settings.initial_heading + yaw))
        return YawEstimate(yaw, conf, std, keyframe, status, tracked, heading, overlay or Overlay())

    def _anchor(self, key: Any) -> None:
        self._key, self._key_yaw, self._key_std = key, self._yaw, self._std
        self._last = self._before_last = None
        self._lost = 0
        self.keyframe_count += 1

    def anchor_yaw(self, yaw: float, std: float) -> YawEstimate:
        """Set the yaw (rad, relative to the first frame) and its std of the keyframe just taken at a
        ``no-overlap`` frame, from outside (a photograph's own heading, :mod:`viscompass.io.track_run`).

        The visual track cannot bridge a turn between frames that share nothing; an external heading
        can. ``yaw`` is unwrapped to within half a turn of the repeated yaw. The frame's estimate is
        returned again with the new yaw and status ``no-overlap-heading`` (confidence 0: not a visual
        measurement).
        """
        if not (math.isfinite(yaw) and math.isfinite(std) and std >= 0):
            raise ViscompassError(f"anchored yaw {yaw} and std {std} must be finite (std >= 0)")
        if self._key is None or self._last is not None:
            raise ViscompassError("anchor_yaw needs a keyframe just taken at a no-overlap frame")
        yaw = self._yaw + float(wrap_pi(yaw - self._yaw))
        self._yaw = self._key_yaw = yaw
        self._std = self._key_std = std
        return self._estimate(yaw, 0.0, std, True, "no-overlap-heading")

    def no_frame(self) -> YawEstimate:
        """A time step without a usable image (unreadable file): no increment, confidence 0."""
        self._lost += 1
        return self._estimate(self._yaw, 0.0, self._std, False, "lost")

    def size_problem(self, gray: NDArray[np.uint8]) -> str | None:
        """Why ``update`` would refuse this frame's size, or ``None`` when it fits the sequence."""
        size = (gray.shape[1], gray.shape[0])
        if self._size is None or size == self._size:
            return None
        return f"frame is {size[0]}x{size[1]}, the sequence {self._size[0]}x{self._size[1]}"

    def update(self, gray: NDArray[np.uint8]) -> YawEstimate:
        """Process the next frame (grey uint8, same size as the first)."""
        problem = self.size_problem(gray)
        if problem is not None:
            raise ViscompassError(f"{problem}; give frames of one size")
        size = (gray.shape[1], gray.shape[0])
        if self._size is None:
            self._size = size
        if self._key is None:  # no anchor yet (start, or re-anchoring after a long loss)
            key = self.method.keyframe(gray)
            if key is None:
                return self._estimate(self._yaw, 0.0, 0.0, False, "lost")
            first = self.keyframe_count == 0
            if not first:  # the rotation during the gap is unknown
                self._std = math.hypot(self._std, math.pi / 2)
            self._anchor(key)
            return self._estimate(self._yaw, 1.0 if first else 0.0, self._std, True, "keyframe" if first else "reanchored")
        prior = self._last.extrapolate(self._before_last) if self._last is not None else Similarity()
        increment = self.method.estimate(self._key, gray, prior)
        if increment is None and getattr(self.method, "no_overlap", False):
            key = self.method.keyframe(gray)  # the frames do not overlap (a turn between survey photos): re-anchor now
            if key is not None:
                self._std = math.hypot(self._std, math.pi / 2)
                self._anchor(key)
                return self._estimate(self._yaw, 0.0, self._std, True, "no-overlap")
        if increment is None:
            self._lost += 1
            if self._lost >= self.settings.keyframes.max_lost:
                self._key = None  # re-anchor on the next frame with features
            return self._estimate(self._yaw, 0.0, self._std, False, "lost")
        self._lost = 0
        self._yaw = self._key_yaw + increment.yaw
        self._std = math.hypot(self._key_std, increment.std)
        self._before_last, self._last = self._last, increment.motion
        if self._needs_keyframe(increment, size):
            key = self.method.keyframe(gray)
            if key is not None:
                self._anchor(key)
                return self._estimate(
                    self._yaw, increment.confidence, self._std, True, "keyframe", increment.tracked or 0, increment.overlay
                )
        return self._estimate(self._yaw, increment.confidence, self._std, False, "ok", increment.tracked or 0, increment.overlay)

    def _needs_keyframe(self, inc: Increment, size: tuple[int, int]) -> bool:
        rule = self.settings.keyframes
        key_features = max(int(getattr(self._key, "features", 0)), 1)
        too_few = inc.tracked is not None and (
            inc.tracked < rule.min_tracked or inc.tracked < rule.min_tracked_ratio * key_features
        )
        return (
            too_few
            or abs(inc.yaw) > math.radians(rule.max_rotation_deg)
            or inc.motion.displacement(*size) > rule.max_displacement
            or abs(inc.motion.scale - 1.0) > rule.max_scale_change
            or inc.inlier_ratio < rule.min_inlier_ratio
        )
