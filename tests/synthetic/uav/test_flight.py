"""UAV sequences rendered from a real aerial photo: flights, truth, moving scenes, light and blur."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from viscompass.data import DEFAULT_AERIAL, data_path
from viscompass.errors import ViscompassError
from viscompass.synthetic.uav.flight import (
    UavSequenceSpec,
    exposure_samples,
    plan_uav_flight,
    render_uav_sequence,
    start_uav_sequence,
)

GSD = 0.10  # the shipped CC0 NEON orthophoto, metres per pixel


@pytest.fixture(scope="module")
def photo() -> np.ndarray:
    image = cv2.imread(str(data_path(DEFAULT_AERIAL)))
    assert image is not None and image.shape == (1035, 1249, 3)
    return image


# --------------------------------------------------------------------------- flights and truth


def test_truth_yaw_is_unwrapped_and_zero_at_the_first_frame(photo):
    spec = UavSequenceSpec("RcSe", seconds=20.0, fps=30.0)
    flight = plan_uav_flight((photo.shape[1], photo.shape[0]), spec, GSD)
    yaw = np.degrees(flight.truth_yaw())
    assert yaw[0] == 0.0 and len(yaw) == 600
    steps = np.diff(yaw)
    assert np.abs(steps).max() < 45.0 / 30.0  # no wrap jumps: at most 40 deg/s
    assert np.abs(steps).sum() > 300.0  # several hundred degrees turned in 20 s
    assert (steps > 0.2).any() and (steps < -0.2).any()  # it turns both ways
    rate = np.abs(steps[90:]) * 30.0
    assert np.median(rate) > 10.0


def test_hover_drift_and_wobble_are_small(photo):
    flight = plan_uav_flight((photo.shape[1], photo.shape[0]), UavSequenceSpec("ScSe"), GSD)
    tr = flight.trajectory
    assert np.degrees(np.abs(flight.truth_yaw())).max() < 1.0  # wobble < 0.5 deg either side
    assert np.hypot(tr.x, tr.y).max() <= 1.5
    assert np.degrees(np.abs(tr.roll)).max() <= 1.0 and np.degrees(np.abs(tr.pitch)).max() <= 1.0
    assert np.degrees(np.abs(tr.roll)).max() >= 0.5


def test_rotation_between_frames_equals_the_truth_yaw_difference(photo):
    """An independent check: a similarity fitted to ORB matches between two rendered frames."""
    orb = cv2.ORB_create(3000)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
    for scenario, pair in (("RcSe", (0, 12)), ("RcSe", (6, 14)), ("ScSe", (0, 9))):
        spec = UavSequenceSpec(scenario, "bright", seconds=3.0, fps=5.0)
        frames = list(render_uav_sequence(photo, spec, GSD))
        a, b = (frames[i] for i in pair)
        ka, da = orb.detectAndCompute(cv2.cvtColor(a.image, cv2.COLOR_BGR2GRAY), None)
        kb, db = orb.detectAndCompute(cv2.cvtColor(b.image, cv2.COLOR_BGR2GRAY), None)
        matches = matcher.match(da, db)
        pa = np.float32([ka[m.queryIdx].pt for m in matches])
        pb = np.float32([kb[m.trainIdx].pt for m in matches])
        m, inliers = cv2.estimateAffinePartial2D(pa, pb, method=cv2.RANSAC, ransacReprojThreshold=1.5)
        assert inliers.sum() > 100
        measured = math.degrees(math.atan2(m[1, 0], m[0, 0]))  # image y down: +angle = content turns clockwise
        truth = math.degrees(b.yaw_rad - a.yaw_rad)
        if scenario == "RcSe":
            assert abs(truth) > 5.0
        assert measured == pytest.approx(truth, abs=0.2), (scenario, pair)


def test_frames_are_deterministic_and_timed(photo):
    spec = UavSequenceSpec("RcDe", "medium", seconds=0.3, fps=10.0, size=(160, 120), seed=3)
    first = list(render_uav_sequence(photo, spec, GSD))
    again = list(render_uav_sequence(photo, spec, GSD))
    assert [f.index for f in first] == [0, 1, 2] and [f.t for f in first] == pytest.approx([0.0, 0.1, 0.2])
    assert all(np.array_equal(f.image, g.image) for f, g in zip(first, again))
    assert first[0].image.shape == (120, 160, 3) and first[0].image.dtype == np.uint8
    other = next(render_uav_sequence(photo, UavSequenceSpec("RcDe", "medium", 0.3, 10.0, (160, 120), seed=4), GSD))
    assert not np.array_equal(first[0].image, other.image)


def test_a_footprint_outside_the_photo_is_a_clear_error(photo):
    with pytest.raises(ViscompassError, match="--altitude"):
        render_uav_sequence(photo, UavSequenceSpec("RcSe", altitude_m=300.0), GSD)
    with pytest.raises(ViscompassError, match="too small"):
        render_uav_sequence(photo[:100, :100], UavSequenceSpec("RcSe"), 0.02)
    with pytest.raises(ViscompassError, match="not positive"):
        UavSequenceSpec(seconds=-1.0)
    with pytest.raises(ViscompassError, match="scenario"):
        UavSequenceSpec("Hover")


# --------------------------------------------------------------------------- dynamic scene


def test_vehicles_move_over_the_ground_and_show_in_the_frames(photo):
    spec = dict(light="bright", seconds=1.0, fps=10.0, motion_blur=False)
    static = list(render_uav_sequence(photo, UavSequenceSpec("ScSe", **spec), GSD))
    flight, frames = start_uav_sequence(photo, UavSequenceSpec("ScDe", **spec), GSD)
    dynamic = list(frames)
    assert len(flight.vehicles) >= 5 and flight.clouds is not None
    # same flight, so the scenes differ by the vehicles (and shadows) only
    changed = []
    for s, d in zip(static, dynamic):
        assert s.pose == d.pose
        diff = np.abs(s.image.astype(int) - d.image.astype(int)).max(axis=2)
        changed.append(diff > 60)
    assert all(c.sum() > 200 for c in changed)
    moved = (changed[0] & ~changed[-1]).sum()  # where a vehicle was at t=0 and is not at t=0.9 s
    assert moved > 100
    # speeds over the ground: 5-15 m/s
    for v in flight.vehicles:
        (u0, v0), (u1, v1) = v.position(0.0), v.position(0.1)
        speed = math.hypot(u1 - u0, v1 - v0) * GSD / 0.1
        assert 5.0 <= speed <= 15.0 or speed > 100.0  # (or it just started its line over)


# --------------------------------------------------------------------------- light levels


def test_rendered_light_levels_are_darker_in_order(photo):
    means = []
    for light in ("bright", "medium", "dark"):
        frame = next(render_uav_sequence(photo, UavSequenceSpec("ScSe", light, 0.1, 10.0, (160, 120)), GSD))
        means.append(frame.image.mean())
    assert means[0] > means[1] > means[2] and means[2] > 20.0


def test_turning_in_the_dark_blurs_more(photo):
    """Longer exposure in the dark: more sub-frames averaged while the UAV turns fast."""
    flights = {
        light: plan_uav_flight((photo.shape[1], photo.shape[0]), UavSequenceSpec("RcSe", light), GSD)
        for light in ("bright", "dark")
    }
    rate = np.abs(np.gradient(flights["dark"].trajectory.yaw, flights["dark"].trajectory.t))
    t = float(flights["dark"].trajectory.t[np.argmax(rate)])
    counts = {light: exposure_samples(flight, t) for light, flight in flights.items()}
    assert counts["bright"] == 1 and counts["dark"] >= 3


def test_the_agile_profile_shakes_and_turns_harder_than_the_calm_one(photo):
    calm = plan_uav_flight((1249, 1035), UavSequenceSpec("RcDe", seconds=10.0), GSD)
    agile = plan_uav_flight((1249, 1035), UavSequenceSpec("RcDe", seconds=10.0, motion="agile"), GSD)
    for flight, lo, hi in ((calm, 0.4, 1.0), (agile, 1.4, 3.0)):
        tilt = np.degrees(np.abs(np.concatenate([flight.trajectory.pitch, flight.trajectory.roll])).max())
        assert lo < tilt <= hi + 1e-9
    rate = lambda f: np.degrees(np.abs(np.diff(f.trajectory.yaw) / np.diff(f.trajectory.t))).max()  # noqa: E731
    assert rate(agile) > 1.4 * rate(calm)
    assert agile.altitude < calm.altitude  # more drift and tilt: lower, so the footprint stays in the photo


def test_consumer_sensor_frames_are_vignetted_and_named_apart(photo):
    spec = UavSequenceSpec("ScSe", seconds=0.1, motion="agile", sensor="consumer")
    assert spec.name == "ScSe-bright-agile-consumer"
    frame = next(iter(render_uav_sequence(photo, spec, GSD))).image.astype(float)
    plain = next(iter(render_uav_sequence(photo, UavSequenceSpec("ScSe", seconds=0.1, motion="agile"), GSD))).image.astype(float)
    ratio = frame.mean(axis=2) / np.maximum(plain.mean(axis=2), 1.0)
    assert np.median(ratio[:40, :40]) < 0.85 * np.median(ratio[220:260, 300:340])


@pytest.mark.parametrize("field, value", [("motion", "wild"), ("sensor", "film")])
def test_unknown_profiles_are_user_errors(field, value):
    with pytest.raises(ViscompassError, match=f"unknown {field}"):
        UavSequenceSpec(**{field: value})
