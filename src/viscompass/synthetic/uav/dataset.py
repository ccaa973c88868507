"""UAV sequences on disk: ``DIR/<scenario>-<light>/`` with frames or a video, truth and metadata.

Layout (a relative sequence as in ``docs/conventions.md``)::

    RcDe-dark/
      frames/000000.png ...   (or .jpg)   or   sequence.mkv   (FFV1, lossless)
      truth.csv               frame,t,yaw_deg,x,y,altitude,roll_deg,pitch_deg,world_yaw_deg
      sequence.json           spec, camera, gsd, altitude, photo name, file layout

Every file is written atomically (the video to a temporary name, then renamed).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import re
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from ... import data
from ...atomic import atomic_writer, write_bytes_atomic
from ...errors import ViscompassError
from ...images import read_image
from ...progress import Progress
from .flight import LIGHT_NAMES, SCENARIOS, UavFrame, UavSequenceSpec, plan_uav_flight, start_uav_sequence

TRUTH_NAME = "truth.csv"
META_NAME = "sequence.json"
VIDEO_NAME = "sequence.mkv"
FRAMES_DIR = "frames"
TRUTH_COLUMNS = ("frame", "t", "yaw_deg", "x", "y", "altitude", "roll_deg", "pitch_deg", "world_yaw_deg")
IMAGE_FORMATS = ("png", "jpg")
_FRAME_FILE = re.compile(r"^(\d{6})\.(png|jpg)$")


def aerial_photo(path: Path | None = None, gsd: float | None = None) -> tuple[NDArray[np.uint8], float, str]:
    """The nadir ground photo to render from, as BGR, with its metres per pixel and its file name.

    Without ``path``, the shipped orthophoto (``gsd`` defaults to its 0.10 m per pixel); a photo of
    one's own needs its ``gsd``. Grey and BGRA photos are converted to BGR.
    """
    if path is None:
        path = data.data_path(data.DEFAULT_AERIAL)
        gsd = gsd if gsd is not None else data.DEFAULT_AERIAL_GSD
    elif gsd is None:
        raise ViscompassError(f"give --gsd M_PER_PX, the ground sample distance of {path}")
    if not (math.isfinite(gsd) and gsd > 0):
        raise ViscompassError(f"--gsd {gsd} is not positive; give metres per pixel > 0, e.g. 0.16")
    photo = read_image(path)
    if photo.ndim == 2 or photo.shape[2] == 4:
        photo = np.asarray(cv2.cvtColor(photo, cv2.COLOR_GRAY2BGR if photo.ndim == 2 else cv2.COLOR_BGRA2BGR), dtype=np.uint8)
    return photo, float(gsd), Path(path).name


def write_uav_sequence(
    out_dir: str | Path,
    photo_bgr: NDArray[np.uint8],
    spec: UavSequenceSpec,
    gsd_m: float,
    *,
    video: bool = False,
    image_format: str = "png",
    photo_name: str = "",
    on_frame: Callable[[UavFrame], object] | None = None,
) -> Path:
    """Render ``spec`` and write it to ``out_dir/<scenario>-<light>``; returns that folder.

    ``video=True`` writes one lossless FFV1 ``sequence.mkv`` instead of frames;
    ``image_format="jpg"`` writes JPEG frames (quality 95, about a seventh of the PNG size: the
    sensor noise does not compress). Frames of an earlier run in the same folder that this
    one does not overwrite are removed.
    """
    if image_format not in IMAGE_FORMATS:
        raise ViscompassError(f"unknown frame format {image_format!r}; give png or jpg")
    flight, frames = start_uav_sequence(photo_bgr, spec, gsd_m)
    root = Path(out_dir) / spec.name
    rows: list[UavFrame] = []

    def record(frame_iter: Iterator[UavFrame]) -> Iterator[UavFrame]:
        for frame in frame_iter:
            rows.append(frame)
            if on_frame:
                on_frame(frame)
            yield frame

    if video:
        _write_video(root / VIDEO_NAME, record(frames), spec.fps, spec.size)
    else:
        _write_frames(root / FRAMES_DIR, record(frames), image_format)
    _write_truth(root / TRUTH_NAME, rows)
    meta = {
        "format": "viscompass-uav-sequence",
        "version": 1,
        "spec": asdict(spec),
        "frames": len(rows),
        "fps": spec.fps,
        "layout": {"video": VIDEO_NAME} if video else {"frames": f"{FRAMES_DIR}/%06d.{image_format}"},
        "truth": TRUTH_NAME,
        "camera": flight.camera.to_dict(),
        "gsd_m_per_px": gsd_m,
        "altitude_m": flight.altitude,
        "photo": {"name": photo_name, "width": int(photo_bgr.shape[1]), "height": int(photo_bgr.shape[0])},
        "conventions": "yaw_deg: vehicle yaw, counter-clockwise seen from above, unwrapped, 0 at frame 0; "
        "image top = vehicle forward; x east, y north (m) from the photo centre",
    }
    write_bytes_atomic(root / META_NAME, (json.dumps(meta, indent=2) + "\n").encode())
    return root


def _write_frames(folder: Path, frames: Iterator[UavFrame], image_format: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_PNG_COMPRESSION, 1] if image_format == "png" else [cv2.IMWRITE_JPEG_QUALITY, 95]
    written = set()
    for frame in frames:
        ok, data = cv2.imencode(f".{image_format}", frame.image, params)
        if not ok:  # pragma: no cover
            raise RuntimeError(f"cannot encode frame {frame.index}")
        name = f"{frame.index:06d}.{image_format}"
        write_bytes_atomic(folder / name, data.tobytes())
        written.add(name)
    for path in folder.iterdir():  # frames of an earlier run: longer, or in the other format
        if _FRAME_FILE.match(path.name) and path.name not in written:
            path.unlink()


def _write_video(path: Path, frames: Iterator[UavFrame], fps: float, size: tuple[int, int]) -> None:
    """FFV1 (lossless) in Matroska through OpenCV's FFMPEG backend; temporary name, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    writer = cv2.VideoWriter(tmp, cv2.CAP_FFMPEG, cv2.VideoWriter.fourcc(*"FFV1"), float(fps), size)
    try:
        if not writer.isOpened():
            raise ViscompassError(f"cannot write video {path}: OpenCV has no FFMPEG FFV1 encoder here; write frames instead")
        for frame in frames:
            writer.write(frame.image)
        writer.release()
        os.replace(tmp, path)
    except BaseException:
        writer.release()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _write_truth(path: Path, frames: list[UavFrame]) -> None:
    with atomic_writer(path, "w", newline="") as handle:
        out = csv.writer(handle, lineterminator="\n")
        out.writerow(TRUTH_COLUMNS)
        for f in frames:
            p = f.pose
            out.writerow(
                [
                    f.index,
                    f"{f.t:.6f}",
                    f"{math.degrees(f.yaw_rad):.6f}",
                    f"{p.x:.4f}",
                    f"{p.y:.4f}",
                    f"{p.altitude:.4f}",
                    f"{math.degrees(p.roll):.5f}",
                    f"{math.degrees(p.pitch):.5f}",
                    f"{math.degrees(p.yaw):.6f}",
                ]
            )


def render_uav_sequences(
    out_dir: str | Path,
    *,
    scenarios: Sequence[str] | None = None,
    lights: Sequence[str] | None = None,
    seconds: float = 20.0,
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    hfov_deg: float = 50.0,
    altitude: float | None = None,
    seed: int = 0,
    motion_blur: bool = True,
    motion: str = "calm",
    sensor: str = "clean",
    photo: Path | None = None,
    gsd: float | None = None,
    video: bool = False,
    image_format: str = "png",
    progress: Progress | None = None,
) -> list[UavSequenceSpec]:
    """Render every pair of ``scenarios`` and ``lights`` (default: all) from ``photo`` (see
    :func:`aerial_photo`) into ``out_dir``, flown with the ``motion`` profile and seen through the
    ``sensor`` profile (:class:`UavSequenceSpec`); every flight's footprint is checked against the
    photo before anything is written. Returns the specs, in the order written."""

    specs = [
        UavSequenceSpec(scenario, light, seconds, fps, size, hfov_deg, altitude, seed, motion_blur, motion, sensor)
        for scenario in (SCENARIOS if scenarios is None else scenarios)
        for light in (LIGHT_NAMES if lights is None else lights)
    ]
    photo_bgr, gsd_m, photo_name = aerial_photo(photo, gsd)
    for spec in specs:  # every footprint fits before anything is written
        plan_uav_flight((photo_bgr.shape[1], photo_bgr.shape[0]), spec, gsd_m)
    total = sum(spec.frame_count for spec in specs)
    bar = iter(range(total) if progress is None else progress(range(total), "render", total))
    for spec in specs:
        write_uav_sequence(
            out_dir,
            photo_bgr,
            spec,
            gsd_m,
            video=video,
            image_format=image_format,
            photo_name=photo_name,
            on_frame=lambda _: next(bar, None),
        )
    return specs
