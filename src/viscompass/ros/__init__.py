"""ROS 2 without a ROS installation: bags in and out, and the compass as a node.

- **Heading sources** (:class:`MapHeadingSource`, :class:`RelativeHeadingSource`): frames in,
  :class:`HeadingReading`\\ s out; :func:`frame_step` is the per-frame step that ``bag run`` and
  the node share (position prior, reading, pose message fields, fusion fix).
- **Bags** (ROS 1 ``.bag`` and rosbag2, via rosbags): :func:`open_bag`, :func:`run_bag` (the
  compass over every frame, into a bag, CSV or TUM file) and :func:`build_bag_map` (a map from a
  bag's frames and recorded headings).
- **The node**: :class:`CompassNode` (dropping, rate, second half, fusion; no transport),
  :class:`Recorder` (:func:`record_map`: recording mode, keys and triggers to a saved map) and
  :class:`NodeParams` (:func:`node_params`: a parameters file with options on top); the DDS
  transport (``viscompass.ros.dds``, needs cyclonedds) and a thin rclpy layer (``viscompass.ros.rclpy_node``) call into it.

Importing this package imports no middleware; ``dds`` and ``rclpy_node`` do.
"""

from .bag_map import BagMap, MapOptions, build_bag_map
from .bag_run import RunOptions, RunStats, run_bag
from .bags import open_bag
from .frame_step import FrameStep, frame_step
from .heading_sources import HeadingReading, HeadingSource, MapHeadingSource, RelativeHeadingSource, relative_source
from .node import CompassNode, NodeOutput, Recorder
from .params import NodeParams, domain_id, load_params, node_params
from .pose import PoseFields, pose_fields
from .record import RecordRun, record_map

__all__ = [
    "BagMap",
    "CompassNode",
    "FrameStep",
    "HeadingReading",
    "HeadingSource",
    "MapHeadingSource",
    "MapOptions",
    "NodeOutput",
    "NodeParams",
    "PoseFields",
    "RecordRun",
    "Recorder",
    "RelativeHeadingSource",
    "RunOptions",
    "RunStats",
    "build_bag_map",
    "domain_id",
    "frame_step",
    "load_params",
    "node_params",
    "open_bag",
    "pose_fields",
    "record_map",
    "relative_source",
    "run_bag",
]
