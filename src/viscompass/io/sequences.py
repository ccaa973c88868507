"""Relative sequences (``docs/conventions.md``): a video file or a folder of frames sorted by name.

Frames are yielded with their index and time ``t`` in seconds (index / fps). A frame that cannot
be read (a corrupt file in a folder) is yielded as a :class:`BadFrame`, so a run keeps going and
reports it instead of stopping or silently skipping a time step.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidImageError, SourceError, ViscompassError
from ..images import read_image, to_uint8
from .video import open_video

FRAME_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pnm")
DEFAULT_FOLDER_FPS = 30.0


@dataclass(frozen=True)
class Frame:
    index: int
    t: float
    name: str
    image: NDArray[np.uint8]


@dataclass(frozen=True)
class BadFrame:
    index: int
    t: float
    name: str
    reason: str


def to_sequence_gray(image: NDArray) -> NDArray[np.uint8]:
    """Grey uint8 without the blank-image check: a black frame is a valid, featureless frame here."""
    image = to_uint8(image)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    return np.ascontiguousarray(image)


class FrameSequence:
    """Opens ``path`` (a video file or a folder of frames); iterate for :class:`Frame` / :class:`BadFrame`."""

    def __init__(self, path: str | Path, fps: float | None = None) -> None:
        self.path = Path(path)
        if fps is not None and not (math.isfinite(fps) and fps > 0):
            raise ViscompassError(f"--fps {fps} is not positive; give the frame rate in frames per second")
        if not self.path.exists():
            raise SourceError(f"{self.path} does not exist; give a video file or a folder of frames")
        self._files: list[Path] | None = None
        self._capture: cv2.VideoCapture | None = None
        if self.path.is_dir():
            self._files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in FRAME_SUFFIXES and p.is_file())
            if not self._files:
                raise SourceError(
                    f"folder {self.path} holds no frames ({', '.join(FRAME_SUFFIXES)}); give a folder of images or a video file"
                )
            self.fps = fps or DEFAULT_FOLDER_FPS
            self.count: int | None = len(self._files)
        elif self.path.suffix.lower() in FRAME_SUFFIXES:
            raise SourceError(
                f"{self.path} is a single image; give a video file or the folder of frames it belongs to ({self.path.parent})"
            )
        else:
            capture = open_video(self.path)
            ok, first = capture.read()
            if not ok or first is None:
                capture.release()
                raise SourceError(f"video {self.path} has no readable frames; check the file")
            capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
            self._capture = capture
            container_fps = capture.get(cv2.CAP_PROP_FPS)
            self.fps = fps or (float(container_fps) if container_fps and container_fps > 0 else DEFAULT_FOLDER_FPS)
            frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
            self.count = frames if frames > 0 else None

    def __iter__(self) -> Iterator[Frame | BadFrame]:
        if self._files is not None:
            for index, file in enumerate(self._files):
                t = index / self.fps
                try:
                    yield Frame(index, t, file.name, read_image(file))
                except InvalidImageError as exc:
                    yield BadFrame(index, t, file.name, str(exc))
            return
        assert self._capture is not None
        index = 0
        while True:
            ok, image = self._capture.read()
            if not ok or image is None:
                break
            yield Frame(index, index / self.fps, str(index), cast(NDArray[np.uint8], image))  # a video's frames: 8-bit BGR
            index += 1
        if self.count is not None and index < self.count - 1:  # container counts may be one off
            reason = f"the video ends after {index} of the {self.count} frames its container lists; it is truncated or damaged"
            yield BadFrame(index, index / self.fps, str(index), reason)

    def close(self) -> None:
        if self._capture is not None:
            self._capture.release()

    def __enter__(self) -> FrameSequence:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
