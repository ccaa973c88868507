"""``viscompass.io.live``: the live prediction loop and the dataset recording, without the CLI."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from tests.support.datasets import camera_yaml
from tests.support.maps import make_map
from viscompass.absolute import AbsoluteCompass
from viscompass.errors import CameraModelError, ViscompassError
from viscompass.io import load_dataset
from viscompass.io.live import LIVE_HEADER, LiveRow, format_live_row, live_predictions, parse_record_line, record_dataset
from viscompass.synthetic.panorama import render_view


class FakeSource:
    """A video-like source: a frame clock at ``fps``, frames in order."""

    newest_only = False

    def __init__(self, frames, fps=10.0):
        self._frames, self.fps = list(frames), fps

    def frames(self):
        while self._frames:
            yield self._frames.pop(0)

    def read(self):
        return self._frames.pop(0) if self._frames else None


@pytest.fixture(scope="module")
def compass(panorama, small_camera):
    return AbsoluteCompass(make_map(panorama, small_camera, [22.5 * i for i in range(16)]), camera=small_camera)


def test_live_predictions_follow_the_frames_on_the_frame_clock(compass, panorama, small_camera):
    frames = [render_view(panorama, small_camera, math.radians(h)) for h in (30.0, 120.0, 250.0)]
    rows = list(live_predictions(compass, FakeSource(frames), max_frames=2))
    assert [(r.frame, r.t) for r in rows] == [(0, 0.0), (1, 0.1)]
    for row, truth in zip(rows, (30.0, 120.0)):
        assert row.prediction is not None and row.prediction.heading_deg is not None
        assert abs((row.prediction.heading_deg - truth + 180) % 360 - 180) < 10
    assert format_live_row(rows[0]).startswith("0,0.000,")
    assert len(format_live_row(rows[0]).split(",")) == len(LIVE_HEADER.split(","))


def test_a_refused_frame_is_warned_and_gives_an_empty_row(compass):
    warnings: list[str] = []
    rows = list(live_predictions(compass, FakeSource([np.zeros((10, 10, 3), np.uint8)]), warn=warnings.append))
    assert rows == [LiveRow(0, 0.0, None)]
    assert len(warnings) == 1 and warnings[0].startswith("frame 0: ")
    assert format_live_row(rows[0]) == "0,0.000,,0.000,0.500,0"


@pytest.mark.parametrize(
    ("line", "expected"),
    [("370", (10.0, None, None)), ("-90 1 2", (270.0, 1.0, 2.0)), ("45,0.5,-1", (45.0, 0.5, -1.0))],
)
def test_record_lines_are_a_heading_and_an_optional_position(line, expected):
    assert parse_record_line(line) == expected


@pytest.mark.parametrize("line", ["north", "10 20", "nan", "1 2 inf"])
def test_a_bad_record_line_is_a_value_error(line):
    with pytest.raises(ValueError, match="is not 'HEADING_DEG"):
        parse_record_line(line)


def test_record_dataset_saves_a_frame_per_heading_and_extends_a_folder(tmp_path, small_camera):
    frames = [np.full((24, 32, 3), 40 * k, np.uint8) for k in range(4)]
    camera = tmp_path / "cam.yaml"
    camera.write_text(camera_yaml(small_camera))
    saved: list[tuple[str, float]] = []
    warnings: list[str] = []
    root = tmp_path / "rec"
    run = record_dataset(
        FakeSource(frames),
        root,
        ["10\n", "\n", "oops\n", "200 1 2\n", "q\n", "30\n"],
        camera_file=camera,
        on_saved=lambda name, heading: saved.append((name, heading)),
        warn=warnings.append,
    )
    assert (run.saved, run.total) == (2, 2)
    assert saved == [("0000.png", 10.0), ("0001.png", 200.0)]
    assert len(warnings) == 1 and "'oops'" in warnings[0]
    assert (root / "camera.yaml").read_text() == camera.read_text()
    entries = load_dataset(root).entries
    assert [(e.file, e.heading_deg, e.x, e.y) for e in entries] == [("0000.png", 10.0, None, None), ("0001.png", 200.0, 1.0, 2.0)]
    # a second session appends, at most max_frames, and stops when the source runs dry
    again = record_dataset(FakeSource(frames[:1]), root, ["5", "6", "7"], max_frames=5, warn=warnings.append)
    assert (again.saved, again.total) == (1, 3)
    assert warnings[-1] == "the source has no more frames"
    assert [e.file for e in load_dataset(root).entries] == ["0000.png", "0001.png", "0002.png"]


def test_record_dataset_stops_after_max_frames(tmp_path):
    frames = [np.zeros((8, 8, 3), np.uint8)] * 3
    run = record_dataset(FakeSource(frames), tmp_path / "rec", ["1", "2", "3"], max_frames=1)
    assert (run.saved, run.total) == (1, 1)


def test_record_dataset_stops_at_the_cap_of_the_folder(tmp_path):
    frames = [np.zeros((8, 8, 3), np.uint8)] * 3
    warnings: list[str] = []
    run = record_dataset(FakeSource(frames), tmp_path / "rec", ["1", "2", "3"], max_total=2, warn=warnings.append)
    assert (run.saved, run.total) == (2, 2)
    assert len(warnings) == 1 and "maximum of 2 frames" in warnings[0]


def test_a_missing_camera_file_is_refused(tmp_path):
    with pytest.raises(ViscompassError, match="does not exist"):
        record_dataset(FakeSource([]), tmp_path / "rec", [], camera_file=tmp_path / "missing.yaml")


def test_a_camera_file_that_is_not_a_camera_is_refused_before_anything_is_written(tmp_path):
    bad = tmp_path / "cam.yaml"
    bad.write_text("a: &a [1, 2]\nb: [*a, *a]\n")
    with pytest.raises(CameraModelError, match="YAML alias"):
        record_dataset(FakeSource([]), tmp_path / "rec", [], camera_file=bad)
    assert not (tmp_path / "rec").exists()
    bad.write_text("image_width: 640\n")
    with pytest.raises(CameraModelError, match="missing image_height"):
        record_dataset(FakeSource([]), tmp_path / "rec", [], camera_file=bad)


def test_the_camera_copy_replaces_a_link_instead_of_writing_through_it(tmp_path, small_camera):
    camera = tmp_path / "cam.yaml"
    camera.write_text(camera_yaml(small_camera))
    outside = tmp_path / "outside.txt"
    outside.write_text("precious")
    root = tmp_path / "rec"
    root.mkdir()
    (root / "camera.yaml").symlink_to(outside)
    record_dataset(FakeSource([]), root, [], camera_file=camera)
    assert outside.read_text() == "precious"
    assert not (root / "camera.yaml").is_symlink()
    assert (root / "camera.yaml").read_text() == camera.read_text()
    assert [p.name for p in root.iterdir()] == ["camera.yaml"]  # no temporary file left


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_a_fifo_camera_file_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "cam.yaml")
    with pytest.raises(CameraModelError, match="is a FIFO"):
        record_dataset(FakeSource([]), tmp_path / "rec", [], camera_file=tmp_path / "cam.yaml")
