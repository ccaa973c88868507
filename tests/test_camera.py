import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from viscompass.camera import CameraModel, CameraMount
from viscompass.errors import CameraModelError


@pytest.fixture()
def cam90() -> CameraModel:
    # fx = 320 / tan(45 deg) = 320, principal point at the centre (319.5, 239.5)
    return CameraModel.from_fov(640, 480, 90.0)


def test_fov_camera_pixel_bearings_exact(cam90):
    bearing, elevation = cam90.bearings(np.array([[319.5, 239.5], [639.5, 239.5], [-0.5, 239.5], [319.5, -80.5]]))
    np.testing.assert_allclose(np.degrees(bearing), [0.0, -45.0, 45.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.degrees(elevation), [0.0, 0.0, 0.0, 45.0], atol=1e-12)
    assert cam90.hfov_deg == pytest.approx(90.0)


def test_mount_yaw_and_pitch(cam90):
    cam = cam90.with_mount(CameraMount(yaw=math.radians(30), pitch=math.radians(10)))
    bearing, elevation = cam.bearings(np.array([[319.5, 239.5]]))
    assert math.degrees(bearing[0]) == pytest.approx(30.0, abs=1e-12)
    assert math.degrees(elevation[0]) == pytest.approx(-10.0, abs=1e-12)  # pitch > 0 looks down


def test_mount_roll_turns_the_right_edge_down(cam90):
    # Roll +90 deg about the forward axis (right-hand rule): the left axis turns up, so the
    # image's right edge (the robot's -y side) looks down.
    cam = cam90.with_mount(CameraMount(roll=math.radians(90)))
    bearing, elevation = cam.bearings(np.array([[639.5, 239.5], [319.5, -80.5]]))
    assert math.degrees(elevation[0]) == pytest.approx(-45.0, abs=1e-9)
    assert math.degrees(bearing[1]) == pytest.approx(-45.0, abs=1e-9)  # and the top edge (up) looks right


def test_distortion_count_and_mount_are_checked():
    with pytest.raises(CameraModelError, match="distortion coefficients"):
        CameraModel(640, 480, (500, 0, 320, 0, 500, 240, 0, 0, 1), (0.1, 0.0, 0.0), "rational_polynomial")
    with pytest.raises(CameraModelError, match="mount"):
        CameraModel(640, 480, (500, 0, 320, 0, 500, 240, 0, 0, 1), (), "none", CameraMount(pitch=math.nan))


def test_pixel_bearing_with_plumb_bob_distortion():
    k1, k2, p1, p2, k3 = -0.25, 0.08, 0.001, -0.0015, -0.01
    fx, fy, cx, cy = 500.0, 505.0, 322.0, 241.0
    cam = CameraModel(640, 480, (fx, 0, cx, 0, fy, cy, 0, 0, 1), (k1, k2, p1, p2, k3), "plumb_bob", source="camera_info")
    # Undistorted normalised points and their distorted pixels from the plumb_bob forward model.
    xs = np.array([0.0, 0.3, -0.5, 0.2])
    ys = np.array([0.0, -0.1, 0.25, 0.35])
    r2 = xs**2 + ys**2
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = xs * radial + 2 * p1 * xs * ys + p2 * (r2 + 2 * xs**2)
    yd = ys * radial + p1 * (r2 + 2 * ys**2) + 2 * p2 * xs * ys
    pixels = np.column_stack([fx * xd + cx, fy * yd + cy])
    bearing, elevation = cam.bearings(pixels)
    np.testing.assert_allclose(bearing, np.arctan2(-xs, 1.0), atol=1e-9)
    np.testing.assert_allclose(elevation, np.arctan2(-ys, np.hypot(1.0, xs)), atol=1e-9)
    # project() is the inverse of rays()
    np.testing.assert_allclose(cam.project(cam.rays(pixels)), pixels, atol=1e-6)


def test_camera_info_yaml_round_trip(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_text(
        "image_width: 768\nimage_height: 512\ncamera_name: c\n"
        "camera_matrix: {rows: 3, cols: 3, data: [689.87, 0.0, 379.7975, 0.0, 691.04, 251.3275, 0.0, 0.0, 1.0]}\n"
        "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0.1, -0.01, 0, 0, 0]}\n"
    )
    cam = CameraModel.from_camera_info(path)
    assert (cam.width, cam.height, cam.camera_matrix[0, 0]) == (768, 512, 689.87)
    assert cam.distortion == (0.1, -0.01, 0.0, 0.0, 0.0)
    assert CameraModel.from_dict(cam.to_dict()) == cam


@pytest.mark.parametrize(
    "text, message",
    [
        ("image_width: 640\n", "missing image_height, camera_matrix"),
        ("image_width: 640\nimage_height: 480\ncamera_matrix: {data: [1, 2, 3]}\n", "9 values"),
        ("image_width: 640\nimage_height: 480\ncamera_matrix: {data: [a, 0, 1, 0, 1, 1, 0, 0, 1]}\n", "not a number"),
        ("image_width: 640\n  bad: [\n", "not valid YAML"),
        ("- just\n- a list\n", "expected a camera_info mapping"),
        (
            "image_width: 640\nimage_height: 480\ncamera_matrix: {data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n"
            "distortion_model: fisheye\n",
            "not supported",
        ),
    ],
)
def test_malformed_camera_files_are_refused(tmp_path, text, message):
    path = tmp_path / "cam.yaml"
    path.write_text(text)
    with pytest.raises(CameraModelError, match=message):
        CameraModel.from_camera_info(path)


_GOOD = "image_width: 640\nimage_height: 480\ncamera_matrix: {data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
_LAUGHS = "".join(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9) if i else ', '.join(['lol'] * 9)}]\n" for i in range(9))


@pytest.mark.parametrize(
    "text, message",
    [
        (_LAUGHS + _GOOD, r"uses a YAML alias \(\*l0 on line 2\)"),  # 9**9 lols if expanded
        ("image_width: &w 640\nimage_height: *w\ncamera_matrix: {data: [1, 0, 1, 0, 1, 1, 0, 0, 1]}\n", "YAML alias"),
        ("x: " + "[" * 50_000 + "]" * 50_000 + "\n" + _GOOD, "nests more than 32 levels of brackets deep"),
        ("".join(" " * i + f"k{i}:\n" for i in range(40)) + " " * 40 + "v\n" + _GOOD, r"nests more than 32 levels deep \(line"),
        (_GOOD.replace("640", ".inf"), "cannot convert float infinity"),
        (_GOOD.replace("640", "9" * 5000), "cannot be read"),
        (_GOOD.replace("500, 0, 320", ".nan, 0, 320"), "not finite"),
        (_GOOD.replace("0, 0, 1]", "0, 0, 1.0e+999]"), "not finite"),
        (_GOOD.replace("640", "99999999999"), "too large"),
    ],
    ids=["billion_laughs", "alias", "deep", "deep_blocks", "inf_width", "long_int", "nan_matrix", "overflow_float", "huge_width"],
)
def test_hostile_camera_files_are_refused_with_the_file_name(tmp_path, text, message):
    path = tmp_path / "cam.yaml"
    path.write_text(text)
    with pytest.raises(CameraModelError, match=message) as info:
        CameraModel.from_camera_info(path)
    assert str(path) in str(info.value) or "camera size" in str(info.value)


def test_a_camera_file_over_a_megabyte_is_refused(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_text(_GOOD + "# " + "x" * (1 << 20) + "\n")
    with pytest.raises(CameraModelError, match="more than the 1048576"):
        CameraModel.from_camera_info(path)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_a_fifo_camera_file_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "cam.yaml")
    with pytest.raises(CameraModelError, match="is a FIFO"):
        CameraModel.from_camera_info(tmp_path / "cam.yaml")


def test_camera_info_with_an_overflowing_number_is_a_camera_error():
    data = {"image_width": float("inf"), "image_height": 480, "camera_matrix": [500, 0, 320, 0, 500, 240, 0, 0, 1]}
    with pytest.raises(CameraModelError, match="malformed camera_info"):
        CameraModel.from_camera_info_dict(data)
    with pytest.raises(CameraModelError, match="malformed camera description"):
        CameraModel.from_dict({"width": float("inf"), "height": 480, "camera_matrix": [1] * 9})


def test_missing_camera_file(tmp_path):
    with pytest.raises(CameraModelError, match="does not exist"):
        CameraModel.from_camera_info(tmp_path / "nope.yaml")


def test_scaled_calibration_keeps_bearings(cam90):
    half = cam90.scaled_to(320, 240)
    b_full, _ = cam90.bearings(np.array([[639.5, 239.5]]))
    b_half, _ = half.bearings(np.array([[319.5, 119.5]]))
    assert b_half[0] == pytest.approx(b_full[0], abs=1e-12)
    with pytest.raises(CameraModelError, match="does not match the camera calibration"):
        cam90.scaled_to(640, 640)


def test_bad_fov_refused():
    with pytest.raises(CameraModelError, match="field of view"):
        CameraModel.from_fov(640, 480, 200.0)


@pytest.mark.parametrize("distortion", [(), (1e-9, 0.0, 0.0, 0.0, 0.0), (-0.2, 0.05, 0.001, -0.001, 0.0)])
def test_skew_is_inverted_with_and_without_distortion(distortion):
    """A camera matrix with skew: project() inverts rays() whatever the distortion, and a
    negligible distortion does not change the bearings (OpenCV's functions ignore skew)."""
    import dataclasses

    base = CameraModel.from_fov(320, 240, 70.0)
    matrix = np.asarray(base.matrix, dtype=np.float64).reshape(3, 3).copy()
    matrix[0, 1] = 30.0
    camera = dataclasses.replace(base, matrix=tuple(matrix.ravel()), distortion=tuple(distortion))
    pixels = np.array([[10.0, 10.0], [300.0, 200.0], [160.0, 120.0], [50.0, 220.0]])
    np.testing.assert_allclose(camera.project(camera.rays(pixels)), pixels, atol=1e-6)
    if distortion and max(abs(d) for d in distortion) < 1e-6:
        skew_only = dataclasses.replace(camera, distortion=())
        np.testing.assert_allclose(camera.bearings(pixels)[0], skew_only.bearings(pixels)[0], atol=1e-6)


@given(
    st.floats(-3.1, 3.1),
    st.floats(-1.5, 1.5),
    st.floats(-3.1, 3.1),
)
@settings(max_examples=50, deadline=None)
def test_a_mount_comes_back_from_its_rotation_and_its_optical_rotation(yaw: float, pitch: float, roll: float) -> None:
    mount = CameraMount(yaw, pitch, roll)
    for back in (
        CameraMount.from_rotation(mount.rotation()),
        CameraMount.from_optical_rotation(CameraModel.from_fov(64, 48, 60.0, mount).optical_to_base()),
    ):
        np.testing.assert_allclose(back.rotation(), mount.rotation(), atol=1e-9)
        assert back.pitch == pytest.approx(pitch, abs=1e-9)


def test_a_mount_at_gimbal_lock_keeps_its_rotation() -> None:
    mount = CameraMount(0.4, math.pi / 2, 0.0)
    np.testing.assert_allclose(CameraMount.from_rotation(mount.rotation()).rotation(), mount.rotation(), atol=1e-9)


@pytest.mark.parametrize("distortion", [(), (-0.2, 0.05, 0.001, -0.002, 0.0)])
def test_rays_are_the_normalised_optical_vectors_rotated(distortion):
    """``rays`` gives exactly (bit for bit) ``[x, y, 1] / |[x, y, 1]|`` rotated into the base frame."""
    matrix = (500.0, 0.5, 320.0, 0.0, 505.0, 240.0, 0.0, 0.0, 1.0)
    camera = CameraModel(640, 480, matrix, distortion, mount=CameraMount(0.3, 0.1, -0.05))
    points = np.random.default_rng(0).uniform(0.0, 640.0, (500, 2)).astype(np.float32)
    xy = camera.normalized_points(points)
    optical = np.column_stack([xy, np.ones(len(xy))])
    reference = (optical / np.linalg.norm(optical, axis=1, keepdims=True)) @ camera.optical_to_base().T
    assert np.array_equal(camera.rays(points), reference)
    assert camera.rays(np.zeros((0, 2))).shape == (0, 3)
