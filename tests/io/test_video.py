import os

import cv2
import numpy as np
import pytest

from viscompass import inputs
from viscompass.errors import SourceError
from viscompass.io.video import open_video


@pytest.fixture(scope="module")
def small_video(tmp_path_factory):
    path = tmp_path_factory.mktemp("v") / "small.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))
    for i in range(3):
        writer.write(np.full((48, 64, 3), 40 * i, np.uint8))
    writer.release()
    return path


def test_opens_a_video_within_the_budget(small_video):
    capture = open_video(small_video)
    try:
        ok, frame = capture.read()
        assert ok and frame.shape == (48, 64, 3)
    finally:
        capture.release()


def test_refuses_frames_over_the_pixel_budget_before_decoding(small_video, monkeypatch):
    monkeypatch.setattr(inputs, "MAX_PIXELS", 64 * 48 - 1)
    with pytest.raises(SourceError, match=r"small.avi declares 64x48 pixels .* more than the budget"):
        open_video(small_video)


def test_refuses_a_fifo_without_blocking(tmp_path):
    fifo = tmp_path / "cam.avi"
    os.mkfifo(fifo)
    with pytest.raises(SourceError, match="FIFO.*not a regular file"):
        open_video(fifo)


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(SourceError, match="does not exist"):
        open_video(tmp_path / "none.avi")
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video at all")
    with pytest.raises(SourceError, match="cannot open video"):
        open_video(junk)
