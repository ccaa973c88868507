"""ROS 2 message types for the ``cyclonedds`` Python binding, named and laid out as ROS 2 does.

ROS 2 maps ``pkg/msg/Name`` to the DDS type ``pkg::msg::dds_::Name_`` and a topic ``/name`` to
the DDS topic ``rt/name``; samples are plain (XCDR1, final) CDR. The image ``data`` fields are
declared ``sequence<uint8>`` as in ROS 2 (so the type information is ROS 2's), but encoded
and decoded as one block of bytes (:func:`_octet_block`): the same bytes on the wire, and 20x
faster in Python than the binding's list of integers. ``sensor_msgs/Imu`` samples (200 Hz and
more, on the thread that also delivers the images) are decoded in one pass (:class:`_ImuMachine`):
the same object as the binding's decoder, in about a quarter of its CPU time.
"""

# no "from __future__ import annotations": cyclonedds resolves these annotations at runtime

from dataclasses import dataclass, field
from typing import Any, cast

from cyclonedds.idl import IdlStruct
from cyclonedds.idl._machinery import BytesMachine, DeserializeKind, KeyEnabled, StructMachine
from cyclonedds.idl.types import array, bounded_str, float32, float64, int32, sequence, uint8, uint32


def dds_topic(name: str, namespace: str = "/") -> str:
    """The DDS topic of a ROS 2 topic: ``image_raw`` -> ``rt/image_raw``, ``/a/b`` -> ``rt/a/b``."""
    if not name.startswith("/"):
        name = namespace.rstrip("/") + "/" + name
    return "rt" + name


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    encoding: str = ""
    is_bigendian: uint8 = 0
    step: uint32 = 0
    data: sequence[uint8] = b""


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    header: Header = field(default_factory=Header)
    format: str = ""
    data: sequence[uint8] = b""


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: uint32 = 0
    y_offset: uint32 = 0
    height: uint32 = 0
    width: uint32 = 0
    do_rectify: bool = False


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    distortion_model: str = ""
    d: sequence[float64] = field(default_factory=list)
    k: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    r: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    p: array[float64, 12] = field(default_factory=lambda: [0.0] * 12)
    binning_x: uint32 = 0
    binning_y: uint32 = 0
    roi: RegionOfInterest = field(default_factory=RegionOfInterest)


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class PoseWithCovarianceStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"):
    header: Header = field(default_factory=Header)
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped] = field(default_factory=list)


@dataclass
class Imu(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    header: Header = field(default_factory=Header)
    orientation: Quaternion = field(default_factory=Quaternion)
    orientation_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    angular_velocity: Vector3 = field(default_factory=Vector3)
    angular_velocity_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    linear_acceleration: Vector3 = field(default_factory=Vector3)
    linear_acceleration_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)


@dataclass
class Float32(IdlStruct, typename="std_msgs::msg::dds_::Float32_"):
    data: float32 = 0.0


@dataclass
class Float64(IdlStruct, typename="std_msgs::msg::dds_::Float64_"):
    data: float64 = 0.0


@dataclass
class Bool(IdlStruct, typename="std_msgs::msg::dds_::Bool_"):
    data: bool = False


@dataclass
class Empty(IdlStruct, typename="std_msgs::msg::dds_::Empty_"):
    """``std_msgs/Empty``: ROS 2 gives empty messages one placeholder byte."""

    structure_needs_at_least_one_member: uint8 = 0


def _octet_block(cls: type[IdlStruct], member: str) -> None:
    """Encode ``cls.member`` (a ``sequence<uint8>``) from and to ``bytes`` in one copy."""
    idl = cls.__idl__
    idl.populate()
    for machine in (idl.v1_machine, idl.v2_machine):
        cast(StructMachine, machine).members_machines[member] = BytesMachine()  # a struct's machines


_octet_block(Image, "data")
_octet_block(CompressedImage, "data")

#: the 37 doubles of an Imu after its header (orientation, covariance, angular velocity, covariance,
#: linear acceleration, covariance): contiguous once aligned, in XCDR1 and XCDR2 alike
_IMU_DOUBLES = "4d9d3d9d3d9d"


class _ImuMachine(StructMachine):
    """The binding's Imu machine with a one-pass decoder of data samples: the header's stamp and
    ``frame_id`` string, then the doubles with one ``struct.unpack``. Serialising, keys and
    other kinds of samples are the binding's own."""

    def __init__(self, machine: StructMachine) -> None:
        super().__init__(machine.type, machine.members_machines, machine.keylist)

    def deserialize(
        self, buffer: Any, deserialize_kind: Any = DeserializeKind.DataSample, key_enabled: Any = KeyEnabled.InKeylist
    ) -> Any:
        if deserialize_kind != DeserializeKind.DataSample:
            return super().deserialize(buffer, deserialize_kind, key_enabled)
        buffer.align(4)
        sec, nanosec, length = buffer.read_multi("iII", 12)
        frame_id = buffer.read_bytes(length - 1).decode("utf-8")
        buffer.read("b", 1)  # the string's terminating NUL
        buffer.align(8)  # capped at 4 by an XCDR2 buffer, as the binding aligns
        v = buffer.read_multi(_IMU_DOUBLES, 37 * 8)
        return Imu(
            Header(Time(sec, nanosec), frame_id),
            Quaternion(*v[0:4]),
            list(v[4:13]),
            Vector3(*v[13:16]),
            list(v[16:25]),
            Vector3(*v[25:28]),
            list(v[28:37]),
        )


def _fast_imu() -> None:
    idl = Imu.__idl__
    idl.populate()
    idl.v1_machine = _ImuMachine(cast(StructMachine, idl.v1_machine))
    idl.v2_machine = _ImuMachine(cast(StructMachine, idl.v2_machine))


_fast_imu()


# ROS 2's graph information (rmw_dds_common): which node owns which readers and writers
@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16] = field(default_factory=lambda: [0] * 16)


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: bounded_str[256] = "/"
    node_name: bounded_str[256] = ""
    reader_gid_seq: sequence[Gid] = field(default_factory=list)
    writer_gid_seq: sequence[Gid] = field(default_factory=list)


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid = field(default_factory=Gid)
    node_entities_info_seq: sequence[NodeEntitiesInfo] = field(default_factory=list)
