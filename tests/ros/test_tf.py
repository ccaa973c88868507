"""The tf buffer: interpolated yaw lookups, a bounded history, thread safety."""

import math
import threading

import numpy as np
import pytest

from viscompass.camera import CameraModel
from viscompass.errors import ViscompassError
from viscompass.ros.rosmsg import quaternion_from_yaw, yaw_from_quaternion
from viscompass.ros.tf import TfBuffer, slerp


def test_lookup_interpolates_and_a_live_buffer_forgets_old_samples() -> None:
    tf = TfBuffer(max_gap=0.5, history=2.0)
    for k in range(101):  # 10 s at 10 Hz, turning 1 degree per sample
        tf.add("odom", "base_link", 0.1 * k, quaternion_from_yaw(math.radians(k)))
    assert math.degrees(tf.yaw("odom", "base_link", 9.55)) == pytest.approx(95.5, abs=1e-6)
    assert tf.yaw("odom", "base_link", 5.0) is None  # older than the 2 s kept
    assert len(tf._edges["base_link"].times) == 21


def test_lookups_while_another_thread_adds() -> None:
    tf = TfBuffer(max_gap=0.5, history=1.0)
    stop, errors = threading.Event(), []
    tf.add("odom", "base_link", 0.0, quaternion_from_yaw(0.0))  # connected before the race starts

    def writer() -> None:
        k = 0
        while not stop.is_set():
            tf.add("odom", "base_link", 0.01 * k, quaternion_from_yaw(0.0))
            k += 1

    thread = threading.Thread(target=writer)
    thread.start()
    try:
        for _ in range(20000):
            try:
                tf.yaw("odom", "base_link", 0.0)
            except Exception as exc:  # noqa: BLE001 - the test looks for any
                errors.append(exc)
    finally:
        stop.set()
        thread.join()
    assert errors == []


def _q(axis: str, angle: float) -> tuple[float, float, float, float]:
    s, c = math.sin(angle / 2), math.cos(angle / 2)
    return {"z": (0.0, 0.0, s, c), "y": (0.0, s, 0.0, c)}[axis]


def _head(pan_deg: list[float], tilt_deg: list[float], times: list[float]) -> TfBuffer:
    """base_footprint -> head_pan (yaw) -> head_tilt (pitch) -> camera_optical (static)."""
    tf = TfBuffer(max_gap=0.05)
    for t, pan, tilt in zip(times, pan_deg, tilt_deg):
        tf.add("base_footprint", "head_pan", t, _q("z", math.radians(pan)))
        tf.add("head_pan", "head_tilt", t, _q("y", math.radians(tilt)))
    tf.add("head_tilt", "camera_optical", 0.0, (-0.5, 0.5, -0.5, 0.5), static=True)
    return tf


def test_the_mount_of_a_panning_tilting_head_is_interpolated_at_the_stamp() -> None:
    tf = _head([-60.0, 60.0], [0.0, 30.0], [1.0, 1.1])
    mount = tf.mount("base_footprint", "/camera_optical", 1.025)  # a quarter of the way: slerp is uniform in angle
    assert mount is not None
    assert (math.degrees(mount.yaw), math.degrees(mount.pitch), mount.roll) == pytest.approx((-30.0, 7.5, 0.0), abs=1e-9)
    camera = CameraModel.from_fov(64, 48, 60.0, mount)
    bearing, elevation = camera.bearings(np.array([[31.5, 23.5]]))  # the optical axis: panned left -30, looking 7.5 down
    assert (math.degrees(bearing[0]), math.degrees(elevation[0])) == pytest.approx((-30.0, -7.5), abs=1e-9)


def test_a_stale_or_missing_transform_is_none_and_unconnected_frames_raise() -> None:
    tf = _head([0.0, 10.0], [0.0, 0.0], [1.0, 1.1])
    assert tf.mount("base_footprint", "camera_optical", 1.2) is None  # 0.1 s after the newest sample
    assert tf.mount("base_footprint", "camera_optical", 1.2, max_gap=0.2) is not None
    tf2 = _head([0.0, 10.0], [0.0, 0.0], [1.0, 3.0])  # a hole of 2 s in the head's transforms
    assert tf2.mount("base_footprint", "camera_optical", 2.0) is None
    with pytest.raises(ViscompassError, match="no chain from 'base_link'"):
        tf.mount("base_link", "camera_optical", 1.0)


def test_slerp_turns_uniformly_and_takes_the_short_way() -> None:
    a = np.array(_q("z", math.radians(170.0)))
    b = -np.array(_q("z", math.radians(-170.0)))  # the same rotation as +190, given in the other hemisphere
    for w in (0.0, 0.25, 0.5, 1.0):
        q = slerp(a, b, w)
        assert math.degrees(yaw_from_quaternion(*q)) % 360 == pytest.approx(170.0 + 20.0 * w, abs=1e-9)
        assert float(np.linalg.norm(q)) == pytest.approx(1.0)
