"""``bag map``: a feature map from a bag's frames and a heading source (tf, a pose topic, a CSV).

Frames are kept when a heading lies within ``max_gap`` of them and, with ``step_deg``, when
that heading is ``step_deg`` from every frame kept before.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..absolute.feature_map import FeatureMap, MapView, build_feature_map
from ..absolute.landmarks import finished_map
from ..camera import CameraModel, CameraMount
from ..errors import BagError, ViscompassError
from ..features import FeatureDetector
from ..geometry import angle_diff
from ..progress import Progress
from . import bag_headings, bags
from .bag_headings import HeadingTrack


@dataclass(frozen=True)
class MapOptions:
    """Which frames of a bag make the map.

    heading_from : tf, tf:PARENT:CHILD, a pose topic, or a CSV ``t,heading_deg``.
    step_deg : keep a frame when its heading is this far from all kept (0: all).
    max_gap : longest time from a frame to the nearest heading sample (s).
    position : field position of the recording (m).
    compact : merge the copies of a landmark seen in overlapping views.
    """

    image_topic: str
    heading_from: str
    step_deg: float = 10.0
    max_gap: float = 0.25
    position: tuple[float, ...] | None = None
    camera_info_topic: str | None = None
    mount: CameraMount | None = None
    compact: bool = True
    #: a camera on a moving head: each frame's mount from the bag's tf (``base_frame`` <- the
    #: image's frame_id; ``None``: base_footprint or base_link), within ``tf_max_gap`` s
    mount_from_tf: bool = False
    base_frame: str | None = None
    tf_max_gap: float = 0.1

    def __post_init__(self) -> None:
        if self.step_deg < 0:
            raise ViscompassError("--step-deg must be >= 0")


@dataclass(frozen=True)
class KeptFrame:
    name: str  # topic#index@t
    heading: float  # rad: the camera's (the base's plus the head's pan, with a mount from tf)
    image: Any
    attitude: tuple[float, float] | None = None  # the camera's (pitch, roll), rad, with a mount from tf


@dataclass(frozen=True)
class BagMap:
    """The map built from a bag and what went into it."""

    fmap: FeatureMap
    frames: int  # frames in the map
    skipped: int  # frames without an image or a heading
    track_skipped: int  # messages of the heading source that could not be used
    damaged: str = ""  # why the bag could not be read to its end (the map has what came before)


def select_frames(
    frames: Iterable[bags.BagFrame],
    track: HeadingTrack,
    options: MapOptions,
    warn: Callable[[str], None],
    mounts: bag_headings.BagMounts | None = None,
) -> tuple[list[KeptFrame], int]:
    """The frames to map (see the module) and how many were skipped (each reported to ``warn``).

    With ``mounts`` each frame's camera attitude comes from tf: the kept frame's heading is the
    camera's (``base heading + mount yaw``) and its attitude the mount's pitch and roll, so
    ``Rz(heading) Ry(pitch) Rx(roll)`` is the camera's rotation in the field either way.
    """
    kept: list[KeptFrame] = []
    skipped = 0
    step = math.radians(options.step_deg)
    for frame in frames:
        if frame.image is None:
            skipped += 1
            warn(frame.error)
            continue
        heading = track.heading_at(frame.t)
        if heading is None:
            skipped += 1
            warn(
                f"frame {frame.index} (t={frame.t:.3f} s): no heading from {track.description} within "
                f"{options.max_gap} s; record the heading source or raise --max-gap"
            )
            continue
        attitude = None
        if mounts is not None:
            mount, why = mounts.at(frame.frame_id, frame.t)
            if mount is None:
                skipped += 1
                warn(f"frame {frame.index} (t={frame.t:.3f} s): {why}")
                continue
            heading, attitude = heading + mount.yaw, (mount.pitch, mount.roll)
        if options.step_deg > 0 and any(abs(float(angle_diff(heading, k.heading))) < step for k in kept):
            continue
        kept.append(KeptFrame(f"{options.image_topic}#{frame.index}@{frame.t:.6f}", heading, frame.image, attitude))
    return kept, skipped


def build_bag_map(
    bag: Path,
    detector: FeatureDetector,
    *,
    options: MapOptions,
    camera_for_size: Callable[[tuple[int, int]], CameraModel] | None = None,
    progress: Progress | None = None,
    warn: Callable[[str], None] | None = None,
    info: Callable[[str], None] | None = None,
) -> BagMap:
    """The map of ``bag``'s frames; the camera is ``camera_for_size((width, height))`` when
    given (e.g. ``--camera``, ``--hfov``), else the bag's ``camera_info``."""
    warn = warn or (lambda _m: None)
    damage: list[bags.DamagedBagError] = []
    with bags.open_bag(bag) as reader:
        topic = bags.require_topic(reader, options.image_topic, bags.IMAGE_TYPES, "image")
        track = bag_headings.heading_track(reader, options.heading_from, options.max_gap, damage.append)
        if track.skipped:
            warn(f"{track.skipped} messages of {track.description} could not be read or hold no orientation; skipped")
        mounts = bag_headings.BagMounts(reader, options.base_frame, options.tf_max_gap) if options.mount_from_tf else None
        camera = None if camera_for_size is not None else _bag_camera(reader, options, info)
        frames: Iterable[bags.BagFrame] = bags.iter_frames(reader, options.image_topic, damage.append)
        if progress is not None:
            frames = progress(frames, "bag frames", topic.msgcount)
        kept, skipped = select_frames(frames, track, options, warn, mounts)
    if not kept:
        why = f"; {damage[0]}" if damage else "; see the warnings above"
        raise BagError(f"no frame of {options.image_topic} has an image and a heading{why}")
    if camera is None:
        assert camera_for_size is not None
        camera = camera_for_size((kept[0].image.shape[1], kept[0].image.shape[0]))
    x, y = (options.position[0], options.position[1]) if options.position else (None, None)
    views = [MapView(k.name, k.heading, _loader(k.image), x, y, k.attitude) for k in kept]
    fmap = build_feature_map(views, detector, camera, source=str(Path(bag).resolve()))
    damaged = str(min(damage, key=lambda d: d.after)) if damage else ""
    return BagMap(finished_map(fmap, compact=options.compact), len(kept), skipped, track.skipped, damaged)


def _loader(image: Any) -> Callable[[], Any]:
    return lambda: image


def _bag_camera(reader: Any, options: MapOptions, info: Callable[[str], None] | None) -> CameraModel:
    found = bags.bag_camera(reader, options.image_topic, options.camera_info_topic, options.mount)
    if found is None:
        raise BagError(
            f"no camera for {options.image_topic}: the bag has no camera_info topic; "
            "give --camera-info-topic, --camera YAML or --hfov DEG"
        )
    topic, camera = found
    if info is not None:
        info(f"camera from {topic}: {camera.width}x{camera.height}, hfov {camera.hfov_deg:.1f} deg")
    return camera
