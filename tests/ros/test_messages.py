"""The DDS message types are ROS 2's: same type names, and the same CDR bytes as ROS 2's own
serialisation (rosbags' ROS 2 Humble type store) for the same values."""

from __future__ import annotations

import numpy as np
import pytest
from cyclonedds.idl._machinery import StructMachine
from cyclonedds.idl._support import Buffer, Endianness
from rosbags.typesys import Stores, get_typestore

from viscompass.ros import messages as m

STORE = get_typestore(Stores.ROS2_HUMBLE)
T = STORE.types


def _header(ros: bool):
    if ros:
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=12, nanosec=345), frame_id="cam")
    return m.Header(m.Time(12, 345), "cam")


def _cases():
    data = np.arange(3 * 4 * 3, dtype=np.uint8)
    cov = np.arange(36, dtype=np.float64)
    q = (0.0, 0.0, 0.6, 0.8)
    yield (
        "sensor_msgs/msg/Image",
        m.Image(_header(False), 3, 4, "rgb8", 0, 12, data.tobytes()),
        T["sensor_msgs/msg/Image"](header=_header(True), height=3, width=4, encoding="rgb8", is_bigendian=0, step=12, data=data),
    )
    yield (
        "sensor_msgs/msg/CompressedImage",
        m.CompressedImage(_header(False), "jpeg", b"\xff\xd8xyz"),
        T["sensor_msgs/msg/CompressedImage"](header=_header(True), format="jpeg", data=np.frombuffer(b"\xff\xd8xyz", np.uint8)),
    )
    k, r, p = [float(v) for v in range(9)], [1.0] * 9, [2.0] * 12
    yield (
        "sensor_msgs/msg/CameraInfo",
        m.CameraInfo(
            _header(False), 480, 640, "plumb_bob", [0.1, -0.2, 0.0, 0.0, 0.01], k, r, p, 1, 1, m.RegionOfInterest(1, 2, 3, 4, 1)
        ),
        T["sensor_msgs/msg/CameraInfo"](
            header=_header(True), height=480, width=640, distortion_model="plumb_bob",
            d=np.array([0.1, -0.2, 0.0, 0.0, 0.01]), k=np.array(k), r=np.array(r), p=np.array(p), binning_x=1, binning_y=1,
            roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=1, y_offset=2, height=3, width=4, do_rectify=True),
        ),
    )  # fmt: skip
    yield (
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        m.PoseWithCovarianceStamped(
            _header(False), m.PoseWithCovariance(m.Pose(m.Point(1.0, 2.0, 0.0), m.Quaternion(*q)), list(cov))
        ),
        T["geometry_msgs/msg/PoseWithCovarianceStamped"](
            header=_header(True),
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
                ),
                covariance=cov,
            ),
        ),
    )
    transform = T["geometry_msgs/msg/TransformStamped"](
        header=_header(True),
        child_frame_id="base_link",
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=1.0, y=0.0, z=0.5),
            rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
        ),
    )
    yield (
        "tf2_msgs/msg/TFMessage",
        m.TFMessage([m.TransformStamped(_header(False), "base_link", m.Transform(m.Vector3(1.0, 0.0, 0.5), m.Quaternion(*q)))]),
        T["tf2_msgs/msg/TFMessage"](transforms=[transform]),
    )
    cov9 = [0.01 * i for i in range(9)]
    yield (
        "sensor_msgs/msg/Imu",
        m.Imu(
            _header(False), m.Quaternion(*q), [-1.0] + [0.0] * 8, m.Vector3(0.0, 0.0, 0.3), cov9, m.Vector3(0.0, 0.0, 9.8), cov9
        ),
        T["sensor_msgs/msg/Imu"](
            header=_header(True),
            orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            orientation_covariance=np.array([-1.0] + [0.0] * 8),
            angular_velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.3),
            angular_velocity_covariance=np.array(cov9),
            linear_acceleration=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=9.8),
            linear_acceleration_covariance=np.array(cov9),
        ),
    )
    yield "std_msgs/msg/Float32", m.Float32(0.25), T["std_msgs/msg/Float32"](data=0.25)
    yield "std_msgs/msg/Float64", m.Float64(-1.5), T["std_msgs/msg/Float64"](data=-1.5)
    yield "std_msgs/msg/Bool", m.Bool(True), T["std_msgs/msg/Bool"](data=True)
    yield "std_msgs/msg/Empty", m.Empty(), T["std_msgs/msg/Empty"](structure_needs_at_least_one_member=0)


@pytest.mark.parametrize(("ros_type", "ours", "theirs"), list(_cases()), ids=[c[0] for c in _cases()])
def test_same_name_and_bytes_as_ros2(ros_type, ours, theirs) -> None:
    pkg, _msg, name = ros_type.split("/")
    assert type(ours).__idl_typename__.replace(".", "::") == f"{pkg}::msg::dds_::{name}_"
    assert bytes(ours.serialize()) == bytes(STORE.serialize_cdr(theirs, ros_type))
    back = type(ours).deserialize(bytes(STORE.serialize_cdr(theirs, ros_type)))
    assert back == ours


def test_dds_topic_names() -> None:
    assert m.dds_topic("image_raw") == "rt/image_raw"
    assert m.dds_topic("/visual_compass/pose") == "rt/visual_compass/pose"
    assert m.dds_topic("camera_info", "/robot1") == "rt/robot1/camera_info"


def _generic_imu(data: bytes) -> m.Imu:
    """The binding's own decoder of an Imu sample (what :class:`m._ImuMachine` replaces)."""
    buffer = Buffer(data, align_offset=4)
    buffer.read("b", 1)
    version = buffer.read("b", 1)
    buffer.set_endianness(Endianness.Little if version & 1 else Endianness.Big)
    buffer.read("b", 2)
    buffer._align_max = 4 if version > 3 else 8
    idl = m.Imu.__idl__
    return StructMachine.deserialize(idl.v2_machine if version > 3 else idl.v1_machine, buffer)


@pytest.mark.parametrize("frame_id", ["", "imu_link", "capteur_inertiel_é", "x" * 7])
@pytest.mark.parametrize("version_2", [False, True])
def test_the_one_pass_imu_decoder_gives_the_bindings_message(frame_id, version_2) -> None:
    rng = np.random.default_rng(len(frame_id))
    v = [float(x) for x in rng.normal(size=37)]
    msg = m.Imu(
        m.Header(m.Time(-3, 999_999_999), frame_id), m.Quaternion(*v[:4]), v[4:13], m.Vector3(*v[13:16]), v[16:25],
        m.Vector3(*v[25:28]), v[28:37],
    )  # fmt: skip
    data = bytes(msg.serialize(use_version_2=version_2))
    assert isinstance(m.Imu.__idl__.v1_machine, m._ImuMachine)
    fast, generic = m.Imu.deserialize(data), _generic_imu(data)
    assert fast == generic == msg
    assert type(fast.orientation_covariance) is type(generic.orientation_covariance) is list
    assert bytes(fast.serialize(use_version_2=version_2)) == data  # serialising is the binding's, unchanged
