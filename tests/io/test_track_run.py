"""``viscompass.io.track_run``: the relative compass over a folder of frames, without the CLI."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from tests.support.images import nadir_view
from tests.support.photos import photo_jpeg
from viscompass.data import DEFAULT_AERIAL, data_path
from viscompass.errors import ViscompassError
from viscompass.io import track_sequence

YAWS = [8.0 * math.sin(k / 4.0) for k in range(10)]


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    photo = cv2.imread(str(data_path(DEFAULT_AERIAL)))
    root = tmp_path_factory.mktemp("frames")
    for k, yaw in enumerate(YAWS):
        cv2.imwrite(str(root / f"{k:05d}.png"), nadir_view(photo, yaw, dx=2.0 * k, size=(320, 240)))
    return root


def test_track_sequence_follows_the_yaw_and_adds_the_heading(frames):
    seen: list[tuple[str, int | None]] = []

    def progress(items, desc, total):
        seen.append((desc, total))
        return iter(items)

    run = track_sequence(frames, fps=10.0, initial_heading=math.radians(350.0), progress=progress)
    assert seen == [("track (pl)", len(YAWS))]
    assert [r.frame for r in run.rows] == list(range(len(YAWS)))
    assert run.rows[1].t == pytest.approx(0.1)
    assert max(abs(r.yaw_deg - y) for r, y in zip(run.rows, YAWS)) < 0.3
    assert run.rows[4].heading_deg == pytest.approx((350.0 + run.rows[4].yaw_deg) % 360.0, abs=1e-6)
    assert run.bad == [] and run.lost == 0 and run.keyframes >= 1 and run.elapsed_s > 0


def test_bad_frames_are_listed_and_get_no_increment(frames, tmp_path):
    for src in sorted(frames.iterdir())[:5]:
        (tmp_path / src.name).write_bytes(src.read_bytes())
    (tmp_path / "00002.png").write_bytes(b"broken")
    cv2.imwrite(str(tmp_path / "00004.png"), np.zeros((50, 60, 3), np.uint8))
    run = track_sequence(tmp_path, method="phase")
    assert len(run.rows) == 5 and len(run.bad) == 2
    assert run.bad[0].startswith("00002.png: ") and run.bad[1].startswith("00004.png: ")
    assert run.rows[2].confidence == 0.0 and run.rows[2].yaw_deg == run.rows[1].yaw_deg
    assert run.rows[0].heading_deg is None


def test_the_debug_video_has_every_frame(frames, tmp_path):
    video = tmp_path / "debug.avi"
    track_sequence(frames, debug_video=video)
    assert int(cv2.VideoCapture(str(video)).get(cv2.CAP_PROP_FRAME_COUNT)) == len(YAWS)


def test_bad_options_are_refused_before_reading(tmp_path):
    with pytest.raises(ViscompassError, match="--initial-heading must be a finite"):
        track_sequence(tmp_path / "missing", initial_heading=math.inf)
    with pytest.raises(ViscompassError, match="unknown extension"):
        track_sequence(tmp_path / "missing", debug_video=tmp_path / "v.gif")


def test_a_survey_folder_counts_the_frames_that_share_nothing(tmp_path):
    photo = cv2.imread(str(data_path(DEFAULT_AERIAL)))
    views = [(0.0, -300.0, -260.0), (35.0, -200.0, -220.0), (35.0, 300.0, 260.0), (60.0, 330.0, 200.0)]
    for k, (yaw, dx, dy) in enumerate(views):
        cv2.imwrite(str(tmp_path / f"{k:02d}.jpg"), nadir_view(photo, yaw, dx=dx, dy=dy))
    run = track_sequence(tmp_path, sparse="on")
    assert run.no_overlap == 1 and run.lost == 1  # frame 2 is elsewhere on the field: re-anchored there
    assert [r.confidence > 0.3 for r in run.rows] == [True, True, False, True]
    assert run.rows[1].yaw_deg == pytest.approx(35.0, abs=0.3)
    assert run.rows[3].yaw_deg - run.rows[2].yaw_deg == pytest.approx(25.0, abs=0.3)


def _survey_jpegs(folder, views, compass=None):
    photo = cv2.imread(str(data_path(DEFAULT_AERIAL)))
    for k, (yaw, dx, dy) in enumerate(views):
        rgb = cv2.cvtColor(nadir_view(photo, yaw, dx=dx, dy=dy), cv2.COLOR_BGR2RGB)
        attributes = None if compass is None else {"drone-dji:FlightYawDegree": f"{compass[k]:+.2f}"}
        photo_jpeg(folder / f"{k:02d}.jpg", attributes, pixels=rgb)


# frame 2 is elsewhere on the field and turned by 45 degrees more than frame 1: nothing to bridge it visually
TURN = [(0.0, -300.0, -260.0), (35.0, -200.0, -220.0), (80.0, 300.0, 260.0), (105.0, 330.0, 200.0)]


def test_after_a_turn_without_overlap_the_yaw_is_re_anchored_to_the_photos_heading(tmp_path):
    compass = [20.0 - yaw for yaw, _, _ in TURN]  # clockwise from north: heading = 70 deg + yaw
    compass[2] += 3.0  # the autopilot's heading is off by a few degrees: it is taken as written
    _survey_jpegs(tmp_path, TURN, compass)
    run = track_sequence(tmp_path, sparse="on")
    assert run.no_overlap == 1 and run.heading_anchored == 1
    yaws = [r.yaw_deg for r in run.rows]
    assert yaws[1] == pytest.approx(35.0, abs=0.3)
    assert yaws[2] == pytest.approx(80.0 - 3.0, abs=1e-6)  # from the metadata, not the repeated 35
    assert yaws[3] - yaws[2] == pytest.approx(25.0, abs=0.3)  # and tracked visually from there
    assert run.rows[2].confidence == 0.0
    with_heading = track_sequence(tmp_path, sparse="on", initial_heading=math.radians(70.0))
    assert with_heading.rows[2].heading_deg == pytest.approx(70.0 + 77.0, abs=1e-6)
    plain = track_sequence(tmp_path, sparse="on", anchor_to_metadata=False)
    assert plain.heading_anchored == 0 and plain.rows[2].yaw_deg == pytest.approx(35.0, abs=0.3)


def test_without_a_heading_in_the_photos_the_turn_is_only_counted(tmp_path):
    _survey_jpegs(tmp_path, TURN)
    run = track_sequence(tmp_path, sparse="on")
    assert run.no_overlap == 1 and run.heading_anchored == 0
    assert run.rows[2].yaw_deg == pytest.approx(run.rows[1].yaw_deg)
