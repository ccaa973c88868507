"""Parameters of the compass node, read from a ROS 2 parameters YAML (``ros__parameters`` layout).

A file holds ``NODE_NAME: {ros__parameters: {...}}`` (or ``/**`` for any node), as
``ros2 run ... --ros-args --params-file FILE`` reads it. Unknown names and wrong types are
refused with the list of known parameters.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from ..errors import ViscompassError
from ..inputs import load_yaml, read_regular_file
from .bag_writer import FLIP_TOPIC, FUSED_POSE_TOPIC

NODE_NAME = "visual_compass"


@dataclass(frozen=True)
class NodeParams:
    """The node's parameters (topics are ROS 2 names; angles in radians, times in seconds)."""

    map: str = ""
    relative: bool = False
    image_topic: str = "image_raw"
    camera_info_topic: str = "camera_info"
    compressed: bool = False  # subscribe to IMAGE_TOPIC/compressed (sensor_msgs/CompressedImage)
    use_camera_info: bool = True
    pose_topic: str = "/visual_compass/pose"
    confidence_topic: str = "/visual_compass/confidence"
    field_side_topic: str = "/visual_compass/field_side"
    second_half_topic: str = "/visual_compass/second_half"
    frame_id: str = ""  # default: map (absolute) or odom (relative)
    max_rate: float = 0.0  # Hz; 0 = as fast as frames come
    max_age: float = 0.5  # s; a frame older than this when its turn comes is dropped
    second_half: bool = False  # flip the heading by 180 degrees (teams changed sides)
    min_confidence: float = 0.0  # no pose below this confidence (the confidence is still published)
    estimator: str = "default"
    #: the absolute compass works on each image scaled by this factor (0 < s <= 1; the camera
    #: model follows): 0.5 takes a quarter of the pixels, about half the compass's CPU time per
    #: frame (``docs/results.md``, node latency)
    image_scale: float = 1.0
    #: geometry_msgs/PoseWithCovarianceStamped: a localisation filter's estimate in the output
    #: frame, used as the compass's position prior (issue 5); empty: none
    position_prior_topic: str = ""
    max_prior_age: float = 1.0  # s; a prior further than this from the frame's stamp is not used
    # fusion (absolute compass only): the heading filter over fixes and the IMU's z rate
    fuse: bool = False  # implied by imu_topic
    imu_topic: str = ""  # sensor_msgs/Imu; empty: fuse the fixes alone
    fall_topic: str = "/visual_compass/fall"  # std_msgs/Empty: the robot fell, heading unknown
    fused_pose_topic: str = FUSED_POSE_TOPIC
    flip_topic: str = FLIP_TOPIC
    # a camera on a moving head (absolute compass): the camera's mount per frame from /tf and
    # /tf_static, base_frame <- the image's frame_id at its stamp; a frame without it is skipped
    mount_from_tf: bool = False
    tf_max_gap: float = 0.1  # s; the longest time from a frame's stamp to a sample of each moving tf edge
    # the live page (viscompass live --web) and the debug image, for people and rviz / Foxglove
    web_port: int = -1  # serve the live page on web_host:web_port; -1: off, 0: a free port
    web_host: str = "127.0.0.1"  # this computer only; 0.0.0.0 lets other computers see the page
    debug_image: bool = False  # publish debug_image_topic
    debug_image_topic: str = "/visual_compass/debug_image"  # sensor_msgs/CompressedImage (JPEG)
    debug_image_rate: float = 10.0  # Hz, at most
    # recording mode
    capture_topic: str = "/visual_compass/capture"  # std_msgs/Empty: capture with the heading from tf
    capture_heading_topic: str = "/visual_compass/capture_heading"  # std_msgs/Float64: capture at this heading (rad)
    heading_frame: str = "odom"  # tf frame the recorded heading is measured in
    base_frame: str = "base_link"  # the robot's base: the recorded heading's and, with mount_from_tf, the mount's frame
    detector: str = "orb"
    features: int = 1000

    @property
    def fusing(self) -> bool:
        return (self.fuse or bool(self.imu_topic)) and not self.relative

    @property
    def output_frame(self) -> str:
        return self.frame_id or ("odom" if self.relative else "map")

    def validate(self) -> NodeParams:
        if not (0 <= self.max_rate < math.inf and 0 < self.max_age < math.inf):  # NaN fails too
            raise ViscompassError(f"max_rate must be >= 0 and max_age > 0, both finite (got {self.max_rate}, {self.max_age})")
        if not self.max_prior_age > 0:
            raise ViscompassError(f"max_prior_age must be > 0 seconds, got {self.max_prior_age}")
        if not 0 < self.tf_max_gap < math.inf:
            raise ViscompassError(f"tf_max_gap must be > 0 seconds and finite, got {self.tf_max_gap}")
        if self.mount_from_tf and self.relative:
            raise ViscompassError("mount_from_tf needs the absolute compass (--map); the relative compass has no camera mount")
        if not -1 <= self.web_port <= 65535:
            raise ViscompassError(f"web_port must be a port 1..65535, 0 (a free one) or -1 (off), got {self.web_port}")
        if not 0 < self.debug_image_rate < math.inf:
            raise ViscompassError(f"debug_image_rate must be > 0 Hz and finite, got {self.debug_image_rate}")
        if not 0.0 <= self.min_confidence <= 1.0:  # NaN fails too
            raise ViscompassError(f"min_confidence must be in [0, 1], got {self.min_confidence}")
        if not 0.0 < self.image_scale <= 1.0:  # NaN fails too
            raise ViscompassError(f"image_scale must be in (0, 1], got {self.image_scale}; 1 keeps the image as it comes")
        if self.image_scale != 1.0 and self.relative:
            raise ViscompassError("image_scale needs the absolute compass (--map); the relative one takes images as they come")
        return self


def _check_type(name: str, value: Any, default: Any, origin: str) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ViscompassError(f"{origin}: parameter {name} must be true or false, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ViscompassError(f"{origin}: parameter {name} must be a number, got {value!r}")
        return float(value)
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ViscompassError(f"{origin}: parameter {name} must be an integer, got {value!r}")
        return value
    if not isinstance(value, str):
        raise ViscompassError(f"{origin}: parameter {name} must be a string, got {value!r}")
    return value


def with_overrides(params: NodeParams, values: dict[str, Any], origin: str) -> NodeParams:
    """``params`` with ``values`` applied, type-checked; unknown names are refused."""
    known = {f.name: getattr(params, f.name) for f in fields(params)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ViscompassError(f"{origin}: unknown parameter {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    return replace(params, **{k: _check_type(k, v, known[k], origin) for k, v in values.items()})


#: The largest parameters file read.
MAX_PARAMS_FILE_BYTES = 1 << 20


def load_params(path: str | Path, node_name: str = NODE_NAME, base: NodeParams | None = None) -> NodeParams:
    """Parameters of ``node_name`` (or ``/**``) from a ROS 2 parameters YAML file."""
    path = Path(path)
    raw = read_regular_file(path, "parameters file", ViscompassError, max_bytes=MAX_PARAMS_FILE_BYTES)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ViscompassError(f"cannot read parameters file {path}: {exc}") from None
    data = load_yaml(text, f"parameters file {path}")
    if not isinstance(data, dict):
        raise ViscompassError(f"{path}: expected '{node_name}: {{ros__parameters: ...}}' at the top")
    values: dict[str, Any] = {}
    found = False
    for key in ("/**", node_name, "/" + node_name):
        entry = data.get(key)
        if isinstance(entry, dict) and isinstance(entry.get("ros__parameters"), dict):
            values.update(entry["ros__parameters"])
            found = True
    if not found:
        raise ViscompassError(
            f"{path}: no '{node_name}:' (or '/**:') entry with 'ros__parameters:'; top-level keys are {', '.join(map(str, data))}"
        )
    return with_overrides(base or NodeParams(), values, str(path)).validate()


def node_params(
    params_file: str | Path | None = None,
    node_name: str = NODE_NAME,
    *,
    map: str | Path | None = None,
    relative: bool = False,
    max_rate: float | None = None,
    second_half: bool = False,
    fuse: bool = False,
    imu_topic: str | None = None,
    prior_topic: str | None = None,
    estimator: str = "default",
    web_port: int | None = None,
    debug_image: bool = False,
) -> NodeParams:
    """The parameters of ``params_file`` (defaults without one) with the given options on top,
    validated; options left at their defaults keep the file's values.

    ``map`` also turns ``relative`` off, ``prior_topic`` sets ``position_prior_topic``,
    ``web_port`` and ``debug_image`` set the parameters of those names; the
    options are refused as the command line's when of the wrong type.
    """
    params = load_params(params_file, node_name) if params_file else NodeParams()
    overrides: dict[str, Any] = {}
    if map is not None:
        overrides.update(map=str(map), relative=False)
    if relative:
        overrides["relative"] = True
    if max_rate is not None:
        overrides["max_rate"] = float(max_rate)
    if second_half:
        overrides["second_half"] = True
    if fuse:
        overrides["fuse"] = True
    if imu_topic:
        overrides["imu_topic"] = imu_topic
    if prior_topic:
        overrides["position_prior_topic"] = prior_topic
    if estimator != "default":
        overrides["estimator"] = estimator
    if web_port is not None:
        overrides["web_port"] = web_port
    if debug_image:
        overrides["debug_image"] = True
    return with_overrides(params, overrides, "command line").validate()


def domain_id(value: int | str | None = None, environ: Mapping[str, str] = os.environ) -> int:
    """The ROS domain id: ``value``, else ``$ROS_DOMAIN_ID``, else 0; refused outside 0..232."""
    if value is None:
        value = environ.get("ROS_DOMAIN_ID", "0")
    try:
        domain = int(value)
    except ValueError:
        raise ViscompassError(f"ROS_DOMAIN_ID {value!r} is not a number; set 0..232") from None
    if not 0 <= domain <= 232:
        raise ViscompassError(f"ROS domain id {domain} is out of range; use 0..232")
    return domain
