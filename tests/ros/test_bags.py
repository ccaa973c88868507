"""Reading bags: the image CDR parser against rosbags' own, and the prefetching reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.support.bags import damaged_copy, write_small_bag
from viscompass.errors import ViscompassError
from viscompass.ros import bag_headings, bags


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


# ----------------------------------------------------------------- damaged bags: fuzzing
TOPIC = "/camera/image_raw"
KINDS = ("ros1", "sqlite3", "mcap")


def read_everything(bag: Path) -> None:
    """What ``bag info``, ``bag map`` and ``bag run`` read: the topic table, the camera, tf, frames."""
    with bags.open_bag(bag) as reader:
        bags.topic_table(reader)
        bags.bag_camera(reader, TOPIC)
        bag_headings.heading_track(reader, "/odom")
        for _frame in bags.iter_frames(reader, TOPIC):
            pass


def assert_reads_or_one_line_error(bag: Path) -> None:
    try:
        read_everything(bag)
    except ViscompassError as exc:
        message = str(exc)
        assert "\n" not in message, message
        assert len(message) < 400, message
        if isinstance(exc, bags.DamagedBagError) or message.startswith("cannot read bag"):
            assert str(bag) in message, message


@pytest.fixture(scope="module")
def small_bags(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("small_bags")
    return {kind: write_small_bag(folder, kind) for kind in KINDS}


@pytest.mark.parametrize("kind", KINDS)
def test_the_small_bags_read(small_bags, kind) -> None:
    read_everything(small_bags[kind])


def page_header(page_size: int = 4096):
    """A position inside an sqlite page header (the first 12 bytes of a page; page 1's at 100)."""
    return st.builds(lambda page, off: page * page_size + (100 if page == 0 else 0) + off, st.integers(0, 8), st.integers(0, 11))


damage = st.tuples(
    st.sampled_from(["flip", "flip", "forge", "truncate"]),
    st.one_of(st.integers(0, 1 << 20), page_header()),
    st.integers(0, 1 << 16),
)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(KINDS), ops=st.lists(damage, min_size=1, max_size=4))
def test_a_damaged_bag_reads_or_raises_one_line_error(small_bags, tmp_path, kind, ops) -> None:
    assert_reads_or_one_line_error(damaged_copy(small_bags[kind], tmp_path / "damaged", ops))


# Fixed damage found by the fuzzing (each raised a reader's own exception or lost the whole bag).
REGRESSIONS = [
    ("mcap", [("flip", 93, 0)]),  # OverflowError: a chunk length past any file
    ("ros1", [("forge", 16898, 1)]),  # ReaderError: a damaged record after the first frame
    ("sqlite3", [("forge", 28212, 1)]),  # apsw.CorruptError: a damaged page in the middle
]


@pytest.mark.parametrize(("kind", "ops"), REGRESSIONS)
def test_fixed_damaged_bags_raise_one_line_errors(small_bags, tmp_path, kind, ops) -> None:
    bag = damaged_copy(small_bags[kind], tmp_path / "damaged", ops)
    with pytest.raises(ViscompassError):
        read_everything(bag)
    assert_reads_or_one_line_error(bag)


@pytest.mark.parametrize(("kind", "ops"), REGRESSIONS[1:])
def test_damage_in_the_middle_keeps_the_messages_before_it(small_bags, tmp_path, kind, ops) -> None:
    bag = damaged_copy(small_bags[kind], tmp_path / "damaged", ops)
    seen: list[bags.DamagedBagError] = []
    with bags.open_bag(bag) as reader:
        read = sum(1 for _ in bags.messages(reader, (), seen.append))
        with pytest.raises(bags.DamagedBagError, match=r"damaged after \d+ messages?") as raised:
            for _ in bags.messages(reader):
                pass
    assert len(seen) == 1 and seen[0].after == read == raised.value.after > 0
    assert str(bag) in str(seen[0])


def test_a_forged_huge_length_is_a_bag_error_not_memory_error(small_bags, tmp_path) -> None:
    bag = damaged_copy(small_bags["ros1"], tmp_path / "damaged", [("forge", 15153, 1)])  # a 4 GB record
    with bags.open_bag(bag) as reader, pytest.raises(bags.DamagedBagError, match="after 10 messages.*4278190173 bytes"):
        list(bags.messages(reader))
