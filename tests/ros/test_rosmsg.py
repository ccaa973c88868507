"""ROS message fields <-> numpy: every usual encoding, padding, endianness and bad messages."""

from __future__ import annotations

import math
import struct
import time
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from tests.support.images import declared_size_jpeg, declared_size_png
from viscompass import inputs
from viscompass.camera import CameraModel
from viscompass.errors import CameraModelError, InvalidImageError
from viscompass.ros.rosmsg import (
    camera_from_info_msg,
    image_fields,
    image_from_msg,
    imu_rate_from_cdr,
    quaternion_from_yaw,
    yaw_from_quaternion,
)


def _msg(image: np.ndarray, encoding: str | None = None, **changes: object) -> SimpleNamespace:
    f = image_fields(image, encoding)
    fields = dict(
        height=f.height, width=f.width, encoding=f.encoding, is_bigendian=f.is_bigendian, step=f.step, data=f.data.tobytes()
    )
    fields.update(changes)
    return SimpleNamespace(**fields)


@pytest.fixture(scope="module")
def bgr() -> np.ndarray:
    rng = np.random.default_rng(1)
    return rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)


@pytest.mark.parametrize("encoding", ["bgr8", "rgb8", "bgra8", "rgba8"])
def test_colour_encodings_decode_to_the_same_bgr(bgr: np.ndarray, encoding: str) -> None:
    np.testing.assert_array_equal(image_from_msg(_msg(bgr, encoding)), bgr)


def test_grey_encodings_keep_their_depth(bgr: np.ndarray) -> None:
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(image_from_msg(_msg(grey)), grey)
    deep = grey.astype(np.uint16) * 257
    out = image_from_msg(_msg(deep))
    assert out.dtype == np.uint16
    np.testing.assert_array_equal(out, deep)


def test_big_endian_mono16_is_swapped() -> None:
    deep = np.arange(16 * 16, dtype=np.uint16).reshape(16, 16) * 200
    msg = _msg(deep, is_bigendian=1, data=deep.astype(">u2").tobytes())
    np.testing.assert_array_equal(image_from_msg(msg), deep)


def test_row_padding_is_dropped(bgr: np.ndarray) -> None:
    step = bgr.shape[1] * 3 + 6
    padded = np.zeros((bgr.shape[0], step), np.uint8)
    padded[:, : bgr.shape[1] * 3] = bgr.reshape(bgr.shape[0], -1)
    np.testing.assert_array_equal(image_from_msg(_msg(bgr, step=step, data=padded.tobytes())), bgr)


def test_bayer_is_debayered(bgr: np.ndarray) -> None:
    raw = np.ascontiguousarray(bgr[:, :, 1])
    msg = SimpleNamespace(height=20, width=30, encoding="bayer_rggb8", is_bigendian=0, step=30, data=raw.tobytes())
    assert image_from_msg(msg).shape == (20, 30, 3)


def test_unknown_encoding_names_the_fix(bgr: np.ndarray) -> None:
    with pytest.raises(InvalidImageError, match=r"unsupported encoding 'weird'.*mono8"):
        msg = _msg(bgr)
        msg.encoding = "weird"
        image_from_msg(msg)


def test_short_data_names_sizes(bgr: np.ndarray) -> None:
    with pytest.raises(InvalidImageError, match=r"needs 1800 bytes but has 900"):
        image_from_msg(_msg(bgr, data=bgr.tobytes()[:900]))
    with pytest.raises(InvalidImageError, match="empty image"):
        image_from_msg(_msg(bgr, width=0, height=0, data=b""))


def test_compressed_jpeg_and_garbage(bgr: np.ndarray) -> None:
    ok, png = cv2.imencode(".png", bgr)
    msg = SimpleNamespace(format="png", data=png.tobytes())
    np.testing.assert_array_equal(image_from_msg(msg), bgr)
    with pytest.raises(InvalidImageError, match="cannot be decoded"):
        image_from_msg(SimpleNamespace(format="jpeg", data=b"\x00\x01garbage"))


def test_camera_info_message_to_camera() -> None:
    cam = CameraModel.from_fov(320, 240, 70.0)
    msg = SimpleNamespace(width=320, height=240, k=list(cam.matrix), d=[0.0] * 5, distortion_model="plumb_bob")
    got = camera_from_info_msg(msg)
    assert got.width == 320 and math.isclose(got.hfov_deg, cam.hfov_deg, rel_tol=1e-9)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.0, math.pi - 1e-6, 3.5])
def test_quaternion_round_trip(yaw: float) -> None:
    assert math.isclose(math.remainder(yaw_from_quaternion(*quaternion_from_yaw(yaw)) - yaw, 2 * math.pi), 0.0, abs_tol=1e-9)


def test_yaw_of_a_quaternion_does_not_depend_on_its_norm():
    import math

    from viscompass.ros.rosmsg import quaternion_from_yaw, yaw_from_quaternion

    for yaw in (0.3, 1.5707963, -2.5, 3.0):
        q = quaternion_from_yaw(yaw)
        for scale in (0.5, 1.0, 2.0):
            assert math.isclose(yaw_from_quaternion(*(scale * v for v in q)), yaw, abs_tol=1e-12)


def test_camera_info_without_a_camera_matrix_is_a_user_error() -> None:
    msg = SimpleNamespace(width=320, height=240, d=[0.0] * 5, distortion_model="plumb_bob")
    with pytest.raises(CameraModelError, match=r"^camera_info message: a CameraInfo message without a camera matrix \(k\)"):
        camera_from_info_msg(msg, origin="camera_info message")


def test_camera_info_with_malformed_fields_is_a_user_error() -> None:
    msg = SimpleNamespace(width=320, height=240, k=["x"] * 9, d=[0.0] * 5, distortion_model="plumb_bob")
    with pytest.raises(CameraModelError, match="malformed CameraInfo message"):
        camera_from_info_msg(msg)


def test_a_compressed_image_declaring_30000x30000_is_refused_before_decoding() -> None:
    msg = SimpleNamespace(format="jpeg", data=declared_size_jpeg(30000, 30000))
    start = time.perf_counter()
    with pytest.raises(InvalidImageError, match=r"compressed, format 'jpeg'.*declares 900.0 MP, more than the budget"):
        image_from_msg(msg, "frame 3")
    assert time.perf_counter() - start < 1.0


def test_a_compressed_png_declaring_60000x60000_is_refused_not_a_cv2_error() -> None:
    msg = SimpleNamespace(format="png", data=np.frombuffer(declared_size_png(60000, 60000), np.uint8))
    with pytest.raises(InvalidImageError, match="declares 3600.0 MP"):
        image_from_msg(msg)


def test_a_raw_image_over_the_budget_is_refused_before_reshaping(monkeypatch: pytest.MonkeyPatch) -> None:
    # a declared 40000x40000 bgr8 frame with 12 bytes of data: refused by the budget, nothing allocated
    huge = SimpleNamespace(height=40000, width=40000, encoding="bgr8", is_bigendian=0, step=120000, data=b"\x00" * 12)
    with pytest.raises(InvalidImageError, match=r"declares 40000x40000 pixels \(1600.0 MP\)"):
        image_from_msg(huge, "frame 0")
    small = _msg(np.zeros((20, 30, 3), np.uint8))
    monkeypatch.setenv(inputs.MAX_PIXELS_ENV, "500")
    with pytest.raises(InvalidImageError, match="30x20 pixels"):
        image_from_msg(small)
    monkeypatch.setenv(inputs.MAX_PIXELS_ENV, "600")
    assert image_from_msg(small).shape == (20, 30, 3)


def _imu_cdr(order: str, kind: int, frame_id: str, stamp: tuple[int, int], z: float, align: int, dheader: bool = False) -> bytes:
    """A serialised sensor_msgs/Imu by hand: header, frame_id, then 8-byte values aligned to ``align``."""
    body = struct.pack(order + "iI", *stamp) + struct.pack(order + "I", len(frame_id) + 1) + frame_id.encode() + b"\0"
    body += bytes(-len(body) % align)
    body += struct.pack(order + "4d9d3d9d3d9d", *([0.5] * 4), *([0.1] * 9), 1.0, 2.0, z, *([0.0] * 21))
    if dheader:
        body = struct.pack(order + "I", len(body)) + body
    return kind.to_bytes(2, "big") + b"\0\0" + body


@pytest.mark.parametrize("frame_id", ["", "a", "imu", "imu_link", "abcdefg"])
def test_the_imu_stamp_and_z_rate_are_read_from_any_cdr_encoding(frame_id: str) -> None:
    expected = (1_700_000_000_123_456_789, -0.375)
    for order, le in ((">", 0), ("<", 1)):
        assert imu_rate_from_cdr(_imu_cdr(order, 0x0000 + le, frame_id, (1_700_000_000, 123_456_789), -0.375, 8)) == expected
        assert imu_rate_from_cdr(_imu_cdr(order, 0x0006 + le, frame_id, (1_700_000_000, 123_456_789), -0.375, 4)) == expected
        delimited = _imu_cdr(order, 0x0008 + le, frame_id, (1_700_000_000, 123_456_789), -0.375, 4, dheader=True)
        assert imu_rate_from_cdr(delimited) == expected


def test_the_imu_cdr_reader_agrees_with_the_dds_and_ros_serialisers() -> None:
    m = pytest.importorskip("viscompass.ros.messages")
    for frame_id in ("", "imu_link", "abcdefg"):
        msg = m.Imu(header=m.Header(m.Time(12, 345), frame_id), angular_velocity=m.Vector3(0.5, -0.5, 0.125))
        for version_2 in (False, True):
            assert imu_rate_from_cdr(msg.serialize(use_version_2=version_2)) == (12_000_000_345, 0.125)
    try:
        from rclpy.serialization import serialize_message
        from sensor_msgs.msg import Imu
    except ImportError:
        return  # no ROS 2 here: the DDS serialiser was checked
    ros = Imu()
    ros.header.stamp.sec, ros.header.stamp.nanosec, ros.header.frame_id = 7, 9, "imu"
    ros.angular_velocity.z = -2.5
    assert imu_rate_from_cdr(serialize_message(ros)) == (7_000_000_009, -2.5)


def test_unknown_or_short_imu_bytes_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown CDR encapsulation 0x0003"):
        imu_rate_from_cdr(b"\x00\x03\x00\x00" + bytes(300))
    with pytest.raises(ValueError, match="too few"):
        imu_rate_from_cdr(b"\x00\x01\x00\x00")
    with pytest.raises(struct.error):
        imu_rate_from_cdr(_imu_cdr("<", 1, "imu", (1, 2), 0.0, 8)[:60])
