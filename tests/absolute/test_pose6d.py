"""The six-degree-of-freedom pose of a query of unknown attitude (viscompass.absolute.pose6d)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viscompass.absolute.pose3d import solve_pose3d
from viscompass.absolute.pose6d import SOLVERS, attitude_step, body_rays, heading_of, ransac_pnp, solve_pose6d
from viscompass.camera import CameraMount, rotation_zyx
from viscompass.geometry import angle_diff

FOCAL = 500.0


def view(
    rng: np.random.Generator,
    n: int,
    heading: float,
    pitch: float,
    roll: float,
    centre: np.ndarray,
    cone: float = 0.5,
    ranges: tuple[float, float] = (4.0, 15.0),
):
    """``n`` points at ``ranges`` metres in front of a camera with this attitude, within
    +-``cone`` rad, and their body-frame rays."""
    r = rng.uniform(*ranges, n)
    b = heading + rng.uniform(-cone, cone, n)
    pts = np.column_stack([centre[0] + r * np.cos(b), centre[1] + r * np.sin(b), centre[2] + rng.uniform(-1.0, 3.0, n)])
    rays = (pts - centre) @ rotation_zyx(heading, pitch, roll)  # R^T (X - C), row vectors
    return pts, rays / np.linalg.norm(rays, axis=1, keepdims=True)


def noisy(rays: np.ndarray, rng: np.random.Generator, sigma_px: float) -> np.ndarray:
    out = rays + rng.normal(0.0, sigma_px / FOCAL, rays.shape)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_tilted_camera_is_recovered_through_noise_and_outliers(solver):
    rng = np.random.default_rng(1)
    h, pitch, roll, c = 2.0, math.radians(-8.0), math.radians(4.0), np.array([1.0, -3.0, 0.4])
    pts, rays = view(rng, 60, h, pitch, roll, c)
    rays = noisy(rays, rng, 1.0)
    wrong = rng.choice(60, 20, replace=False)  # a third of the matches are wrong
    rays[wrong] = view(rng, 20, h, pitch, roll, c)[1]
    pose = solve_pose6d(pts, np.full(60, 0.01), rays, FOCAL, solver=solver)
    assert pose is not None and pose.attitude is not None and pose.attitude_cov is not None
    assert abs(math.degrees(angle_diff(pose.heading, h))) < 0.2
    assert np.linalg.norm(pose.centre - c) < 0.2
    assert abs(math.degrees(pose.attitude[0] - pitch)) < 0.3 and abs(math.degrees(pose.attitude[1] - roll)) < 0.3
    assert not pose.inliers[wrong].any() and pose.inliers.sum() >= 35
    assert 0.0 < pose.heading_std < math.radians(0.5) and 0.0 < pose.confidence <= 1.0
    assert np.all(np.linalg.eigvalsh(pose.attitude_cov) > 0)


def test_the_heading_std_covers_the_error():
    """Error within 2 sigma in at least 85 % of noisy random tilted views (the issue's target)."""
    rng = np.random.default_rng(3)
    covered = []
    for _ in range(30):
        h, c = rng.uniform(0, 2 * math.pi), rng.normal(0, 1, 3)
        pitch, roll = rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1)
        n = int(rng.integers(16, 50))
        pts, rays = view(rng, n, h, pitch, roll, c)
        rays = noisy(rays, rng, float(rng.uniform(0.5, 2.0)))
        pose = solve_pose6d(pts, np.full(n, 0.01), rays, FOCAL, seed=int(rng.integers(1000)))
        assert pose is not None
        covered.append(abs(angle_diff(pose.heading, h)) <= 2 * pose.heading_std)
    assert np.mean(covered) >= 0.85


def test_the_heading_is_the_robots_with_a_yawed_mount():
    """A camera looking 90 degrees left on the robot: the heading is the robot's, not the camera's."""
    rng = np.random.default_rng(4)
    robot, mount = 0.3, CameraMount(yaw=math.pi / 2, pitch=0.1, roll=0.0)
    c = np.zeros(3)
    pts, rays = view(rng, 40, robot + mount.yaw, mount.pitch, mount.roll, c)
    pose = solve_pose6d(pts, np.full(40, 0.01), rays, FOCAL, mount_yaw=mount.yaw)
    assert pose is not None and abs(angle_diff(pose.heading, robot)) < 1e-6


def test_base_rays_turn_back_into_the_body_frame():
    mount = CameraMount(yaw=0.2, pitch=-0.1, roll=0.05)
    body = np.array([[1.0, 0.0, 0.0], [0.6, 0.8, 0.0]])
    base = body @ rotation_zyx(mount.yaw, mount.pitch, mount.roll).T
    assert np.allclose(body_rays(base, mount), body)
    assert heading_of(rotation_zyx(0.7, 0.2, -0.1), 0.2) == pytest.approx(0.5)


def test_a_weak_geometry_gets_a_wide_heading_std():
    rng = np.random.default_rng(5)
    stds = []
    for cone, ranges in ((0.6, (4.0, 15.0)), (0.05, (10.0, 10.5))):  # a narrow cone at one distance
        pts, rays = view(rng, 40, 0.5, 0.05, 0.0, np.zeros(3), cone, ranges)
        pose = solve_pose6d(pts, np.full(40, 0.01), noisy(rays, rng, 1.0), FOCAL)
        assert pose is not None
        stds.append(pose.heading_std)
    assert stds[1] > 2 * stds[0]


def test_too_few_points_or_no_consistent_pose_give_none():
    rng = np.random.default_rng(6)
    pts, rays = view(rng, 6, 0.0, 0.0, 0.0, np.zeros(3))
    assert solve_pose6d(pts, np.full(6, 0.01), rays, FOCAL) is None
    pts, rays = view(rng, 30, 0.0, 0.0, 0.0, np.zeros(3))
    shuffled = rays[rng.permutation(30)]  # no two matches belong together
    assert solve_pose6d(pts, np.full(30, 0.01), shuffled, FOCAL) is None
    behind = -rays  # nothing in front of the camera: no image points at all
    assert ransac_pnp(pts, behind, FOCAL) is None
    with pytest.raises(ValueError, match="unknown PnP solver"):
        ransac_pnp(pts, rays, FOCAL, solver="p4p")


@pytest.mark.parametrize(("pitch_deg", "roll_deg", "within_deg"), [(0.0, 0.0, 0.03), (0.4, -0.3, 0.03), (1.5, 1.0, 0.3)])
def test_one_step_from_the_level_pose_predicts_the_six_dof_attitude(pitch_deg, roll_deg, within_deg):
    """A camera tilted from its mount, solved with the mount's attitude: one Gauss-Newton step
    predicts the tilt and its covariance the full 6-DOF solve finds (near the mount's attitude
    closely; 1.8 degrees off it falls short by a few tenths, far outside the agreement bounds)."""
    rng = np.random.default_rng(7)
    mount = CameraMount(yaw=0.3, pitch=math.radians(5.0), roll=0.0)
    h, c = 1.2, np.array([0.5, -1.0, 0.4])
    pitch, roll = mount.pitch + math.radians(pitch_deg), mount.roll + math.radians(roll_deg)
    pts, body = view(rng, 80, h + mount.yaw, pitch, roll, c)
    body = noisy(body, rng, 1.0)
    sigma = np.full(80, 0.01)
    level = solve_pose3d(pts, sigma, body @ rotation_zyx(mount.yaw, mount.pitch, mount.roll).T, FOCAL)
    free = solve_pose6d(pts, sigma, body, FOCAL, mount_yaw=mount.yaw)
    assert level is not None and free is not None and free.attitude is not None and free.attitude_cov is not None
    step = attitude_step(pts, sigma, body, FOCAL, level, mount)
    assert step is not None
    change, cov = step
    solved = np.array([free.attitude[0] - mount.pitch, free.attitude[1] - mount.roll])
    assert np.degrees(np.abs(change - solved)).max() < within_deg
    ratio = np.sqrt(np.diag(cov) / np.diag(free.attitude_cov))  # the predicted std against the solved one
    assert 0.9 < ratio.min() and ratio.max() < (1.1 if within_deg < 0.1 else 3.0)
