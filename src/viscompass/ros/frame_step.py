"""One frame through the compass: heading source, pose fields, confidence gate and fusion fix.

The ROS node (:class:`viscompass.ros.node.CompassNode`) and ``bag run``
(:mod:`viscompass.ros.bag_run`) both call :func:`frame_step`; each keeps its own transport,
its bookkeeping and its policy for bad frames.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..camera import CameraModel, CameraMount
from ..fusion.heading_filter import HeadingBelief
from ..fusion.online import OnlineFusion
from .heading_sources import HeadingReading, HeadingSource, MapHeadingSource
from .pose import PoseFields, flipped, fused_pose_fields, pose_fields


@dataclass(frozen=True)
class FrameStep:
    """What one frame gave.

    reading : the source's answer (flipped with ``flip``); ``None`` for a frame without an image.
    pose : the pose to publish; ``None`` without an answer or below ``min_confidence``.
    belief, fused_pose : the heading filter's belief after the frame's fix and its pose
        (``None`` without fusion, or while the filter has no heading).
    fusion_cpu : CPU time (s) of the calling thread in the fusion step (``before_fix``, the fix
        and the belief); 0 without fusion.
    """

    reading: HeadingReading | None
    pose: PoseFields | None
    belief: HeadingBelief | None = None
    fused_pose: PoseFields | None = None
    fusion_cpu: float = 0.0

    @property
    def confidence(self) -> float:
        return 0.0 if self.reading is None else self.reading.confidence

    @property
    def p_opponent_half(self) -> float | None:
        return None if self.reading is None else self.reading.p_opponent_half


def frame_step(
    source: HeadingSource,
    image: Any | None,
    *,
    t: float,
    stamp_ns: int,
    frame_id: str,
    camera: CameraModel | None = None,
    prior: tuple[float, float, float] | None = None,
    flip: bool = False,
    min_confidence: float = 0.0,
    fusion: OnlineFusion | None = None,
    fusion_t: float | None = None,
    before_fix: Callable[[OnlineFusion, float], None] | None = None,
    mount: CameraMount | None = None,
) -> FrameStep:
    """Run one frame: ``prior`` -> ``source.read`` -> flip -> pose fields -> gate -> fusion fix.

    ``image`` ``None`` is a frame without a usable image: no reading, and with fusion a
    no-answer fix. ``t`` is the source's time, ``stamp_ns`` the pose's stamp; the fix is made
    at ``fusion_t`` (no fix when it is ``None``), after ``before_fix(fusion, fusion_t)`` (e.g.
    buffered IMU samples). Errors of the source (``ViscompassError``) propagate, before any fix.

    ``mount`` is this frame's camera mount (a moving head: the tf transform base <- the image's
    optical frame at its stamp, :meth:`viscompass.ros.tf.TfBuffer.mount`); it replaces the
    camera's static one, so the bearings -- and the heading -- are the base's. Its pitch and
    roll are the frame's known attitude, as a map from a moving head keeps them
    (:mod:`viscompass.ros.bag_map`): the pose is solved gravity-aware with that attitude, not
    with the attitude free as for a static mount, which is only assumed.
    """
    if mount is not None:
        camera = with_mount(source, camera, mount)
    if image is None:
        reading = None
    elif mount is not None:
        reading = source.read(image, t, camera, prior, attitude=(mount.pitch, mount.roll))
    else:
        reading = source.read(image, t, camera, prior)
    if reading is not None and flip:
        reading = flipped(reading)
    pose = None if reading is None else pose_fields(reading, stamp_ns, frame_id)
    if pose is not None and reading is not None and reading.confidence < min_confidence:
        pose = None
    if fusion is None or fusion_t is None:
        return FrameStep(reading, pose)
    cpu0 = time.thread_time()
    if before_fix is not None:
        before_fix(fusion, fusion_t)
    if reading is None:
        belief = fusion.fix(fusion_t, None, 0.0, None)
    else:
        belief = fusion.fix(fusion_t, reading.angle, reading.confidence, reading.angle_std)
    fused_pose = None if belief is None else fused_pose_fields(belief, stamp_ns, frame_id)
    return FrameStep(reading, pose, belief, fused_pose, time.thread_time() - cpu0)


def with_mount(source: HeadingSource, camera: CameraModel | None, mount: CameraMount) -> CameraModel | None:
    """``camera`` (default: the map compass's own) with ``mount``; ``None`` for a source without
    a camera model (the relative compass)."""
    if camera is None and isinstance(source, MapHeadingSource):
        camera = source.compass.camera
    return None if camera is None else camera.with_mount(mount)
