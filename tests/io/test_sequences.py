import cv2
import numpy as np
import pytest

from viscompass.errors import SourceError, ViscompassError
from viscompass.io.sequences import BadFrame, Frame, FrameSequence, to_sequence_gray


def frames(n: int, size=(64, 48)) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, size=(size[1], size[0], 3), dtype=np.uint8) for _ in range(n)]


def test_folder_frames_sorted_by_name_with_times_from_fps(tmp_path):
    for name, image in zip(["b.png", "a.png", "c.png"], frames(3)):
        cv2.imwrite(str(tmp_path / name), image)
    (tmp_path / "notes.txt").write_text("not a frame")
    sequence = FrameSequence(tmp_path, fps=10.0)
    items = list(sequence)
    assert [i.name for i in items] == ["a.png", "b.png", "c.png"] and sequence.count == 3
    assert [i.t for i in items] == pytest.approx([0.0, 0.1, 0.2])
    assert all(isinstance(i, Frame) for i in items)


def test_a_corrupt_frame_is_reported_and_the_rest_kept(tmp_path):
    for i, image in enumerate(frames(3)):
        cv2.imwrite(str(tmp_path / f"{i:03d}.png"), image)
    (tmp_path / "001.png").write_bytes(b"not a png")
    items = list(FrameSequence(tmp_path))
    assert isinstance(items[1], BadFrame) and "cannot be decoded" in items[1].reason
    assert isinstance(items[0], Frame) and isinstance(items[2], Frame) and items[2].t == pytest.approx(2 / 30)


def test_video_round_trip_uses_the_container_fps(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    for image in frames(5):
        writer.write(image)
    writer.release()
    sequence = FrameSequence(path)
    items = list(sequence)
    assert len(items) == 5 and sequence.fps == pytest.approx(25.0) and items[4].t == pytest.approx(4 / 25)
    assert FrameSequence(path, fps=50.0).fps == 50.0


def test_a_truncated_video_ends_with_a_bad_frame_saying_so(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    for image in frames(40):
        writer.write(image)
    writer.release()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])  # the index says 40 frames
    sequence = FrameSequence(cut)
    items = list(sequence)
    good = [i for i in items if isinstance(i, Frame)]
    if sequence.count is None or len(good) >= sequence.count - 1:
        pytest.skip("this OpenCV build reads no frame count from a cut AVI")
    assert isinstance(items[-1], BadFrame) and "truncated or damaged" in items[-1].reason
    assert len(items) == len(good) + 1


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p / "missing", "does not exist"),
        (lambda p: p, "holds no frames"),
        (lambda p: (p / "broken.mp4").write_bytes(b"garbage") and p / "broken.mp4", "cannot open video|no readable frames"),
    ],
)
def test_unusable_inputs_are_clear_errors(tmp_path, make, message):
    with pytest.raises(SourceError, match=message):
        FrameSequence(make(tmp_path))


def test_non_positive_fps_is_refused(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), frames(1)[0])
    with pytest.raises(ViscompassError, match="not positive"):
        FrameSequence(tmp_path, fps=0.0)


def test_black_frames_are_valid_grey_frames():
    grey = to_sequence_gray(np.zeros((48, 64, 3), np.uint8))
    assert grey.shape == (48, 64) and grey.max() == 0


def test_a_single_image_is_refused_with_its_folder(tmp_path):
    cv2.imwrite(str(tmp_path / "some.png"), np.full((40, 40), 90, np.uint8))
    with pytest.raises(SourceError, match=r"some.png is a single image; give a video file or the folder of frames"):
        FrameSequence(tmp_path / "some.png")
