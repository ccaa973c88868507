"""The ``track --debug-video`` overlay: tracked points, matched segments and the current yaw."""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import ViscompassError
from ..images import draw_text_box
from .tracker import YawEstimate

CODECS = {".avi": "MJPG", ".mp4": "mp4v", ".mkv": "MJPG"}


def draw_overlay(image: NDArray[np.uint8], estimate: YawEstimate) -> NDArray[np.uint8]:
    """A BGR copy of ``image`` with the estimate's overlay and a status line."""
    canvas = cast(NDArray[np.uint8], cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)) if image.ndim == 2 else image.copy()
    for x1, y1, x2, y2 in estimate.overlay.segments:
        cv2.line(canvas, (int(round(x1)), int(round(y1))), (int(round(x2)), int(round(y2))), (0, 220, 255), 2, cv2.LINE_AA)
    for x, y in estimate.overlay.points:
        cv2.circle(canvas, (int(round(x)), int(round(y))), 3, (60, 255, 60), 1, cv2.LINE_AA)
    text = f"yaw {math.degrees(estimate.yaw):8.2f} deg  conf {estimate.confidence:.2f}  {estimate.status}"
    if estimate.heading is not None:
        text += f"  heading {math.degrees(estimate.heading):6.1f}"
    scale = canvas.shape[1] / 640.0
    return draw_text_box(canvas, [text], 0.55 * scale)


class DebugVideo:
    """A video written to a temporary file beside ``path`` and renamed into place by :meth:`close`."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int]) -> None:
        codec = CODECS.get(path.suffix.lower())
        if codec is None:
            raise ViscompassError(f"debug video {path} has an unknown extension; use one of {', '.join(CODECS)}")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
        self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter.fourcc(*codec), fps, size)
        if not self._writer.isOpened():
            raise ViscompassError(f"cannot write the debug video {path}; try the .avi extension")

    def write(self, frame: NDArray[np.uint8]) -> None:
        self._writer.write(frame)

    def close(self, keep: bool = True) -> None:
        self._writer.release()
        if keep:
            os.replace(self._tmp, self.path)
        else:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self._tmp)
