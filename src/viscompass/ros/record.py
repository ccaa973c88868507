"""Recording mode of the node: frames captured on key presses and topic triggers, saved as a map.

:func:`record_map` runs a :class:`~viscompass.ros.node.Recorder` on a transport (by default the
DDS one, ``viscompass.ros.dds.run_recorder``) until ``stop`` is set, with a thread reading key
lines (``Enter``: capture with the tf heading, ``HEADING_DEG``: capture at that heading, ``q``:
save and quit); then it builds the map of the captured frames, compacts it (unless
``keep_duplicates``) and saves it. Every capture is written at once to the dataset folder
``OUTPUT.captures`` beside the output (:func:`captures_dir`), from which
``viscompass map build`` rebuilds the map when the session ends before it is saved.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from ..absolute.feature_map import FeatureMap
from ..absolute.landmarks import finished_map
from ..absolute.mapfile import map_from_bytes, map_to_bytes
from ..atomic import write_bytes_atomic
from ..camera import CameraModel, CameraMount
from ..errors import ViscompassError
from ..io.dataset import INDEX_NAME
from .node import Recorder
from .params import NodeParams

#: ``transport(recorder, params, domain_id, stop, warn)``: feeds the recorder until ``stop`` is set.
RecorderTransport = Callable[[Recorder, NodeParams, int, threading.Event, Callable[[str], None]], None]

QUIT_KEYS = ("q", "quit", "exit")


@dataclass
class RecordRun:
    """The saved map and where it went."""

    fmap: FeatureMap
    output: Path

    @property
    def features(self) -> int:
        return len(self.fmap)

    @property
    def frames(self) -> int:
        return len(self.fmap.images)


def captures_dir(output: Path) -> Path:
    """The dataset folder of a recording's captures: ``OUT.captures`` beside ``OUT.vcmap``."""
    output = Path(output)
    return output.with_name(f"{output.stem if output.suffix else output.name}.captures")


def dds_recorder_transport(
    recorder: Recorder, params: NodeParams, domain_id: int, stop: threading.Event, warn: Callable[[str], None]
) -> None:
    """The DDS transport of recording mode (needs ``cyclonedds``, imported only here)."""
    from . import dds

    dds.run_recorder(recorder, params, domain_id, stop, warn)


def record_map(
    output: Path,
    params: NodeParams,
    domain_id: int = 0,
    *,
    camera: CameraModel | None = None,
    hfov_deg: float | None = None,
    mount: CameraMount | None = None,
    keep_duplicates: bool = False,
    keys: Iterable[str] | None = None,
    stop: threading.Event | None = None,
    transport: RecorderTransport = dds_recorder_transport,
    warn: Callable[[str], None] | None = None,
    info: Callable[[str], object] | None = None,
) -> RecordRun:
    """Record frames until ``stop`` (or a quit key), then build, finish and save the map to ``output``.

    ``camera`` (replaced by ``camera_info`` messages) and ``hfov_deg`` (sized to the first captured
    frame) are the recorder's cameras, ``mount`` its mount. ``keys``: lines of a keyboard (e.g.
    ``sys.stdin``), read in a daemon thread; when they end without a quit key, recording goes on
    on topic triggers. Refused (``ViscompassError``) without a captured frame or a camera.
    """
    warn = warn or (lambda _m: None)
    say = info or (lambda _m: None)
    stop = stop if stop is not None else threading.Event()
    captures = captures_dir(output)
    if captures.exists() and (not captures.is_dir() or any(captures.iterdir())):
        raise ViscompassError(
            f"{captures} already holds the captures of an earlier recording; rebuild its map with "
            f"'viscompass map build {captures} -o {output}', or move it away to record again"
        )
    recorder = Recorder(params, camera, warn=warn, hfov_deg=hfov_deg, mount=mount, captures_dir=captures)
    if keys is not None:
        say(
            f"recording {output}: Enter (or {params.capture_topic}) captures with the tf heading "
            f"{params.heading_frame} -> {params.base_frame}; HEADING_DEG Enter (or {params.capture_heading_topic}, rad) "
            "at a given heading; q (or Ctrl-C) saves and quits"
        )

        def read_keys() -> None:
            for line in keys:
                text = line.strip().lower()
                if text in QUIT_KEYS:
                    break
                try:
                    heading = None if text in ("", "c") else math.radians(float(text))
                except ValueError:
                    heading = math.nan
                if heading is not None and not math.isfinite(heading):
                    warn(f"{line.strip()!r} is not a heading in degrees; press Enter for the tf heading, q to quit")
                    continue
                if recorder.capture(heading):
                    say(f"captured {recorder.captured[-1][0]} at {math.degrees(recorder.captured[-1][1]):.1f} deg")
            else:
                return  # the keys ended (e.g. stdin closed under a launcher): keep running on topic triggers
            stop.set()

        threading.Thread(target=read_keys, name="record-keys", daemon=True).start()
    transport(recorder, params, domain_id, stop, warn)
    try:
        fmap = _build_and_save(recorder, output, keep_duplicates)
    except BaseException:  # a refusal, Ctrl-C or a crash during the (long) build: the frames are on disk
        if (captures / INDEX_NAME).is_file():
            warn(
                f"the map was not saved; the captured frames are kept in {captures}: "
                f"rebuild with 'viscompass map build {captures} -o {output}'"
            )
        raise
    if (captures / INDEX_NAME).is_file():
        say(f"the captured frames stay in {captures}")
    return RecordRun(fmap, Path(output))


def _build_and_save(recorder: Recorder, output: Path, keep_duplicates: bool) -> FeatureMap:
    """The recorder's finished map, saved atomically once it is known to load again."""
    fmap = finished_map(recorder.build(), compact=not keep_duplicates)
    data = map_to_bytes(fmap)
    try:  # a map that would not load again is refused, not saved
        map_from_bytes(data, origin="the recorded map")
    except ViscompassError as exc:
        raise ViscompassError(f"{exc}; not saved to {output}") from None
    write_bytes_atomic(output, data)
    return fmap


__all__ = ["RecordRun", "RecorderTransport", "captures_dir", "dds_recorder_transport", "record_map"]
