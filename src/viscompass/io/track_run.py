"""``viscompass track``: the relative compass over a video or a folder of frames.

A frame that cannot be used (unreadable, of another size) gets no increment and confidence 0;
it is listed in :attr:`TrackRun.bad`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ViscompassError
from ..progress import Progress
from ..relative.debug_video import CODECS, DebugVideo, draw_overlay
from ..relative.tracker import RelativeTracker, TrackerSettings
from .photo_metadata import initial_heading_from_metadata as initial_heading_from_metadata_of
from .sequences import BadFrame, FrameSequence, to_sequence_gray
from .yaw_csv import YawRow


@dataclass
class TrackRun:
    """The rows of a track and its counts."""

    rows: list[YawRow] = field(default_factory=list)
    bad: list[str] = field(default_factory=list)  # "name: reason" per unusable frame
    lost: int = 0  # frames without an increment (lost or re-anchored)
    no_overlap: int = 0  # of them, frames that shared nothing with the keyframe (re-anchored at once)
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
) -> TrackRun:
    """Track ``source`` with ``method`` and the ``sparse`` mode (:data:`~viscompass.relative.SPARSE_MODES`).

    ``initial_heading`` (rad, counter-clockwise) adds the absolute heading, or
    ``initial_heading_from_metadata`` takes it from the first photograph's XMP/EXIF
    (:mod:`.photo_metadata`); ``debug_video`` writes the overlay video (removed again when the
    run fails).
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
    video: DebugVideo | None = None
    started = time.perf_counter()
    with FrameSequence(source, fps) as sequence:
        items: Iterable[Any] = sequence if progress is None else progress(sequence, f"track ({method})", sequence.count)
        try:
            for item in items:
                video = _track_item(tracker, item, run, video, debug_video, sequence.fps)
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
    tracker: RelativeTracker, item: Any, run: TrackRun, video: DebugVideo | None, debug_video: Path | None, fps: float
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
        if debug_video is not None:
            if video is None:
                video = DebugVideo(debug_video, fps, (gray.shape[1], gray.shape[0]))
            video.write(draw_overlay(item.image if item.image.ndim == 3 else gray, estimate))
    run.lost += estimate.status in ("lost", "reanchored", "no-overlap")
    run.no_overlap += estimate.status == "no-overlap"
    heading = None if estimate.heading is None else math.degrees(estimate.heading)
    run.rows.append(YawRow(item.index, item.t, math.degrees(estimate.yaw), estimate.confidence, heading))
    return video
