"""Frame sources for ``live``: a webcam (by index) or a video file."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import SourceError


class FrameSource:
    """Frames from ``cv2.VideoCapture``; ``source`` is a camera index ("0") or a video path."""

    def __init__(self, source: str):
        self.name = source
        self.is_camera = source.isdigit()
        if not self.is_camera and not Path(source).is_file():
            raise SourceError(f"video {source} does not exist; give a video file or a camera index such as 0")
        self._cap = cv2.VideoCapture(int(source) if self.is_camera else source)
        if not self._cap.isOpened():
            what = f"camera {source}" if self.is_camera else f"video {source}"
            raise SourceError(f"cannot open {what}; check the device or the file's format")
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and fps > 0 else 0.0

    def read(self) -> NDArray[np.uint8] | None:
        """The next frame, or ``None`` at the end of a video. A camera's buffered frames are
        skipped so the frame is current (robots must act on now, not on the queue)."""
        if self.is_camera:
            for _ in range(4):
                self._cap.grab()
        ok, frame = self._cap.read()
        return frame if ok and frame is not None else None

    def frames(self) -> Iterator[NDArray[np.uint8]]:
        while (frame := self.read()) is not None:
            yield frame

    def close(self) -> None:
        self._cap.release()

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
