"""``viscompass bag info|map|run``: recorded ROS 1 / rosbag2 bags, no ROS installation needed."""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..absolute.feature_map import MapView, build_feature_map
from ..absolute.mapfile import save_map
from ..atomic import atomic_writer
from ..camera import CameraModel, CameraMount
from ..errors import BagError, ViscompassError
from ..fusion.online import OnlineFusion
from ..geometry import angle_diff
from ..io.predictions import heading_cell
from ..relative.tracker import METHODS
from ..ros import bag_headings, bag_writer, bags
from ..ros.heading_sources import HeadingReading, HeadingSource, MapHeadingSource, relative_source
from ..ros.pose import PoseFields, fused_pose_fields, pose_fields
from ..ros.rosmsg import PositionPrior, position_prior_from_msg
from .common import CliContext, add_camera_options, camera_from_args, mount_from_args, positive_float
from .map_cmd import add_detector_options, add_keep_duplicates, compacted, detector_from_args
from .predict_cmd import add_compass_options, compass_from_args, parse_position

#: How many per-frame warnings a batch prints before it only counts.
MAX_WARNINGS = 10


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("bag", help="inspect bags, build maps from them, run the compass over them")
    bsub = parser.add_subparsers(dest="bag_command", metavar="ACTION", parser_class=type(parser))
    bsub.required = True

    info = bsub.add_parser("info", help="topics, types, counts and image sizes of a bag")
    info.add_argument("bag", type=Path, metavar="BAG", help="ROS 1 .bag file or rosbag2 folder (sqlite3 or mcap)")
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(func=cmd_info)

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
    build.set_defaults(func=cmd_map)

    run = bsub.add_parser("run", help="run the compass over every frame of a bag")
    run.add_argument("bag", type=Path, metavar="BAG")
    run.add_argument("--image-topic", required=True, metavar="T", help="sensor_msgs/Image or CompressedImage topic")
    add_source_options(run)
    run.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="OUT",
        help="a new bag (folder; .mcap for mcap storage, else sqlite3), a .csv, or a .tum trajectory",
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
    run.set_defaults(func=cmd_run)


def add_source_options(parser: argparse.ArgumentParser) -> None:
    """``--map MAP`` (absolute compass) or ``--relative`` (relative tracker)."""
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--map", type=Path, metavar="MAP", help="feature map: the absolute compass")
    mode.add_argument("--relative", action="store_true", help="the relative compass (yaw since the first frame)")
    parser.add_argument(
        "--relative-method", choices=METHODS, default="pl", help="method of the relative compass (default pl, the paper's)"
    )


def add_camera_info_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--camera-info-topic", metavar="T", help="CameraInfo topic (default: beside the image topic, else the only one)"
    )


def heading_source_from_args(args: argparse.Namespace) -> HeadingSource:
    """The absolute compass of ``--map`` or the relative tracker of ``--relative``."""
    if args.relative:
        return relative_source(getattr(args, "relative_method", "pl"))
    return MapHeadingSource(compass_from_args(args))


def _bag_camera(args: argparse.Namespace, ctx: CliContext, reader: Any, default_mount: CameraMount | None) -> CameraModel | None:
    """``--camera``/``--hfov`` first, else the bag's ``camera_info`` (``None`` when there is neither)."""
    if args.camera is not None or args.hfov is not None:
        return None  # the caller's camera_from_args handles explicit options
    topic = args.camera_info_topic or bags.camera_info_topic_for(reader, args.image_topic)
    if topic is None:
        return None
    camera = bags.camera_from_bag(reader, topic, mount_from_args(args) or default_mount)
    ctx.info(f"camera from {topic}: {camera.width}x{camera.height}, hfov {camera.hfov_deg:.1f} deg")
    return camera


class _Warnings:
    def __init__(self, ctx: CliContext):
        self.ctx, self.count = ctx, 0

    def __call__(self, message: str) -> None:
        self.count += 1
        if self.count <= MAX_WARNINGS:
            self.ctx.warn(message)
        elif self.count == MAX_WARNINGS + 1:
            self.ctx.warn("more frames cannot be used; counting only")


# --------------------------------------------------------------------------- info
def cmd_info(args: argparse.Namespace, ctx: CliContext) -> int:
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
    if args.step_deg < 0:
        raise ViscompassError("--step-deg must be >= 0")
    detector = detector_from_args(args)
    warn = _Warnings(ctx)
    kept: list[tuple[str, float, Any]] = []
    with bags.open_bag(args.bag) as reader:
        info = bags.require_topic(reader, args.image_topic, bags.IMAGE_TYPES, "image")
        track = bag_headings.heading_track(reader, args.heading_from, args.max_gap)
        if track.skipped:
            warn(f"{track.skipped} messages of {track.description} could not be read or hold no orientation; skipped")
        camera = _bag_camera(args, ctx, reader, None)
        if camera is None and args.camera is None and args.hfov is None:
            raise BagError(
                f"no camera for {args.image_topic}: the bag has no camera_info topic; "
                "give --camera-info-topic, --camera YAML or --hfov DEG"
            )
        frames = ctx.progress(bags.iter_frames(reader, args.image_topic), desc="bag frames", total=info.msgcount)
        for frame in frames:
            if frame.image is None:
                warn(frame.error)
                continue
            heading = track.heading_at(frame.t)
            if heading is None:
                warn(
                    f"frame {frame.index} (t={frame.t:.3f} s): no heading from {track.description} within "
                    f"{args.max_gap} s; record the heading source or raise --max-gap"
                )
                continue
            if args.step_deg > 0 and any(abs(float(angle_diff(heading, h))) < math.radians(args.step_deg) for _, h, _ in kept):
                continue
            kept.append((f"{args.image_topic}#{frame.index}@{frame.t:.6f}", heading, frame.image))
    if not kept:
        raise BagError(f"no frame of {args.image_topic} has an image and a heading; see the warnings above")
    size = (kept[0][2].shape[1], kept[0][2].shape[0])
    camera = camera or camera_from_args(args, None, size)
    assert camera is not None
    x, y = (args.position[0], args.position[1]) if args.position else (None, None)
    views = [MapView(name, h, (lambda img=img: img), x, y) for name, h, img in kept]
    fmap = compacted(build_feature_map(views, detector, camera, source=str(Path(args.bag).resolve())), args)
    save_map(fmap, args.output)
    ctx.info(
        f"wrote {args.output}: {len(fmap)} {fmap.detector_name} features from {len(fmap.images)} frames"
        + (f" ({warn.count} frames skipped)" if warn.count else "")
    )
    return 2 if warn.count else 0


# --------------------------------------------------------------------------- run
@dataclass
class RunStats:
    frames: int = 0
    answered: int = 0
    bad: int = 0
    with_prior: int = 0
    skipped_messages: int = 0  # messages of other topics that could not be copied
    compass_s: float = 0.0
    total_s: float = 0.0


class _CsvSink:
    def __init__(self, path: Path, relative: bool, fused: bool = False):
        self.relative, self.fused = relative, fused
        self.rows: list[str] = [
            "frame,t,yaw_deg,confidence,yaw_std_deg"
            if relative
            else "frame,t,heading_deg,confidence,matches,heading_std_deg,p_opponent_half,x,y"
            + (",fused_heading_deg,fused_std_deg,flip_probability" if fused else "")
        ]
        self.path = path

    def add(self, frame: bags.BagFrame, reading: HeadingReading | None, pose: PoseFields | None, belief: Any = None) -> None:
        self._add(frame, reading)
        if self.fused:
            self.rows[-1] += (
                ",,,"
                if belief is None
                else f",{heading_cell(math.degrees(belief.heading))},{math.degrees(belief.std):.3f},{belief.flip_probability:.4f}"
            )

    def _add(self, frame: bags.BagFrame, reading: HeadingReading | None) -> None:
        if reading is None or reading.yaw is None:
            self.rows.append(
                f"{frame.index},{frame.t:.9f},,0.000," if self.relative else f"{frame.index},{frame.t:.9f},,0.000,0,,0.500,,"
            )
            return
        std = f"{math.degrees(reading.yaw_std):.3f}" if math.isfinite(reading.yaw_std) else ""  # a std, not an angle to wrap
        if self.relative:
            self.rows.append(f"{frame.index},{frame.t:.9f},{math.degrees(reading.yaw):.4f},{reading.confidence:.3f},{std}")
            return
        x, y = (f"{reading.position[0]:.4f}", f"{reading.position[1]:.4f}") if reading.position else ("", "")
        self.rows.append(
            f"{frame.index},{frame.t:.9f},{heading_cell(math.degrees(reading.yaw))},{reading.confidence:.3f},"
            f"{reading.matches},{std},{(0.5 if reading.p_opponent_half is None else reading.p_opponent_half):.3f},{x},{y}"
        )

    def close(self) -> None:
        with atomic_writer(self.path, "w", encoding="utf-8", newline="") as handle:
            handle.write("\n".join(self.rows) + "\n")


class _TumSink(_CsvSink):
    """TUM trajectory: ``timestamp tx ty tz qx qy qz qw`` per answered frame (for ``evo``)."""

    def __init__(self, path: Path, relative: bool):
        self.path, self.relative, self.rows = path, relative, []

    def add(self, frame: bags.BagFrame, reading: HeadingReading | None, pose: PoseFields | None, belief: Any = None) -> None:
        if pose is not None:
            qx, qy, qz, qw = pose.quaternion
            self.rows.append(f"{pose.stamp_ns * 1e-9:.9f} {pose.x:.6f} {pose.y:.6f} 0.0 {qx:.9f} {qy:.9f} {qz:.9f} {qw:.9f}")

    def close(self) -> None:
        with atomic_writer(self.path, "w", encoding="utf-8", newline="") as handle:
            handle.write("".join(r + "\n" for r in self.rows))


def cmd_run(args: argparse.Namespace, ctx: CliContext) -> int:
    out: Path = args.output
    kind = "csv" if out.suffix.lower() == ".csv" else "tum" if out.suffix.lower() == ".tum" else "bag"
    if kind == "bag" and out.exists():
        raise BagError(f"output bag {out} exists already; give a new name or remove it")
    frame_id = args.frame_id or ("odom" if args.relative else "map")
    args.fuse = bool(args.fuse or args.imu_topic)
    if args.fuse and args.relative:
        raise ViscompassError(
            "--fuse needs absolute fixes: use it with --map (fuse a relative track with viscompass fuse --relative)"
        )
    if args.prior_topic and args.relative:
        raise ViscompassError("--prior-topic needs --map: the relative compass has no field position")
    source = heading_source_from_args(args)
    with bags.open_bag(args.bag) as reader:
        info = bags.require_topic(reader, args.image_topic, bags.IMAGE_TYPES, "image")
        imu = bags.require_topic(reader, args.imu_topic, (bags.IMU_TYPE,), "IMU") if args.imu_topic else None
        prior = None
        if args.prior_topic:
            prior = bags.require_topic(reader, args.prior_topic, (bags.POSE_COV_TYPE,), "position prior")
        fusion = OnlineFusion() if args.fuse else None
        camera = None
        if not source.relative:
            mount = source.compass.camera.mount if isinstance(source, MapHeadingSource) else None
            camera = _bag_camera(args, ctx, reader, mount)
        warn = _Warnings(ctx)
        if kind == "bag":
            with bag_writer.new_bag(out) as writer:
                copier = None if args.compass_topics_only else bag_writer.BagCopier(reader, writer)
                topics = bag_writer.CompassTopics(writer, field_side=not source.relative)
                if fusion is not None:
                    topics.add_fused()
                stats = _run_frames(
                    args, ctx, reader, info, source, camera, frame_id, warn, copier, topics, None, fusion, imu, prior
                )
        else:
            fused_columns = fusion is not None and kind == "csv"
            sink = _CsvSink(out, source.relative, fused_columns) if kind == "csv" else _TumSink(out, source.relative)
            stats = _run_frames(args, ctx, reader, info, source, camera, frame_id, warn, None, None, sink, fusion, imu, prior)
            sink.close()
    total = max(stats.total_s, 1e-9)
    ctx.info(
        f"wrote {out}: {stats.frames} frames, {stats.answered} with a heading, {stats.bad} unusable"
        + (f", {stats.with_prior} with a position prior" if args.prior_topic else "")
        + "; "
        f"{stats.frames / total:.1f} frames/s ({stats.compass_s / total:.0%} in the compass)"
    )
    if stats.skipped_messages:
        ctx.warn(f"{stats.skipped_messages} messages of other topics could not be copied into {out}")
    if stats.bad:
        ctx.warn(f"{stats.bad} of {stats.frames} frames could not be used")
    return 2 if stats.bad or stats.skipped_messages else 0


def _run_frames(
    args: argparse.Namespace,
    ctx: CliContext,
    reader: Any,
    info: Any,
    source: HeadingSource,
    camera: CameraModel | None,
    frame_id: str,
    warn: _Warnings,
    copier: bag_writer.BagCopier | None,
    topics: bag_writer.CompassTopics | None,
    sink: _CsvSink | None,
    fusion: OnlineFusion | None = None,
    imu: Any | None = None,
    prior: Any | None = None,
) -> RunStats:
    """One pass over the bag: every message copied (bag output), every image frame run.

    With ``prior`` (a ``PoseWithCovarianceStamped`` topic), the newest estimate stamped within
    ``--max-prior-age`` of a frame is its position prior.

    With ``fusion``, IMU z rates and compass readings feed the heading filter on the bag's log
    time (the order the messages are read in; header stamps of different sensors may interleave).
    """
    stats = RunStats()
    image_conns = {(c.id, id(c.owner)) for c in info.connections}
    imu_conns = {(c.id, id(c.owner)) for c in imu.connections} if imu is not None else set()
    prior_conns = {(c.id, id(c.owner)) for c in prior.connections} if prior is not None else set()
    side = tuple(c for t in (imu, prior) if t is not None for c in t.connections)
    connections = () if copier is not None else tuple(info.connections) + side
    latest_prior: PositionPrior | None = None
    bar = iter(ctx.progress(range(info.msgcount), desc="bag run", total=info.msgcount))
    start = time.perf_counter()

    def read() -> Iterator[tuple[Any, int, bytes, bags.BagFrame | None]]:
        index = 0
        for conn, log_ns, raw in reader.messages(connections=connections):
            frame = None
            if (conn.id, id(conn.owner)) in image_conns:
                frame = bags.decode_frame(reader, info.msgtype, index, log_ns, raw)
                index += 1
            yield conn, log_ns, raw, frame

    for conn, log_ns, raw, frame in bags.prefetch(read()):
        if copier is not None:
            try:
                copier.write(conn, log_ns, raw)
            except bag_writer.UnreadableMessage as exc:  # one malformed message of another topic: skipped
                stats.skipped_messages += 1
                warn(f"{exc} at {log_ns * 1e-9:.3f} s; skipped")
        if fusion is not None and (conn.id, id(conn.owner)) in imu_conns:
            try:
                fusion.gyro(log_ns * 1e-9, float(reader.deserialize(raw, conn.msgtype).angular_velocity.z))
            except Exception as exc:  # noqa: BLE001 - a malformed IMU message is skipped, not fatal
                warn(f"IMU message at {log_ns * 1e-9:.3f} s cannot be read ({type(exc).__name__}); skipped")
            continue
        if (conn.id, id(conn.owner)) in prior_conns:
            try:
                latest_prior = position_prior_from_msg(reader.deserialize(raw, conn.msgtype))
            except Exception as exc:  # noqa: BLE001 - a malformed or unusable estimate is skipped, not fatal
                warn(f"position prior at {log_ns * 1e-9:.3f} s skipped: {exc}")
            continue
        if frame is None:
            continue
        next(bar, None)
        stats.frames += 1
        reading = None
        if frame.image is None:
            stats.bad += 1
            warn(frame.error)
        else:
            t0 = time.perf_counter()
            try:
                near = None if latest_prior is None else latest_prior.near(frame.stamp_ns or frame.log_ns, args.max_prior_age)
                stats.with_prior += near is not None
                reading = source.read(frame.image, frame.t, camera, near)
            except ViscompassError as exc:
                stats.bad += 1
                warn(f"frame {frame.index}: {exc}")
            stats.compass_s += time.perf_counter() - t0
        pose = pose_fields(reading, frame.stamp_ns or frame.log_ns, frame_id) if reading is not None else None
        stats.answered += pose is not None
        belief = None
        if fusion is not None:
            yaw = None if reading is None else reading.yaw
            conf = 0.0 if reading is None else reading.confidence
            belief = fusion.fix(frame.log_ns * 1e-9, yaw, conf, None if reading is None else reading.yaw_std)
        if topics is not None:
            confidence = reading.confidence if reading is not None else 0.0
            topics.write(frame.log_ns, pose, confidence, None if reading is None else reading.p_opponent_half)
            if belief is not None:
                topics.write_fused(
                    frame.log_ns, fused_pose_fields(belief, frame.stamp_ns or frame.log_ns, frame_id), belief.flip_probability
                )
        if sink is not None:
            sink.add(frame, reading, pose, belief)
    stats.total_s = time.perf_counter() - start
    return stats
