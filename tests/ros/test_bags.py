"""Reading bags: the image CDR parser against rosbags' own, and the prefetching reader."""

from __future__ import annotations

import numpy as np
import pytest

from viscompass.ros import bags


@pytest.mark.parametrize("little_endian", [True, False])
@pytest.mark.parametrize(
    ("frame_id", "encoding"), [("", "mono8"), ("cam", "bgr8"), ("camera_optical", "rgba16"), ("ab", "yuv422")]
)
def test_image_cdr_parser_matches_rosbags(frame_id, encoding, little_endian) -> None:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    data = np.arange(7 * 5 * 3, dtype=np.uint8)
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=-3, nanosec=999), frame_id=frame_id)
    msg = T["sensor_msgs/msg/Image"](header=header, height=5, width=7, encoding=encoding, is_bigendian=1, step=21, data=data)
    raw = store.serialize_cdr(msg, "sensor_msgs/msg/Image", little_endian=little_endian)
    got = bags.parse_image_cdr(raw)
    assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == (-3, 999, frame_id)
    assert (got.height, got.width, got.encoding, got.is_bigendian, got.step) == (5, 7, encoding, 1, 21)
    assert bytes(got.data) == data.tobytes()
    with pytest.raises(ValueError):
        bags.parse_image_cdr(bytes(raw)[:-10])


def test_leaving_a_prefetched_loop_early_does_not_wait_for_the_reader() -> None:
    import time

    from viscompass.ros.bags import prefetch

    start = time.perf_counter()
    for item in prefetch(iter(range(3)), depth=2):  # the reader is done, its last put waits on a full queue
        time.sleep(0.05)
        if item == 0:
            break
    assert time.perf_counter() - start < 1.0
