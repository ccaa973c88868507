"""``viscompass track``: the relative compass over a video or a folder of frames.

A frame that cannot be used (unreadable, of another size) gets no increment and confidence 0;
it is listed in :attr:`TrackRun.bad`.

Across a turn between survey photographs that share nothing (status ``no-overlap``) the visual
track cannot carry the yaw. When the photographs carry their heading (XMP/EXIF,
:mod:`.photo_metadata`), the yaw of such a frame is re-anchored to it: the photo's heading minus
the offset between heading and track taken at the first frame (or ``initial_heading``), with the
std :data:`METADATA_HEADING_STD`, status ``no-overlap-heading``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import DatasetError, ViscompassError
from ..progress import Progress
from ..relative.debug_video import CODECS, DebugVideo, draw_overlay
from ..relative.tracker import RelativeTracker, TrackerSettings, YawEstimate
from .photo_metadata import initial_heading_from_metadata as initial_heading_from_metadata_of
from .photo_metadata import read_photo_attitude
from .sequences import BadFrame, FrameSequence, to_sequence_gray
from .yaw_csv import YawRow


@dataclass
class TrackRun:
    """The rows of a track and its counts."""

    rows: list[YawRow] = field(default_factory=list)
    bad: list[str] = field(default_factory=list)  # "name: reason" per unusable frame
    lost: int = 0  # frames without an increment (lost or re-anchored)
    no_overlap: int = 0  # of them, frames that shared nothing with the keyframe (re-anchored at once)
    heading_anchored: int = 0  # of those, frames whose yaw was re-anchored to the photo's own heading
    keyframes: int = 0
    elapsed_s: float = 0.0


def track_sequence(
    source: Path,
    *,
    method: str = "pl",
    sparse: str = "auto",
    fps: float | None = None,
    initial_heading: float | None = None,
    initial_heading_from_metadata: bool = False,
    debug_video: Path | None = None,
    progress: Progress | None = None,
    anchor_to_metadata: bool = True,
) -> TrackRun:
    """Track ``source`` with ``method`` and the ``sparse`` mode (:data:`~viscompass.relative.SPARSE_MODES`).

    ``initial_heading`` (rad, counter-clockwise) adds the absolute heading, or
    ``initial_heading_from_metadata`` takes it from the first photograph's XMP/EXIF
    (:mod:`.photo_metadata`); ``debug_video`` writes the overlay video (removed again when the
    run fails); ``anchor_to_metadata`` re-anchors the yaw after a ``no-overlap`` frame to the
    photograph's heading (see the module docstring).
    """
    if initial_heading is not None and not math.isfinite(initial_heading):
        raise ViscompassError("--initial-heading must be a finite number of degrees")
    if initial_heading_from_metadata:
        if not Path(source).is_dir():
            raise ViscompassError(f"{source} is not a folder of photographs; --initial-heading-from-metadata needs one")
        initial_heading = initial_heading_from_metadata_of(source)
    if debug_video is not None and debug_video.suffix.lower() not in CODECS:
        raise ViscompassError(f"debug video {debug_video} has an unknown extension; use one of {', '.join(CODECS)}")
    tracker = RelativeTracker(TrackerSettings(method=method, initial_heading=initial_heading, sparse=sparse))
    run = TrackRun()
    anchor = _HeadingAnchor(Path(source), initial_heading) if anchor_to_metadata and Path(source).is_dir() else None
    video: DebugVideo | None = None
    started = time.perf_counter()
    with FrameSequence(source, fps) as sequence:
        items: Iterable[Any] = sequence if progress is None else progress(sequence, f"track ({method})", sequence.count)
        try:
            for item in items:
                video = _track_item(tracker, item, run, video, debug_video, sequence.fps, anchor)
        except BaseException:
            if video is not None:
                video.close(keep=False)
            raise
    if video is not None:
        video.close()
    run.keyframes = tracker.keyframe_count
    run.elapsed_s = time.perf_counter() - started
    return run


def _track_item(
    tracker: RelativeTracker,
    item: Any,
    run: TrackRun,
    video: DebugVideo | None,
    debug_video: Path | None,
    fps: float,
    anchor: _HeadingAnchor | None = None,
) -> DebugVideo | None:
    """One frame of the sequence into ``run``; returns the debug video (opened at the first frame)."""
    if not isinstance(item, BadFrame):
        gray = to_sequence_gray(item.image)
        problem = tracker.size_problem(gray)
        if problem is not None:
            item = BadFrame(item.index, item.t, item.name, problem)
    if isinstance(item, BadFrame):
        run.bad.append(f"{item.name}: {item.reason}")
        estimate = tracker.no_frame()
    else:
        estimate = tracker.update(gray)
        if anchor is not None:
            estimate = anchor.revise(tracker, item.name, estimate)
        if debug_video is not None:
            if video is None:
                video = DebugVideo(debug_video, fps, (gray.shape[1], gray.shape[0]))
            video.write(draw_overlay(item.image if item.image.ndim == 3 else gray, estimate))
    run.lost += estimate.status in ("lost", "reanchored", "no-overlap", "no-overlap-heading")
    run.no_overlap += estimate.status in ("no-overlap", "no-overlap-heading")
    run.heading_anchored += estimate.status == "no-overlap-heading"
    heading = None if estimate.heading is None else math.degrees(estimate.heading)
    run.rows.append(YawRow(item.index, item.t, math.degrees(estimate.yaw), estimate.confidence, heading))
    return video


#: std (rad) of a photograph's own heading: a fixed wing's autopilot heading and the image motion
#: agree to about 7 degrees RMS (it crabs; see docs/survey-flights.md)
METADATA_HEADING_STD = math.radians(7.0)


@dataclass
class _HeadingAnchor:
    """Re-anchors the yaw after a ``no-overlap`` frame to the heading in the photograph's metadata."""

    folder: Path
    offset: float | None = None  # photo heading minus track yaw (rad), from the first frame or initial_heading

    def heading(self, name: str) -> float | None:
        try:
            attitude = read_photo_attitude(self.folder / name)
        except DatasetError:
            return None
        return None if attitude is None else attitude.heading

    def revise(self, tracker: RelativeTracker, name: str, estimate: YawEstimate) -> YawEstimate:
        if estimate.status == "keyframe" and tracker.keyframe_count == 1 and self.offset is None:
            heading = self.heading(name)
            self.offset = None if heading is None else heading - estimate.yaw
        elif estimate.status == "no-overlap" and self.offset is not None:
            heading = self.heading(name)
            if heading is not None:
                return tracker.anchor_yaw(heading - self.offset, METADATA_HEADING_STD)
        return estimate
