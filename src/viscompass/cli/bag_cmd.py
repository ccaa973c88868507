"""``viscompass bag info|map|run``: recorded ROS 1 / rosbag2 bags, no ROS installation needed."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .builders import camera_from_args, detector_from_args, heading_source_from_args, mount_from_args
from .common import CliContext, WarningLimiter
from .options import (
    add_camera_info_option,
    add_camera_options,
    add_cluster_options,
    add_compass_options,
    add_detector_options,
    add_head_tf_options,
    add_keep_duplicates,
    add_source_options,
    parse_position,
    positive_float,
    workers_arg,
)

if TYPE_CHECKING:
    from ..camera import CameraModel

#: How many per-frame warnings a batch prints before it only counts.
MAX_WARNINGS = 10


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("bag", help="inspect bags, build maps from them, run the compass over them")
    bsub = parser.add_subparsers(dest="bag_command", metavar="ACTION", parser_class=type(parser))
    bsub.required = True

    _register_info(bsub)
    _register_map(bsub)
    _register_run(bsub)


def _register_info(bsub: argparse._SubParsersAction) -> None:
    info = bsub.add_parser("info", help="topics, types, counts and image sizes of a bag")
    info.add_argument("bag", type=Path, metavar="BAG", help="ROS 1 .bag file or rosbag2 folder (sqlite3 or mcap)")
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(func=cmd_info)


def _register_map(bsub: argparse._SubParsersAction) -> None:
    build = bsub.add_parser("map", help="build a feature map from a bag's frames and headings")
    build.add_argument("bag", type=Path, metavar="BAG")
    build.add_argument("--image-topic", required=True, metavar="T", help="sensor_msgs/Image or CompressedImage topic")
    build.add_argument(
        "--heading-from",
        required=True,
        metavar="SOURCE",
        help="tf, tf:PARENT:CHILD, an Odometry/PoseStamped/PoseWithCovarianceStamped topic, or a CSV t,heading_deg",
    )
    build.add_argument("-o", "--output", type=Path, required=True, metavar="MAP", help="map file to write")
    build.add_argument(
        "--step-deg",
        type=float,
        default=10.0,
        metavar="DEG",
        help="keep a frame when its heading is DEG from all kept (default 10; 0: all)",
    )
    build.add_argument(
        "--max-gap", type=float, default=0.25, metavar="S", help="longest time to the nearest heading sample (default 0.25 s)"
    )
    build.add_argument("--position", type=parse_position, metavar="X,Y", help="field position of the recording (m)")
    add_camera_info_option(build)
    add_detector_options(build)
    add_keep_duplicates(build)
    add_camera_options(build)
    add_head_tf_options(build)
    build.set_defaults(func=cmd_map)


def _register_run(bsub: argparse._SubParsersAction) -> None:
    run = bsub.add_parser("run", help="run the compass over every frame of a bag (or of several, in parallel)")
    run.add_argument(
        "bags", type=Path, nargs="+", metavar="BAG", help="bags; several are one task each (-o with {name}, e.g. out/{name}.csv)"
    )
    run.add_argument("--image-topic", required=True, metavar="T", help="sensor_msgs/Image or CompressedImage topic")
    add_source_options(run)
    run.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="OUT",
        help="a new bag (folder; .mcap for mcap storage, else sqlite3), a .csv, or a .tum trajectory; "
        "{name} in it is each BAG's name",
    )
    run.add_argument(
        "--compass-topics-only", action="store_true", help="an output bag with only the compass's topics (no copy of the input)"
    )
    run.add_argument("--frame-id", metavar="FRAME", help="frame of the published pose (default map; odom with --relative)")
    run.add_argument(
        "--prior-topic",
        metavar="T",
        help="geometry_msgs/PoseWithCovarianceStamped topic of a localisation filter: the position prior of a "
        "multi-position map's pose solution (with --map)",
    )
    run.add_argument(
        "--max-prior-age",
        type=positive_float,
        default=1.0,
        metavar="S",
        help="use a prior for frames stamped within S seconds of it (default 1)",
    )
    fuse = run.add_argument_group("fusion (with --map): one heading over time, see viscompass fuse")
    fuse.add_argument(
        "--fuse", action="store_true", help="also write the fused heading (/visual_compass/fused_pose, flip_probability)"
    )
    fuse.add_argument(
        "--imu-topic", metavar="T", help="sensor_msgs/Imu topic whose z rate drives the fused heading (implies --fuse)"
    )
    add_camera_info_option(run)
    add_compass_options(run)
    add_camera_options(run)
    add_head_tf_options(run)
    add_cluster_options(run, "default: 0")
    run.set_defaults(func=cmd_run)


# --------------------------------------------------------------------------- info
def cmd_info(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..ros import bags

    with bags.open_bag(args.bag) as reader:
        rows = bags.topic_table(reader)
        duration = reader.duration * 1e-9 if reader.message_count else 0.0
        kind = "ROS 1" if not reader.is2 else f"rosbag2 ({', '.join(sorted({_storage(r) for r in reader.readers}))})"
        if args.json:
            print(
                json.dumps(
                    {
                        "bag": str(args.bag),
                        "format": kind,
                        "duration_s": round(duration, 3),
                        "messages": reader.message_count,
                        "topics": [
                            {
                                "topic": r.topic,
                                "type": r.msgtype,
                                "count": r.count,
                                "image_size": list(r.image_size) if r.image_size else None,
                                "encoding": r.encoding or None,
                            }
                            for r in rows
                        ],
                    },
                    indent=2,
                )
            )
            return 0
    print(f"bag:       {args.bag} ({kind})")
    print(f"duration:  {duration:.2f} s, {sum(r.count for r in rows)} messages")
    width = max([len(r.topic) for r in rows] + [5])
    twidth = max([len(r.msgtype) for r in rows] + [4])
    print(f"{'topic':<{width}}  {'type':<{twidth}}  {'count':>7}  image")
    for r in rows:
        image = f"{r.image_size[0]}x{r.image_size[1]} {r.encoding}" if r.image_size else ""
        print(f"{r.topic:<{width}}  {r.msgtype:<{twidth}}  {r.count:>7}  {image}".rstrip())
    return 0


def _storage(reader: Any) -> str:
    """``mcap`` or ``sqlite3``: the storage files of a rosbag2 folder."""
    path = Path(getattr(reader, "path", ""))
    return "mcap" if any(path.glob("*.mcap")) else "sqlite3" if any(path.glob("*.db3")) else "unknown"


# --------------------------------------------------------------------------- map
def cmd_map(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..absolute.mapfile import save_map
    from ..ros.bag_map import MapOptions, build_bag_map

    options = MapOptions(
        image_topic=args.image_topic,
        heading_from=args.heading_from,
        step_deg=args.step_deg,
        max_gap=args.max_gap,
        position=args.position,
        camera_info_topic=args.camera_info_topic,
        mount=mount_from_args(args),
        compact=not args.keep_duplicates,
        mount_from_tf=args.mount_from_tf,
        base_frame=args.base_frame,
        tf_max_gap=args.tf_max_gap,
    )
    detector = detector_from_args(args)
    explicit = args.camera is not None or args.hfov is not None

    def camera_for_size(size: tuple[int, int]) -> CameraModel:
        camera = camera_from_args(args, None, size)
        assert camera is not None  # --camera or --hfov
        return camera

    warn = WarningLimiter(ctx, MAX_WARNINGS)
    result = build_bag_map(
        args.bag,
        detector,
        options=options,
        camera_for_size=camera_for_size if explicit else None,
        progress=ctx.progress_fn,
        warn=warn,
        info=ctx.info,
    )
    fmap = result.fmap
    save_map(fmap, args.output)
    ctx.info(
        f"wrote {args.output}: {len(fmap)} {fmap.detector_name} features from {len(fmap.images)} frames"
        + (f" ({warn.count} frames skipped)" if warn.count else "")
    )
    if result.damaged:
        ctx.warn(f"{result.damaged}; the map has the frames before it")
    return 2 if warn.count or result.damaged else 0


# --------------------------------------------------------------------------- run
def cmd_run(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..ros.bag_run import RunOptions, check_run, run_bag

    options = RunOptions(
        image_topic=args.image_topic,
        frame_id=args.frame_id,
        prior_topic=args.prior_topic,
        max_prior_age=args.max_prior_age,
        fuse=args.fuse,
        imu_topic=args.imu_topic,
        compass_topics_only=args.compass_topics_only,
        bag_camera=args.camera is None and args.hfov is None,  # else the compass has the camera of the options
        camera_info_topic=args.camera_info_topic,
        mount=mount_from_args(args),
        mount_from_tf=args.mount_from_tf,
        base_frame=args.base_frame,
        tf_max_gap=args.tf_max_gap,
    )
    if len(args.bags) > 1 or args.workers or args.scheduler is not None:
        return _run_batch(args, ctx, options)
    out: Path = args.output
    check_run(out, options, args.relative)
    source = heading_source_from_args(args)
    warn = WarningLimiter(ctx, MAX_WARNINGS)
    stats = run_bag(args.bags[0], out, source, options=options, progress=ctx.progress_fn, warn=warn, info=ctx.info)
    return _report_run(args, ctx, out, stats)


def _run_batch(args: argparse.Namespace, ctx: CliContext, options: Any) -> int:
    """Several bags (or ``--workers``/``--scheduler``): one task per bag; a bad bag fails alone."""
    from ..evaluation.batch_runs import run_bags

    batch = run_bags(
        args.bags,
        args.output,
        heading_source_from_args(args),
        options=options,
        workers=workers_arg(args.workers),
        scheduler=args.scheduler,
        progress=ctx.progress_fn,
        warn=WarningLimiter(ctx, MAX_WARNINGS),
        info=ctx.info,
    )
    problems = [_report_run(args, ctx, batch.outputs[bag], stats) for bag, stats in batch.results.items()]
    for bag, reason in batch.failed.items():
        ctx.warn(f"{bag} failed: {reason}")
    if batch.failed:
        ctx.warn(f"{len(batch.failed)} of {len(args.bags)} bags failed; the others were written")
    return 2 if batch.failed or any(problems) else 0


def _report_run(args: argparse.Namespace, ctx: CliContext, out: Path, stats: Any) -> int:
    """The summary line and warnings of one bag's run; 2 when a frame or a message was lost."""
    total = max(stats.total_s, 1e-9)
    ctx.info(
        f"wrote {out}: {stats.frames} frames, {stats.answered} with a heading, {stats.bad} unusable"
        + (f", {stats.with_prior} with a position prior" if args.prior_topic else "")
        + (f", {stats.no_tf} without their camera transform" if args.mount_from_tf else "")
        + "; "
        f"{stats.frames / total:.1f} frames/s ({stats.compass_s / total:.0%} in the compass)"
    )
    if stats.skipped_messages:
        ctx.warn(f"{stats.skipped_messages} messages of other topics could not be copied into {out}")
    if stats.bad:
        ctx.warn(f"{stats.bad} of {stats.frames} frames could not be used")
    if stats.damaged:
        ctx.warn(f"{stats.damaged}; {out} has the frames before it")
    return 2 if stats.bad or stats.skipped_messages or stats.damaged else 0
