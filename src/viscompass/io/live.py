"""``viscompass live``: the absolute compass over a live source, and recording a dataset folder from one.

:func:`live_predictions` yields one :class:`LiveRow` per frame (:func:`format_live_row` is the
printed CSV line); :func:`record_dataset` saves the current frame of the source at every heading
line read, rewriting ``index.csv`` atomically after every saved frame so that nothing is lost on a crash.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..absolute.compass import AbsoluteCompass, Prediction
from ..atomic import write_bytes_atomic
from ..camera import MAX_CAMERA_FILE_BYTES, CameraModel, camera_info_yaml
from ..errors import CameraModelError, ViscompassError
from ..inputs import read_regular_file
from .dataset import CAMERA_NAME, INDEX_NAME, DatasetEntry, load_dataset, write_index
from .predictions import heading_cell
from .sources import FrameSource

#: The header of the CSV lines of :func:`format_live_row`.
LIVE_HEADER = "frame,t,heading_deg,confidence,p_opponent_half,matches"

#: The most frames a recorded dataset folder holds.
MAX_RECORD_FRAMES = 5000

#: The words that end a recording.
QUIT_WORDS = ("q", "quit", "exit")


@dataclass(frozen=True)
class LiveRow:
    """One frame of a live run: its number, its time (s) and the prediction (``None``: it failed)."""

    frame: int
    t: float
    prediction: Prediction | None
    image: NDArray[np.uint8] | None = field(default=None, repr=False, compare=False)  # the frame, for a live view


def format_live_row(row: LiveRow) -> str:
    """The CSV line of ``row`` (no newline); a failed frame has no heading, confidence 0."""
    p = row.prediction
    if p is None:
        return f"{row.frame},{row.t:.3f},,0.000,0.500,0"
    heading = heading_cell(p.heading_deg, 2)
    return f"{row.frame},{row.t:.3f},{heading},{p.confidence:.3f},{p.estimate.p_opponent_half:.3f},{p.estimate.matches}"


def live_predictions(
    compass: AbsoluteCompass,
    source: FrameSource,
    *,
    max_frames: int | None = None,
    warn: Callable[[str], None] | None = None,
) -> Iterator[LiveRow]:
    """Predict every frame of ``source`` as it comes (at most ``max_frames``); a frame the
    compass refuses is reported through ``warn`` and yields a row without prediction.

    A video's time is its frame clock; a camera's is the wall clock (frames are dropped).
    """
    frame_no = 0
    start = time.monotonic()
    for frame in source.frames():
        t = time.monotonic() - start if source.newest_only or not source.fps else frame_no / source.fps
        try:
            prediction: Prediction | None = compass.predict(frame)
        except ViscompassError as exc:
            if warn is not None:
                warn(f"frame {frame_no}: {exc}")
            prediction = None
        yield LiveRow(frame_no, t, prediction, frame)
        frame_no += 1
        if max_frames is not None and frame_no >= max_frames:
            break


def parse_record_line(line: str) -> tuple[float, float | None, float | None]:
    """``HEADING_DEG [X Y]`` (spaces or commas) as (heading in [0, 360), x, y); ``ValueError`` else."""
    parts = line.replace(",", " ").split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"{line.strip()!r} is not 'HEADING_DEG [X Y]'") from None
    if len(values) == 1 and math.isfinite(values[0]):
        return values[0] % 360.0, None, None
    if len(values) == 3 and all(math.isfinite(v) for v in values):
        return values[0] % 360.0, values[1], values[2]
    raise ValueError(f"{line.strip()!r} is not 'HEADING_DEG [X Y]'")


@dataclass
class Recording:
    """What :func:`record_dataset` did: the frames saved now and the folder's frames in all."""

    root: Path
    saved: int = 0
    total: int = 0


def record_dataset(
    source: FrameSource,
    root: Path,
    lines: Iterable[str],
    *,
    camera_file: Path | None = None,
    hfov_deg: float | None = None,
    max_frames: int | None = None,
    on_saved: Callable[[str, float], None] | None = None,
    warn: Callable[[str], None] | None = None,
    max_total: int = MAX_RECORD_FRAMES,
) -> Recording:
    """Add frames of ``source`` to the dataset folder ``root`` (created, or extended when it has an
    ``index.csv``): each line of ``lines`` is a heading (:func:`parse_record_line`) at which the
    source's current frame is saved, ``q`` ends. ``camera_file`` is checked (it must load as a
    camera model) and copied to ``root/camera.yaml`` atomically, replacing a link there, not
    writing through it. Without one, ``hfov_deg`` (a horizontal field of view) writes an ideal
    pinhole ``root/camera.yaml`` sized to the first saved frame, so that the folder builds a map as it is;
    ``on_saved(file, heading_deg)`` follows every saved frame; at most ``max_frames`` are saved,
    and recording stops (with a warning) when the folder holds ``max_total`` frames."""
    import cv2

    warn = warn or (lambda _m: None)
    camera_yaml = None
    if camera_file is not None:  # checked before anything is written
        camera_yaml = read_regular_file(camera_file, "camera file", CameraModelError, max_bytes=MAX_CAMERA_FILE_BYTES)
        CameraModel.from_camera_info_yaml(camera_yaml, origin=f"camera file {camera_file}")
    root.mkdir(parents=True, exist_ok=True)
    entries: list[DatasetEntry] = list(load_dataset(root).entries) if (root / INDEX_NAME).is_file() else []
    if camera_yaml is not None:
        write_bytes_atomic(root / CAMERA_NAME, camera_yaml)  # os.replace: a link at the target is replaced
    taken = {e.file for e in entries}
    counter = len(entries)
    run = Recording(root)
    for line in lines:
        if line.strip().lower() in QUIT_WORDS:
            break
        if not line.strip():
            continue
        try:
            heading, x, y = parse_record_line(line)
        except ValueError as exc:
            warn(str(exc))
            continue
        if len(entries) >= max_total:
            warn(f"{root} holds the maximum of {max_total} frames; not saved, recording stops: record into another folder")
            break
        frame = source.read()
        if frame is None:
            warn("the source has no more frames")
            break
        while f"{counter:04d}.png" in taken:
            counter += 1
        name = f"{counter:04d}.png"
        ok, png = cv2.imencode(".png", frame)
        if not ok:
            warn(f"could not encode frame {counter}; not saved")
            continue
        write_bytes_atomic(root / name, png.tobytes())
        if camera_yaml is None and hfov_deg is not None and run.saved == 0:
            camera = CameraModel.from_fov(frame.shape[1], frame.shape[0], hfov_deg)
            write_bytes_atomic(root / CAMERA_NAME, camera_info_yaml(camera).encode())
        taken.add(name)
        run.saved += 1
        entries.append(DatasetEntry(name, root / name, heading, x, y))
        write_index(root, entries)
        if on_saved is not None:
            on_saved(name, heading)
        if max_frames is not None and run.saved >= max_frames:
            break
    run.total = len(entries)
    return run
