"""Opening a video file for reading, with the guards of :mod:`viscompass.inputs`.

Only a regular file is handed to OpenCV (a FIFO would block FFmpeg's probe forever, a device
would never end), and a video whose frames declare more pixels than the pixel budget
(:func:`viscompass.inputs.max_pixels`) is refused from the container's header, before a frame
is decoded.
"""

from __future__ import annotations

from pathlib import Path

import cv2

from ..errors import InvalidImageError, SourceError
from ..inputs import check_pixels, stat_regular_file


def open_video(path: str | Path) -> cv2.VideoCapture:
    """A ``cv2.VideoCapture`` of the regular file ``path``, open and within the pixel budget.

    Raises :class:`SourceError` naming the file for a missing path, anything but a regular file,
    a file OpenCV cannot open, or frames over the pixel budget.
    """
    path = Path(path)
    stat_regular_file(path, "video", SourceError)
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        capture.release()
        raise SourceError(f"cannot open video {path}; check the file (a video OpenCV's FFmpeg reads) or give a folder of frames")
    width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
    height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
    try:
        check_pixels(width, height, f"video {path}")
    except InvalidImageError as exc:
        capture.release()
        raise SourceError(str(exc)) from None
    return capture
