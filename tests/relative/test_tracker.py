import math

import numpy as np
import pytest

from tests.support.images import nadir_view
from viscompass.errors import ViscompassError
from viscompass.relative import KeyframeRule, RelativeTracker, TrackerSettings

BLACK = np.zeros((480, 640), np.uint8)


@pytest.mark.parametrize("method", ["pl", "affine", "phase"])
def test_a_full_turn_and_more_is_tracked_unwrapped(aerial, method):
    tracker = RelativeTracker(TrackerSettings(method=method))
    errors = []
    for k in range(96):
        truth = 4.0 * k  # 384 degrees in all
        estimate = tracker.update(nadir_view(aerial, truth, dx=20 * math.sin(k / 15), dy=15 * math.cos(k / 20)))
        errors.append(math.degrees(estimate.yaw) - truth)
    assert math.degrees(estimate.yaw) > 360.0
    assert tracker.keyframe_count >= 8  # 384 degrees at a 45-degree keyframe rule
    assert np.mean(np.abs(errors)) < (0.1 if method == "pl" else 0.3)


def test_black_frames_give_no_increment_and_no_jump(aerial):
    tracker = RelativeTracker(TrackerSettings(method="pl"))
    for k in range(5):
        tracker.update(nadir_view(aerial, 2.0 * k))
    held = tracker.update(nadir_view(aerial, 8.0)).yaw
    for _ in range(3):
        lost = tracker.update(BLACK)
        assert lost.status == "lost" and lost.confidence == 0.0 and lost.yaw == held
    back = tracker.update(nadir_view(aerial, 10.0))
    assert back.confidence > 0.5 and math.degrees(back.yaw) == pytest.approx(10.0, abs=0.05)


def test_a_long_loss_reanchors_with_confidence_zero(aerial):
    tracker = RelativeTracker(TrackerSettings(method="pl", keyframes=KeyframeRule(max_lost=3)))
    tracker.update(nadir_view(aerial, 0.0))
    tracker.update(nadir_view(aerial, 3.0))
    for _ in range(3):
        tracker.update(BLACK)
    again = tracker.update(nadir_view(aerial, 40.0))  # the rotation during the gap is unobservable
    assert again.status == "reanchored" and again.confidence == 0.0 and math.degrees(again.yaw) == pytest.approx(3.0, abs=0.05)
    after = tracker.update(nadir_view(aerial, 42.0))
    assert math.degrees(after.yaw) == pytest.approx(5.0, abs=0.05) and after.confidence > 0.5


def test_a_fresh_keyframe_takes_its_yaw_from_outside_and_tracks_on_from_it(aerial):
    tracker = RelativeTracker(TrackerSettings(method="pl", keyframes=KeyframeRule(max_lost=1)))
    tracker.update(nadir_view(aerial, 0.0))
    tracker.update(nadir_view(aerial, 3.0))
    with pytest.raises(ViscompassError, match="just taken"):
        tracker.anchor_yaw(0.5, 0.1)  # mid-track: the visual increment holds
    tracker.update(BLACK)
    tracker.update(nadir_view(aerial, 40.0))  # re-anchored: the gap's rotation is unknown
    anchored = tracker.anchor_yaw(math.radians(400.0), math.radians(7.0))  # a heading one turn off
    assert anchored.status == "no-overlap-heading" and anchored.confidence == 0.0
    assert math.degrees(anchored.yaw) == pytest.approx(40.0) and math.degrees(anchored.yaw_std) == pytest.approx(7.0)
    after = tracker.update(nadir_view(aerial, 42.0))
    assert math.degrees(after.yaw) == pytest.approx(42.0, abs=0.05) and math.degrees(after.yaw_std) > 7.0
    with pytest.raises(ViscompassError, match="finite"):
        RelativeTracker().anchor_yaw(math.nan, 0.1)


def test_black_start_waits_for_the_first_frame_with_features(aerial):
    tracker = RelativeTracker()
    first = tracker.update(BLACK)
    assert first.status == "lost" and first.confidence == 0.0 and first.yaw == 0.0
    anchor = tracker.update(nadir_view(aerial, 0.0))
    assert anchor.keyframe and anchor.yaw == 0.0


def test_initial_heading_makes_headings_absolute(aerial):
    tracker = RelativeTracker(TrackerSettings(initial_heading=math.radians(355.0)))
    tracker.update(nadir_view(aerial, 0.0))
    estimate = tracker.update(nadir_view(aerial, 10.0))
    assert math.degrees(estimate.heading) == pytest.approx(5.0, abs=0.05)


def test_frames_of_another_size_are_refused(aerial):
    tracker = RelativeTracker()
    tracker.update(nadir_view(aerial, 0.0))
    with pytest.raises(ViscompassError, match="frame is 320x240, the sequence 640x480; give frames of one size"):
        tracker.update(nadir_view(aerial, 0.0, size=(320, 240)))


def test_unknown_method_is_a_user_error():
    with pytest.raises(ViscompassError, match="unknown tracking method"):
        RelativeTracker(TrackerSettings(method="magic"))


@pytest.mark.parametrize("scenario, light", [("RcSe", "bright"), ("RcDe", "dark")])
def test_rendered_turning_flight_is_tracked_by_pl(scenario, light):
    """The issue's end-to-end check: a short rendered turning flight, mean |error| under 0.5 degree."""
    import cv2

    from viscompass.data import DEFAULT_AERIAL, DEFAULT_AERIAL_GSD, data_path
    from viscompass.io.sequences import to_sequence_gray
    from viscompass.synthetic.uav import UavSequenceSpec, render_uav_sequence

    photo = cv2.imread(str(data_path(DEFAULT_AERIAL)))
    tracker = RelativeTracker(TrackerSettings(method="pl"))
    errors, turned = [], []
    for frame in render_uav_sequence(
        photo, UavSequenceSpec(scenario=scenario, light=light, seconds=4.0, seed=3), DEFAULT_AERIAL_GSD
    ):
        estimate = tracker.update(to_sequence_gray(frame.image))
        errors.append(math.degrees(estimate.yaw - frame.yaw_rad))
        turned.append(math.degrees(frame.yaw_rad))
    assert np.ptp(turned) > 40.0  # it did turn
    assert np.mean(np.abs(errors)) < 0.5
    assert tracker.keyframe_count >= 2
