"""3-D map points and the gravity-aware camera pose (viscompass.absolute.pose3d)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viscompass.absolute.feature_map import FeatureMap, LandmarkTable, MapImage
from viscompass.absolute.pose3d import solve_pose3d, triangulate_tracks, upright_p2p
from viscompass.camera import CameraModel
from viscompass.geometry import angle_diff

FOCAL = 500.0


def levelled_rays(xyz: np.ndarray, heading: float, centre: np.ndarray) -> np.ndarray:
    """Rz(-heading) (X - C), normalised: what a levelled camera at ``centre`` sees."""
    c, s = math.cos(heading), math.sin(heading)
    rel = xyz - centre
    rays = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1], rel[:, 2]])
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def scene(
    rng: np.random.Generator,
    n: int,
    heading: float,
    centre: np.ndarray,
    cone: float = 0.5,
    ranges: tuple[float, float] = (4.0, 15.0),
) -> np.ndarray:
    """``n`` points at ``ranges`` metres in front of the camera, within +-``cone`` rad, -1 to 3 m high."""
    r = rng.uniform(*ranges, n)
    b = heading + rng.uniform(-cone, cone, n)
    return np.column_stack([centre[0] + r * np.cos(b), centre[1] + r * np.sin(b), rng.uniform(-1.0, 3.0, n)])


def perturbed(rays: np.ndarray, rng: np.random.Generator, sigma_px: float) -> np.ndarray:
    noisy = rays + rng.normal(0.0, sigma_px / FOCAL, rays.shape)
    return noisy / np.linalg.norm(noisy, axis=1, keepdims=True)


def test_upright_p2p_has_the_true_pose_among_its_solutions():
    rng = np.random.default_rng(1)
    for _ in range(20):
        h, c = rng.uniform(0, 2 * math.pi), rng.normal(0, 2, 3)
        pts = scene(rng, 2, h, c)
        rays = levelled_rays(pts, h, c)
        hs, cs = upright_p2p(pts[:1], pts[1:], rays[:1], rays[1:])
        assert any(abs(angle_diff(a, h)) < 1e-8 and np.allclose(b, c, atol=1e-7) for a, b in zip(hs, cs))


def test_upright_p2p_drops_degenerate_samples():
    pts = np.array([[5.0, 0.0, 0.0], [5.0, 0.0, 0.0]])  # one point twice: nothing is determined
    rays = levelled_rays(pts, 0.0, np.zeros(3))
    hs, cs = upright_p2p(pts[:1], pts[1:], rays[:1], rays[1:])
    assert hs.size == cs.shape[0] and np.all(np.isfinite(hs))


def test_solve_pose3d_recovers_the_pose_through_noise_and_outliers():
    rng = np.random.default_rng(2)
    h, c = 2.0, np.array([1.0, -3.0, 0.4])
    pts = scene(rng, 60, h, c)
    rays = perturbed(levelled_rays(pts, h, c), rng, 1.0)
    wrong = rng.choice(60, 20, replace=False)  # a third of the matches are wrong
    rays[wrong] = levelled_rays(scene(rng, 20, h, c), h, c)
    pose = solve_pose3d(pts, np.full(60, 0.01), rays, FOCAL)
    assert pose is not None
    assert abs(math.degrees(angle_diff(pose.heading, h))) < 0.2
    assert np.linalg.norm(pose.centre - c) < 0.2
    assert not pose.inliers[wrong].any() and pose.inliers.sum() >= 35
    assert 0.0 < pose.confidence <= 1.0 and 0.0 < pose.heading_std < math.radians(0.5)


def test_the_heading_std_covers_the_error():
    """Error within 2 sigma in at least 85 % of noisy random scenes (the issue's honesty target)."""
    rng = np.random.default_rng(3)
    covered = []
    for _ in range(30):
        h, c = rng.uniform(0, 2 * math.pi), rng.normal(0, 1, 3)
        n = int(rng.integers(14, 40))
        pts = scene(rng, n, h, c)
        rays = perturbed(levelled_rays(pts, h, c), rng, float(rng.uniform(0.5, 2.0)))
        pose = solve_pose3d(pts, np.full(n, 0.01), rays, FOCAL, seed=int(rng.integers(1000)))
        assert pose is not None
        covered.append(abs(angle_diff(pose.heading, h)) <= 2 * pose.heading_std)
    assert np.mean(covered) >= 0.85


def test_a_weak_geometry_gets_a_wide_heading_std():
    rng = np.random.default_rng(4)
    h, c = 0.5, np.zeros(3)
    stds = []
    for cone, ranges in ((0.5, (4.0, 15.0)), (0.05, (10.0, 10.5))):  # a narrow cone at one distance:
        pts = scene(rng, 30, h, c, cone, ranges)  # turning and stepping sideways look alike
        rays = perturbed(levelled_rays(pts, h, c), rng, 1.0)
        pose = solve_pose3d(pts, np.full(30, 0.01), rays, FOCAL)
        assert pose is not None
        stds.append(pose.heading_std)
    assert stds[1] > 2 * stds[0]


def test_too_few_points_give_no_pose():
    rng = np.random.default_rng(5)
    pts = scene(rng, 5, 0.0, np.zeros(3))
    assert solve_pose3d(pts, np.full(5, 0.01), levelled_rays(pts, 0.0, np.zeros(3)), FOCAL) is None


def _track_map(points: np.ndarray, centres: list[tuple[float, float, float]], camera: CameraModel | None = None) -> FeatureMap:
    """A map where every point is seen once from every centre (one landmark per point)."""
    rows = [(p, k) for p in range(len(points)) for k in range(len(centres))]
    d = np.array([points[p] - np.array(centres[k]) for p, k in rows])
    n = len(rows)
    return FeatureMap(
        {"name": "orb"},
        np.zeros((n, 32), np.uint8),
        np.arctan2(d[:, 1], d[:, 0]) % (2 * math.pi),
        np.zeros(n, np.float32),
        np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])).astype(np.float32),
        np.zeros((n, 2), np.float32),
        np.array([k for _, k in rows], np.int32),
        [MapImage(str(k), 0.0, x, y, z=z) for k, (x, y, z) in enumerate(centres)],
        [camera or CameraModel.from_fov(64, 48, 90.0)],
        landmarks=LandmarkTable(
            np.array([p for p, _ in rows], np.int32), points[:, :2], np.zeros((len(points), 3)), np.full(len(points), 2, np.int32)
        ),
    )


def test_triangulate_tracks_puts_the_points_where_they_are_with_the_camera_heights():
    points = np.array([[5.0, 1.0, 2.0], [6.0, -2.0, -0.5], [4.0, 3.0, 1.0]])
    fmap = _track_map(points, [(0.0, 0.0, 0.5), (0.0, 2.0, 1.5), (-1.0, 1.0, 1.0)])
    mp = triangulate_tracks(fmap)
    assert len(mp) == 3 and np.allclose(mp.xyz, points, atol=1e-9)
    assert mp.ids.tolist() == np.repeat([0, 1, 2], 3).tolist()
    assert np.all(mp.sigma > 0)


def test_a_map_recorded_tilted_keeps_its_tracks_with_wider_points():
    """The second image was pitched 3 degrees more than the map assumes (a hand-held camera, no
    attitude recorded): its rays miss their points by ~20 px, far beyond the 1 px of a detection.
    The map's own ray noise scales the 3-sigma test and the points' sigma (pose3d.ray_scale)."""
    from dataclasses import replace

    rng = np.random.default_rng(8)
    points = np.column_stack([rng.uniform(6, 12, 30), rng.uniform(-3, 3, 30), rng.uniform(-1, 2, 30)])
    camera = CameraModel.from_fov(640, 480, 70.0)
    exact = _track_map(points, [(0.0, 0.0, 0.0), (0.0, 1.5, 0.0)], camera)
    pitch_error = np.where(exact.image_ids == 1, math.radians(3.0), 0.0)
    tilted = replace(exact, elevations=(exact.elevations + pitch_error).astype(np.float32))
    fit, wrong = triangulate_tracks(exact), triangulate_tracks(tilted)
    assert len(fit) == 30 and len(wrong) >= 27  # without the scale: none within 3 sigma of 1 px
    err = np.linalg.norm(wrong.xyz - points[np.flatnonzero(wrong.ids[::2] >= 0)], axis=1)  # rows: 2 per point
    assert np.median(err / wrong.sigma) < 3.0  # the sigma covers what the tilt did
    assert np.median(wrong.sigma) > 10 * np.median(fit.sigma)


def test_triangulate_tracks_drops_parallel_rays_and_points_behind():
    points = np.array([[50.0, 0.0, 0.0], [5.0, 1.0, 0.0]])
    fmap = _track_map(points, [(0.0, 0.0, 0.0), (0.0, 1.0, 0.0)])  # the far point's rays cross at 1.1 degrees
    mp = triangulate_tracks(fmap)
    assert len(mp) == 1 and np.allclose(mp.xyz[0], points[1], atol=1e-6)
    assert mp.ids.tolist() == [-1, -1, 0, 0]


@pytest.mark.parametrize("landmarks", [None, LandmarkTable.empty(0)])
def test_a_map_without_landmarks_has_no_points(landmarks):
    fmap = FeatureMap(
        {"name": "orb"},
        np.zeros((0, 32), np.uint8),
        np.zeros(0),
        np.zeros(0, np.float32),
        np.zeros(0, np.float32),
        np.zeros((0, 2), np.float32),
        np.zeros(0, np.int32),
        [MapImage("a", 0.0)],
        [CameraModel.from_fov(64, 48, 90.0)],
        landmarks=landmarks,
    )
    assert len(triangulate_tracks(fmap)) == 0


def test_a_position_prior_pulls_a_weak_fix_towards_it():
    rng = np.random.default_rng(6)
    h, c = 0.5, np.zeros(3)
    pts = scene(rng, 20, h, c, 0.05, (10.0, 10.5))  # a narrow cone: the position is poorly fixed
    rays = perturbed(levelled_rays(pts, h, c), rng, 1.0)
    free = solve_pose3d(pts, np.full(20, 0.01), rays, FOCAL)
    held = solve_pose3d(pts, np.full(20, 0.01), rays, FOCAL, prior=(0.0, 0.0, 0.01))
    assert free is not None and held is not None
    assert np.hypot(*held.centre[:2]) < 0.03 and held.cov[1, 1] < free.cov[1, 1] / 4
