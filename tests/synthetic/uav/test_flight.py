"""UAV sequences rendered from a real aerial photo: geometry, conventions, flights, scene, light."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from viscompass.camera import CameraModel
from viscompass.data import DEFAULT_AERIAL, data_path
from viscompass.errors import ViscompassError
from viscompass.synthetic.uav.camera import UavPose, footprint, ground_to_image, photo_to_image
from viscompass.synthetic.uav.flight import (
    UavSequenceSpec,
    exposure_samples,
    plan_uav_flight,
    render_uav_sequence,
    start_uav_sequence,
)
from viscompass.synthetic.uav.scene import draw_vehicles, make_clouds, make_vehicles
from viscompass.synthetic.uav.sensor import LIGHTS, expose

GSD = 0.10  # the shipped CC0 NEON orthophoto, metres per pixel


@pytest.fixture(scope="module")
def photo() -> np.ndarray:
    image = cv2.imread(str(data_path(DEFAULT_AERIAL)))
    assert image is not None and image.shape == (1035, 1249, 3)
    return image


def project(h: np.ndarray, x: float, y: float) -> np.ndarray:
    p = h @ np.array([x, y, 1.0])
    return p[:2] / p[2]


# --------------------------------------------------------------------------- camera geometry


def test_homography_maps_a_ground_point_to_the_hand_computed_pixel():
    camera = CameraModel.from_fov(640, 480, 90.0)  # fx = fy = 320, principal point (319.5, 239.5)
    # level at (10, 5), 100 m up, facing east; the point (30, -15) is 20 m ahead and 20 m to the right
    level = UavPose(x=10.0, y=5.0, altitude=100.0, yaw=0.0)
    np.testing.assert_allclose(project(ground_to_image(camera, level), 30.0, -15.0), [383.5, 175.5], atol=1e-6)
    # facing north, the same point is 20 m behind and 20 m to the right
    north = UavPose(x=10.0, y=5.0, altitude=100.0, yaw=math.pi / 2)
    np.testing.assert_allclose(project(ground_to_image(camera, north), 30.0, -15.0), [383.5, 303.5], atol=1e-6)
    # photo 201x101 px at 0.5 m/px, centre pixel (100, 50) at the world origin: (30, -15) m is pixel (160, 80)
    h = photo_to_image(camera, level, (201, 101), 0.5)
    np.testing.assert_allclose(project(h, 160.0, 80.0), [383.5, 175.5], atol=1e-6)
    # depth is kept in the third component (100 m straight down under the camera)
    assert (ground_to_image(camera, level) @ [10.0, 5.0, 1.0])[2] == pytest.approx(100.0)


def test_ccw_yaw_moves_what_was_ahead_to_the_image_right():
    """Vehicle turns left by 90 deg: a ground point that was straight ahead (image top) is now on the right."""
    camera = CameraModel.from_fov(320, 240, 50.0)
    size = (401, 401)
    ground = np.zeros((size[1], size[0], 3), np.uint8)
    cv2.circle(ground, (260, 200), 4, (255, 255, 255), -1)  # 12 m east of the centre (0.2 m/px)
    views = {}
    for yaw_deg in (0.0, 90.0):
        pose = UavPose(0.0, 0.0, 60.0, math.radians(yaw_deg))
        views[yaw_deg] = cv2.warpPerspective(ground, photo_to_image(camera, pose, size, 0.2), (camera.width, camera.height))
    ys, xs = np.nonzero(views[0.0][..., 0] > 128)
    assert abs(xs.mean() - 159.5) < 1.0 and ys.mean() < 119.5 - 50  # straight ahead: above the centre
    ys, xs = np.nonzero(views[90.0][..., 0] > 128)
    assert xs.mean() > 159.5 + 50 and abs(ys.mean() - 119.5) < 1.0  # now on the right


def test_footprint_of_a_level_camera_is_a_centred_rectangle():
    camera = CameraModel.from_fov(640, 480, 90.0)
    h = ground_to_image(camera, UavPose(0.0, 0.0, 32.0, 0.0))
    corners = footprint(h, camera)  # ground metres of the image corners: forward is +x, image right is -y
    np.testing.assert_allclose(corners, [[24.0, 32.0], [24.0, -32.0], [-24.0, -32.0], [-24.0, 32.0]], atol=1e-9)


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


def test_vehicles_are_drawn_where_they_are():
    rng = np.random.default_rng(1)
    ground = np.full((400, 400, 3), 128, np.uint8)
    texture = rng.integers(0, 255, (400, 400, 3), dtype=np.uint8)
    (vehicle,) = make_vehicles(texture, 0.2, rng, reach_m=20.0, count=1)
    u, v = vehicle.position(0.0)
    drawn = draw_vehicles(ground.copy(), [vehicle], 0.0)
    ys, xs = np.nonzero(np.abs(drawn.astype(int) - 128).max(axis=2) > 10)
    assert abs(xs.mean() - u) < 6 and abs(ys.mean() - v) < 6


def test_cloud_shadows_darken_20_to_40_percent_and_drift():
    clouds = make_clouds(np.random.default_rng(0))
    assert 0.6 - 1e-6 <= clouds.shade.min() < 0.8 and clouds.shade.max() == pytest.approx(1.0)
    camera = CameraModel.from_fov(320, 240, 50.0)
    h = ground_to_image(camera, UavPose(0.0, 0.0, 300.0, 0.3))
    a, b = clouds.render(h, (320, 240), 0.0), clouds.render(h, (320, 240), 10.0)
    assert a.shape == (240, 320) and np.abs(a - b).max() > 0.05  # the wind moved them


# --------------------------------------------------------------------------- light levels


def test_light_levels_order_brightness_and_noise():
    flat = np.full((200, 200, 3), 128.0, np.float32)
    stats = []
    for name in ("bright", "medium", "dark"):
        out = expose(flat, LIGHTS[name], seed=1).astype(float)
        stats.append((out.mean(), out.std()))
        assert out.mean() == pytest.approx(128.0 * LIGHTS[name].brightness, abs=0.3)
        assert out.std() == pytest.approx(LIGHTS[name].noise_sigma(out.mean()), rel=0.1)
    means, sigmas = zip(*stats)
    assert means[0] > means[1] > means[2]
    assert sigmas[0] < sigmas[1] < sigmas[2]
    snr = [m / s for m, s in stats]
    assert snr[0] > snr[1] > snr[2]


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
