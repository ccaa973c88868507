"""Real bags written with ``rosbags`` for the tests: rendered frames at known headings, with
camera_info, tf and odometry, in rosbag2 (sqlite3 or mcap) or ROS 1 format."""

from __future__ import annotations

import math
import shutil
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from viscompass.camera import CameraModel
from viscompass.ros.rosmsg import image_fields, quaternion_from_yaw
from viscompass.synthetic.imu import GyroSpec, gyro_rates, yaw_rate

T0 = 1_700_000_000.0  # header stamps in seconds, a realistic epoch


@dataclass
class Frame:
    t: float  # s after T0
    image: np.ndarray
    heading: float  # rad
    encoding: str = "bgr8"
    compressed: bool = False
    corrupt: bool = False  # data shorter than the header says


def _stamp(store, t: float):
    ns = int(round((T0 + t) * 1e9))
    return store.types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(store, t: float, frame_id: str, ros1: bool):
    h = store.types["std_msgs/msg/Header"]
    if ros1:
        return h(seq=0, stamp=_stamp(store, t), frame_id=frame_id)
    return h(stamp=_stamp(store, t), frame_id=frame_id)


def write_bag(
    path: Path,
    frames: list[Frame],
    camera: CameraModel | None = None,
    fmt: str = "sqlite3",
    image_topic: str = "/camera/image_raw",
    tf: bool = True,
    odom: bool = True,
    imu_bias: float | None = None,
    imu: GyroSpec | None = None,
    imu_seed: int = 0,
    priors: list[tuple[float, float, float, float]] | None = None,
    head: list[tuple[float, float]] | None = None,
    head_gap: tuple[float, float] | None = None,
) -> Path:
    """Write a bag: frames on ``image_topic``, ``camera_info`` beside it, ``/tf`` (odom ->
    base_link at 50 Hz over the frames' span), ``/tf_static`` and ``/odom``; ``priors``
    ``(t, x, y, variance)`` as ``PoseWithCovarianceStamped`` on ``/localization/pose``.

    ``head``: per frame the head's ``(pan, tilt)`` (rad), interpolated onto ``/tf`` at 50 Hz as
    base_link -> head_pan (yaw) -> head_tilt (pitch), with ``/tf_static`` head_tilt ->
    camera_optical_frame; none of the head's transforms in ``head_gap`` ``(t0, t1)``.

    ``imu``: a base IMU on ``/imu/data`` whose z gyro (:func:`viscompass.synthetic.imu.gyro_rates`,
    noise drawn with ``imu_seed``) measures the frames' heading track; ``imu_bias`` (rad/s) is
    short for a 100 Hz gyro with that bias and no noise."""
    ros1 = fmt == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if "tf2_msgs/msg/TFMessage" not in store.types:  # the noetic store lacks tf2_msgs
        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    ser = store.serialize_ros1 if ros1 else store.serialize_cdr
    T = store.types
    if ros1:
        from rosbags.rosbag1 import Writer as Writer1

        writer = Writer1(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3)
    messages: list[tuple[float, str, object, str]] = []  # t, topic, msg, type
    info_topic = image_topic.rsplit("/", 1)[0] + "/camera_info"
    for fr in frames:
        header = _header(store, fr.t, "camera_optical_frame", ros1)
        if fr.compressed:
            ok, jpg = cv2.imencode(".jpg", fr.image)
            data = np.frombuffer(jpg.tobytes() if not fr.corrupt else b"not a jpeg", np.uint8)
            msg = T["sensor_msgs/msg/CompressedImage"](header=header, format="jpeg", data=data)
            messages.append((fr.t, image_topic, msg, "sensor_msgs/msg/CompressedImage"))
        else:
            f = image_fields(fr.image, fr.encoding)
            data = f.data[: len(f.data) // 2] if fr.corrupt else f.data
            msg = T["sensor_msgs/msg/Image"](
                header=header,
                height=f.height,
                width=f.width,
                encoding=f.encoding,
                is_bigendian=f.is_bigendian,
                step=f.step,
                data=data,
            )
            messages.append((fr.t, image_topic, msg, "sensor_msgs/msg/Image"))
        if camera is not None:
            messages.append((fr.t, info_topic, camera_info_msg(store, camera, fr.t, ros1), "sensor_msgs/msg/CameraInfo"))
    if frames and (tf or odom):
        span = (frames[0].t - 0.1, frames[-1].t + 0.1)
        times = np.arange(span[0], span[1], 0.02)
        ft = np.array([f.t for f in frames])
        fh = np.unwrap(np.array([f.heading for f in frames]))
        for t in times:
            yaw = float(np.interp(t, ft, fh))
            qx, qy, qz, qw = quaternion_from_yaw(yaw)
            q = T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)
            if tf:
                trs = [_transform(store, t, "odom", "base_link", q, ros1)]
                if head is not None and not (head_gap is not None and head_gap[0] <= t <= head_gap[1]):
                    pan = float(np.interp(t, ft, [h[0] for h in head]))
                    tilt = float(np.interp(t, ft, [h[1] for h in head]))
                    trs.append(
                        _transform(
                            store,
                            t,
                            "base_link",
                            "head_pan",
                            _quat(store, (0.0, 0.0, math.sin(pan / 2), math.cos(pan / 2))),
                            ros1,
                        )
                    )
                    trs.append(
                        _transform(
                            store,
                            t,
                            "head_pan",
                            "head_tilt",
                            _quat(store, (0.0, math.sin(tilt / 2), 0.0, math.cos(tilt / 2))),
                            ros1,
                        )
                    )
                messages.append((t, "/tf", T["tf2_msgs/msg/TFMessage"](transforms=trs), "tf2_msgs/msg/TFMessage"))
            if odom:
                pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0), orientation=q)
                zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
                msg = T["nav_msgs/msg/Odometry"](
                    header=_header(store, t, "odom", ros1),
                    child_frame_id="base_link",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](
                        twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
                    ),
                )
                messages.append((t, "/odom", msg, "nav_msgs/msg/Odometry"))
    if frames and head is not None:  # the optical frame in the camera body (x right, y down, z forward): REP 103
        optical = _quat(store, (-0.5, 0.5, -0.5, 0.5))
        tr = _transform(store, frames[0].t - 0.1, "head_tilt", "camera_optical_frame", optical, ros1)
        messages.append((frames[0].t - 0.1, "/tf_static", T["tf2_msgs/msg/TFMessage"](transforms=[tr]), "tf2_msgs/msg/TFMessage"))
    if imu is None and imu_bias is not None:  # the true z rate + a bias (rad/s), no noise
        imu = GyroSpec(rate_hz=100.0, bias_deg_s=math.degrees(imu_bias), noise_density=0.0)
    if frames and imu is not None:  # sensor_msgs/Imu on /imu/data: the base's z rate as the gyro measures it
        ft = np.array([f.t for f in frames])
        times = np.arange(frames[0].t - 0.1, frames[-1].t + 0.1, 1.0 / imu.rate_hz)
        rates = gyro_rates(yaw_rate(times, ft, np.array([f.heading for f in frames])), imu, np.random.default_rng(imu_seed))
        for t, rate in zip(times, rates.tolist()):
            msg = imu_message(T, _header(store, float(t), "imu_link", ros1), rate)
            messages.append((float(t), "/imu/data", msg, "sensor_msgs/msg/Imu"))
    for t, x, y, variance in priors or []:
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        covariance = np.zeros(36)
        covariance[0] = covariance[7] = variance
        msg = T["geometry_msgs/msg/PoseWithCovarianceStamped"](
            header=_header(store, t, "map", ros1),
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=covariance),
        )
        messages.append((t, "/localization/pose", msg, "geometry_msgs/msg/PoseWithCovarianceStamped"))
    messages.sort(key=lambda m: m[0])
    with writer:
        conns = {}
        for t, topic, msg, typ in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, typ, typestore=store)
            writer.write(conns[topic], int(round((T0 + t) * 1e9)), ser(msg, typ))
    return path


def _quat(store, xyzw: tuple[float, float, float, float]):
    x, y, z, w = xyzw
    return store.types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)


def _transform(store, t: float, parent: str, child: str, q, ros1: bool):
    T = store.types
    return T["geometry_msgs/msg/TransformStamped"](
        header=_header(store, t, parent, ros1),
        child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0), rotation=q),
    )


def camera_info_msg(store, camera: CameraModel, t: float, ros1: bool):
    T = store.types
    d = np.asarray(camera.distortion or (0.0,) * 5, np.float64)
    k = np.asarray(camera.matrix, np.float64)
    p = np.zeros(12)
    p[[0, 1, 2, 4, 5, 6, 10]] = k[[0, 1, 2, 3, 4, 5, 8]]
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    fields = {"d": d, "k": k, "r": np.eye(3).ravel(), "p": p}
    if ros1:
        fields = {k.upper(): v for k, v in fields.items()}
    return T["sensor_msgs/msg/CameraInfo"](
        header=_header(store, t, "camera_optical_frame", ros1),
        height=camera.height,
        width=camera.width,
        distortion_model="plumb_bob",
        binning_x=0,
        binning_y=0,
        roi=roi,
        **fields,
    )


def headings_deg(n: int, start: float = 0.0, step: float = 22.5) -> list[float]:
    return [(start + step * i) % 360.0 for i in range(n)]


def rendered_frames(panorama, camera, headings: list[float], dt: float = 1 / 30, **kw) -> list[Frame]:
    from viscompass.synthetic.panorama import render_view

    return [Frame(i * dt, render_view(panorama, camera, math.radians(h)), math.radians(h), **kw) for i, h in enumerate(headings)]


# --------------------------------------------------------------------------- damaged bags
def small_frames(n: int = 4) -> list[Frame]:
    rng = np.random.default_rng(7)
    return [Frame(i / 30, rng.integers(0, 255, (24, 32, 3), np.uint8), 0.3 * i) for i in range(n)]


def write_small_bag(folder: Path, kind: str) -> Path:
    """A valid bag of ``kind`` with four 32x24 frames, camera_info, tf and odometry."""
    name = "small.bag" if kind == "ros1" else f"small_{kind}"
    return write_bag(folder / name, small_frames(), CameraModel.from_fov(32, 24, 70.0), fmt=kind)


def storage_file(bag: Path) -> Path:
    """The file whose bytes are damaged: the ``.bag`` or the rosbag2 folder's ``.db3`` / ``.mcap``."""
    if bag.is_file():
        return bag
    return next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))


def mutate(data: bytes, ops: list[tuple[str, int, int]]) -> bytes:
    """Apply ``(kind, position, value)`` damage: ``flip`` xors a byte, ``forge`` writes a huge or
    odd little-endian length (u32 or u64), ``truncate`` cuts the file; positions are taken
    modulo the length."""
    buf = bytearray(data)
    for kind, pos, value in ops:
        if not buf:
            break
        pos %= len(buf)
        if kind == "flip":
            buf[pos] ^= (value % 255) + 1
        elif kind == "forge":
            lengths = (0xFFFFFFFF, 0x7FFFFFFF, 0x10000000, 0, 1, len(buf) * 2)
            length = lengths[value % len(lengths)]
            field = struct.pack("<Q", length) if value % 2 else struct.pack("<I", length & 0xFFFFFFFF)
            buf[pos : pos + len(field)] = field[: len(buf) - pos]
        else:
            del buf[pos:]
    return bytes(buf)


def damaged_copy(bag: Path, into: Path, ops: list[tuple[str, int, int]]) -> Path:
    """A copy of ``bag`` in ``into`` with its storage file damaged by ``ops``."""
    if into.exists():
        shutil.rmtree(into)
    into.mkdir(parents=True)
    copy = into / bag.name
    if bag.is_file():
        copy.write_bytes(mutate(bag.read_bytes(), ops))
        return copy
    shutil.copytree(bag, copy)
    target = storage_file(copy)
    target.write_bytes(mutate(target.read_bytes(), ops))
    return copy


def imu_message(types: Any, header: Any, z_rate: float) -> Any:
    """A ``sensor_msgs/Imu`` of ``types`` (a rosbags typestore's ``types``) with only the z
    rate (rad/s): no orientation (covariance -1, as REP 145 marks it), no acceleration."""
    zero = types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    return types["sensor_msgs/msg/Imu"](
        header=header,
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.array([-1.0] + [0.0] * 8),
        angular_velocity=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=z_rate),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=zero,
        linear_acceleration_covariance=np.zeros(9),
    )
