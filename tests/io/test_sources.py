import cv2
import numpy as np
import pytest

from viscompass.errors import SourceError
from viscompass.io import FrameSource


@pytest.fixture(scope="module")
def counting_video(tmp_path_factory):
    """40 frames whose brightness is 5 x the frame index."""
    path = tmp_path_factory.mktemp("v") / "count.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    for i in range(40):
        writer.write(np.full((48, 64, 3), 5 * i, np.uint8))
    writer.release()
    return path


def index_of(frame):
    return int(round(frame.mean() / 5))


def test_video_is_read_frame_by_frame(counting_video):
    with FrameSource(str(counting_video)) as source:
        assert source.fps == pytest.approx(25.0)
        assert [index_of(f) for f in source.frames()] == list(range(40))


def test_newest_only_skips_stale_frames(counting_video):
    with FrameSource(str(counting_video), newest_only=True) as source:
        first = source.read()
        assert first is not None
        source._thread.join(timeout=120.0)  # the grabber runs through the rest of the video meanwhile (slow on a loaded machine)
        newest = source.read()
        assert newest is not None and index_of(newest) == 39
        assert source.read() is None  # the source has ended, no frame is handed out twice


def test_missing_and_unopenable_sources(tmp_path):
    with pytest.raises(SourceError, match="does not exist"):
        FrameSource(str(tmp_path / "nope.avi"))
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video")
    with pytest.raises(SourceError, match="cannot open"):
        FrameSource(str(junk))
