"""Frame sources for ``live``: a webcam (by index) or a video file.

A video file is read frame by frame. A camera is read by a background thread that keeps only
the newest frame, so the compass always works on *now* and never on a queue of stale frames
when it is slower than the camera (what a robot needs; OpenCV's own buffer would lag).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import SourceError
from .video import open_video


class FrameSource:
    """Frames from ``cv2.VideoCapture``; ``source`` is a camera index ("0") or a video path."""

    def __init__(self, source: str, first_frame_timeout: float = 5.0, newest_only: bool | None = None):
        """``newest_only``: keep only the newest frame (default: for cameras, not for videos)."""
        self.name = source
        self.is_camera = source.isdigit()
        self.newest_only = self.is_camera if newest_only is None else newest_only
        if self.is_camera:
            self._cap = cv2.VideoCapture(int(source))
            if not self._cap.isOpened():
                raise SourceError(f"cannot open camera {source}; check the device (v4l2-ctl --list-devices lists them)")
        else:
            if not Path(source).exists():
                raise SourceError(f"video {source} does not exist; give a video file or a camera index such as 0")
            self._cap = open_video(source)
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and fps > 0 else 0.0
        self._latest: NDArray[np.uint8] | None = None
        self._fresh = threading.Condition()
        self._running = False
        self._thread: threading.Thread | None = None
        self._timeout = first_frame_timeout
        if self.newest_only:
            self._running = True
            self._thread = threading.Thread(target=self._grab_loop, name=f"camera-{source}", daemon=True)
            self._thread.start()

    def _grab_loop(self) -> None:
        while self._running:
            ok, frame = self._cap.read()
            with self._fresh:
                if not ok:
                    self._running = False
                else:
                    self._latest = cast(NDArray[np.uint8], frame)
                self._fresh.notify_all()

    def read(self) -> NDArray[np.uint8] | None:
        """The next video frame, or the newest camera frame; ``None`` when the source ends."""
        if not self.newest_only:
            ok, frame = self._cap.read()
            return cast(NDArray[np.uint8], frame) if ok and frame is not None else None
        with self._fresh:
            if not self._fresh.wait_for(lambda: self._latest is not None or not self._running, self._timeout):
                raise SourceError(f"{self.name} delivers no frames; check the device")
            latest, self._latest = self._latest, None
        return latest

    def frames(self) -> Iterator[NDArray[np.uint8]]:
        while (frame := self.read()) is not None:
            yield frame

    def close(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._cap.release()

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
