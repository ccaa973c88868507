"""``viscompass ros-node``: the live compass (or map recording) as a ROS 2 node.

The default transport is DDS through ``cyclonedds`` (no ROS installation needed); with
``--transport rclpy`` the same node logic runs as an ``rclpy`` node.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ViscompassError
from .builders import camera_from_args, heading_source_from_args, mount_from_args
from .common import CliContext
from .options import NODE_NAME, add_camera_options, add_compass_options, add_keep_duplicates, add_web_option

if TYPE_CHECKING:
    from ..ros.params import NodeParams


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("ros-node", help="run the compass (or record a map) as a ROS 2 node over DDS")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--map", type=Path, metavar="MAP", help="feature map: publish the absolute heading")
    mode.add_argument("--relative", action="store_true", help="publish the relative yaw (robot_localization differential)")
    mode.add_argument(
        "--record", type=Path, metavar="MAP", help="recording mode: capture frames on a trigger, save MAP at the end"
    )
    parser.add_argument("--params-file", type=Path, metavar="YAML", help="ROS 2 parameters YAML (ros__parameters layout)")
    parser.add_argument("--node-name", default=NODE_NAME, help=f"node name for the parameters file (default {NODE_NAME})")
    parser.add_argument("--domain-id", type=int, metavar="N", help="ROS domain id (default: $ROS_DOMAIN_ID or 0)")
    parser.add_argument("--rate", type=float, metavar="HZ", help="max_rate parameter: frames per second at most")
    parser.add_argument("--second-half", action="store_true", help="second_half parameter: flip the heading by 180 degrees")
    parser.add_argument("--fuse", action="store_true", help="fuse parameter: also publish the fused heading (with --map)")
    parser.add_argument(
        "--imu-topic", metavar="T", help="imu_topic parameter: sensor_msgs/Imu for the fused heading (implies --fuse)"
    )
    parser.add_argument(
        "--prior-topic",
        metavar="T",
        help="position_prior_topic parameter: geometry_msgs/PoseWithCovarianceStamped of a localisation filter, "
        "the position prior of a multi-position map's pose solution",
    )
    add_web_option(parser, "web_port parameter: ")
    parser.add_argument(
        "--debug-image",
        action="store_true",
        help="debug_image parameter: publish /visual_compass/debug_image (sensor_msgs/CompressedImage, JPEG) "
        "with the matched features and the heading, at most debug_image_rate (10) per second",
    )
    parser.add_argument("--transport", choices=("dds", "rclpy"), default="dds", help="dds (cyclonedds, default) or rclpy")
    parser.add_argument("--max-frames", type=int, metavar="N", help="stop after N frames (tests, benchmarks)")
    parser.add_argument("--stats", type=Path, metavar="JSON", help="write the frame counts and latencies here at exit")
    parser.add_argument(
        "--ros-args",
        nargs=argparse.REMAINDER,
        metavar="ARG",
        help="with --transport rclpy, the rest of the line goes to rclpy as ROS arguments "
        "(-p name:=value, --params-file F, -r __node:=N); put it last",
    )
    add_compass_options(parser)
    add_camera_options(parser)
    add_keep_duplicates(parser)
    parser.set_defaults(func=cmd_ros_node)


@contextlib.contextmanager
def _stop_on_signals(stop: threading.Event) -> Iterator[None]:
    """SIGINT and SIGTERM set ``stop`` (a clean shutdown) while the node runs."""
    previous = {sig: signal.signal(sig, lambda *_a: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _dds() -> Any:
    """The DDS transport module (``cyclonedds`` is part of the ``ros`` extra)."""
    try:
        from ..ros import dds
    except ImportError as exc:
        raise ViscompassError(f"the DDS transport needs cyclonedds ({exc}): pip install 'viscompass[ros]'") from None
    return dds


def _transport(args: argparse.Namespace, ctx: CliContext) -> Callable[..., None]:
    """``run(node, params, domain, stop)`` on the chosen transport, its modules imported now."""
    if args.transport == "rclpy":
        import importlib.util

        from ..ros.rclpy_node import run_rclpy_node

        if importlib.util.find_spec("rclpy") is None:
            raise ViscompassError("--transport rclpy needs a sourced ROS 2 installation (no rclpy); use --transport dds")
        return lambda node, params, domain, stop: run_rclpy_node(
            node,
            params,
            args.node_name,
            stop,
            args.max_frames,
            domain_id=domain,
            ros_args=args.ros_args or (),
            info=ctx.info,
            warn=ctx.warn,
        )
    dds = _dds()
    return lambda node, params, domain, stop: dds.run_compass_node(
        node, params, domain, stop, ctx.warn, args.max_frames, info=ctx.info, name=args.node_name
    )


def _params(args: argparse.Namespace) -> NodeParams:
    from ..ros.params import node_params

    return node_params(
        args.params_file,
        args.node_name,
        map=args.map,
        relative=args.relative,
        max_rate=args.rate,
        second_half=args.second_half,
        fuse=args.fuse,
        imu_topic=args.imu_topic,
        prior_topic=args.prior_topic,
        estimator=args.estimator,
        web_port=args.web,
        debug_image=args.debug_image,
    )


def cmd_ros_node(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..atomic import atomic_writer
    from ..ros.heading_sources import MapHeadingSource
    from ..ros.node import CompassNode
    from ..ros.params import domain_id

    if args.web is not None and not 0 <= args.web <= 65535:
        raise ViscompassError(f"--web {args.web} is not a port: give 1..65535 (or 0 for a free one)")
    if args.record is not None and (args.web is not None or args.debug_image):
        raise ViscompassError("--web and --debug-image show the compass's answers: drop them in recording mode (--record)")
    params = _params(args)
    if args.record is None and not params.relative and not params.map:
        raise ViscompassError("give --map MAP, --relative or --record MAP (or 'map:' in the parameters file)")
    if args.ros_args is not None and (args.transport != "rclpy" or args.record is not None):
        raise ViscompassError("--ros-args is read by --transport rclpy only; with dds use --params-file and --domain-id")
    domain = domain_id(args.domain_id)
    stop = threading.Event()
    if args.record is not None:
        return _record(args, ctx, params, domain, stop)
    if not params.relative:
        args.map = Path(params.map)
        args.estimator = params.estimator
    args.relative = params.relative
    source = heading_source_from_args(args)
    mount = source.compass.camera.mount if isinstance(source, MapHeadingSource) else None
    node = CompassNode(source, params, camera_mount=mount_from_args(args) or mount, warn=ctx.warn)
    run = _transport(args, ctx)  # first: a missing extra is the only line printed
    ctx.info(
        f"{args.node_name}: {'relative' if params.relative else 'absolute'} compass on {params.image_topic}, "
        f"publishing {params.pose_topic} in frame {params.output_frame} (domain {domain}, {args.transport})"
    )
    with _stop_on_signals(stop):
        run(node, params, domain, stop)
    summary = node.stats.summary()
    ctx.info(f"{args.node_name}: " + ", ".join(f"{k} {v}" for k, v in summary.items()))
    if args.stats is not None:
        with atomic_writer(args.stats, "w", encoding="utf-8") as handle:
            json.dump(summary, handle, indent=2)
    return 0


def _record(args: argparse.Namespace, ctx: CliContext, params: NodeParams, domain: int, stop: threading.Event) -> int:
    from ..ros.node import Recorder
    from ..ros.record import record_map

    if args.transport == "rclpy":
        raise ViscompassError("recording mode runs on --transport dds only; drop --transport rclpy")

    def transport(
        recorder: Recorder, params: NodeParams, domain: int, stop: threading.Event, warn: Callable[[str], None]
    ) -> None:
        dds = _dds()
        with _stop_on_signals(stop):
            dds.run_recorder(recorder, params, domain, stop, warn)

    result = record_map(
        args.record,
        params,
        domain,
        camera=camera_from_args(args) if args.hfov is None else None,
        hfov_deg=args.hfov,
        mount=mount_from_args(args),
        keep_duplicates=args.keep_duplicates,
        keys=sys.stdin,
        stop=stop,
        transport=transport,
        warn=ctx.warn,
        info=ctx.info,
    )
    fmap = result.fmap
    ctx.info(f"wrote {args.record}: {result.features} {fmap.detector_name} features from {result.frames} frames")
    return 0
