"""The tf buffer: interpolated yaw lookups, a bounded history, thread safety."""

import math
import threading

import pytest

from viscompass.ros.rosmsg import quaternion_from_yaw
from viscompass.ros.tf import TfBuffer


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
