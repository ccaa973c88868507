"""``bag run``: the compass over every frame of a bag, into a new bag, a CSV or a TUM trajectory.

One pass reads the bag in log order: every message is copied (bag output), IMU z rates and
position priors are taken as they come, and every image frame goes through
:func:`viscompass.ros.frame_step.frame_step`. A frame that cannot be used is counted, reported
through ``warn`` and (with fusion) fused as a no-answer fix.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..camera import CameraModel, CameraMount
from ..errors import BagError, ViscompassError
from ..fusion.online import OnlineFusion
from ..progress import Progress
from . import bag_headings, bag_writer, bags
from .bag_sinks import CsvSink, FrameSink, TumSink
from .frame_step import FrameStep, frame_step
from .heading_sources import HeadingSource, MapHeadingSource
from .rosmsg import PositionPrior, position_prior_from_msg

#: ``progress(items, desc, total)``: an iterator over ``items`` that shows progress.
Progress = Progress


@dataclass(frozen=True)
class RunOptions:
    """What ``bag run`` reads and writes besides the heading source.

    frame_id : frame of the published pose; ``None``: ``map`` (``odom`` for a relative source).
    prior_topic, max_prior_age : position priors (``PoseWithCovarianceStamped``) and how far from
        a frame's stamp one is used (s).
    fuse, imu_topic : also the fused heading; an IMU topic implies ``fuse``.
    compass_topics_only : an output bag without a copy of the input.
    bag_camera : use the bag's ``camera_info`` (``camera_info_topic``, default beside the image
        topic) with ``mount`` (default: the map camera's); ``False`` keeps the compass's camera.
    """

    image_topic: str
    frame_id: str | None = None
    prior_topic: str | None = None
    max_prior_age: float = 1.0
    fuse: bool = False
    imu_topic: str | None = None
    compass_topics_only: bool = False
    bag_camera: bool = True
    camera_info_topic: str | None = None
    mount: CameraMount | None = None
    #: a camera on a moving head: the mount per frame from the bag's tf (``base_frame`` <- the
    #: image's frame_id at its stamp; ``None``: base_footprint or base_link), within ``tf_max_gap`` s
    mount_from_tf: bool = False
    base_frame: str | None = None
    tf_max_gap: float = 0.1

    @property
    def fusing(self) -> bool:
        return self.fuse or bool(self.imu_topic)


@dataclass
class RunStats:
    frames: int = 0
    answered: int = 0
    bad: int = 0
    with_prior: int = 0
    skipped_messages: int = 0  # messages of other topics that could not be copied
    no_tf: int = 0  # with mount_from_tf: frames without their camera transform (no answer, counted in bad too)
    damaged: str = ""  # why the bag could not be read to its end (what came before was run)
    compass_s: float = 0.0
    total_s: float = 0.0


def output_kind(path: Path) -> str:
    """``csv``, ``tum`` or ``bag``: what ``bag run`` writes to ``path``."""
    suffix = path.suffix.lower()
    return "csv" if suffix == ".csv" else "tum" if suffix == ".tum" else "bag"


def check_run(output: Path, options: RunOptions, relative: bool) -> None:
    """Refuse (``ViscompassError``) a run that cannot work, before the heading source is made."""
    check_output(output)
    check_options(options, relative)


def check_output(output: Path) -> None:
    """Refuse an output bag that exists already (``BagError``)."""
    if output_kind(output) == "bag" and output.exists():
        raise BagError(f"output bag {output} exists already; give a new name or remove it")


def check_options(options: RunOptions, relative: bool) -> None:
    """Refuse (``ViscompassError``) options that do not go together, whatever the bag."""
    if options.fusing and relative:
        raise ViscompassError(
            "--fuse needs absolute fixes: use it with --map (fuse a relative track with viscompass fuse --relative)"
        )
    if options.mount_from_tf and relative:
        raise ViscompassError("--mount-from-tf needs --map: the relative compass has no camera mount")
    if not 0 < options.tf_max_gap < math.inf:
        raise ViscompassError(f"--tf-max-gap must be > 0 seconds, got {options.tf_max_gap}")
    if options.prior_topic and relative:
        raise ViscompassError("--prior-topic needs --map: the relative compass has no field position")


def run_bag(
    bag: Path,
    output: Path,
    source: HeadingSource,
    *,
    options: RunOptions,
    progress: Progress | None = None,
    warn: Callable[[str], None] | None = None,
    info: Callable[[str], None] | None = None,
) -> RunStats:
    """Run ``source`` over the frames of ``options.image_topic`` in ``bag``, writing ``output``."""
    check_run(output, options, source.relative)
    kind = output_kind(output)
    warn = warn or (lambda _m: None)
    with bags.open_bag(bag) as reader:
        run = _Pass(reader, source, options, warn)
        run.camera = _camera(reader, source, options, info)
        if kind == "bag":
            with bag_writer.new_bag(output, info=info) as writer:
                copier = None if options.compass_topics_only else bag_writer.BagCopier(reader, writer)
                topics = bag_writer.CompassTopics(writer, field_side=not source.relative)
                if run.fusion is not None:
                    topics.add_fused()
                return run.run(progress, copier=copier, topics=topics)
        fused_columns = run.fusion is not None and kind == "csv"
        sink: FrameSink = CsvSink(output, source.relative, fused_columns) if kind == "csv" else TumSink(output, source.relative)
        stats = run.run(progress, sink=sink)
        sink.close()
        return stats


def _camera(reader: Any, source: HeadingSource, options: RunOptions, info: Callable[[str], None] | None) -> CameraModel | None:
    """The bag's camera for an absolute source (``None``: the compass's own camera)."""
    if source.relative or not options.bag_camera:
        return None
    default = source.compass.camera.mount if isinstance(source, MapHeadingSource) else None
    found = bags.bag_camera(reader, options.image_topic, options.camera_info_topic, options.mount or default)
    if found is None:
        return None
    topic, camera = found
    if info is not None:
        info(f"camera from {topic}: {camera.width}x{camera.height}, hfov {camera.hfov_deg:.1f} deg")
    return camera


def _key(conn: Any) -> tuple[int, int]:
    return conn.id, id(conn.owner)


class _Pass:
    """One pass over the bag (its state: stats, fusion, the newest position prior)."""

    def __init__(self, reader: Any, source: HeadingSource, options: RunOptions, warn: Callable[[str], None]):
        self.reader, self.source, self.options, self.warn = reader, source, options, warn
        self.frame_id = options.frame_id or ("odom" if source.relative else "map")
        self.info = bags.require_topic(reader, options.image_topic, bags.IMAGE_TYPES, "image")
        self.imu = bags.require_topic(reader, options.imu_topic, (bags.IMU_TYPE,), "IMU") if options.imu_topic else None
        self.prior = None
        if options.prior_topic:
            self.prior = bags.require_topic(reader, options.prior_topic, (bags.POSE_COV_TYPE,), "position prior")
        self.fusion = OnlineFusion() if options.fusing else None
        self.mounts = None
        if options.mount_from_tf:
            self.mounts = bag_headings.BagMounts(reader, options.base_frame, options.tf_max_gap, self._damaged)
        self.camera: CameraModel | None = None
        self.stats = RunStats()
        self.latest_prior: PositionPrior | None = None

    def _messages(self, copying: bool) -> Iterator[tuple[Any, int, bytes, bags.BagFrame | None]]:
        image_conns = {_key(c) for c in self.info.connections}
        side = tuple(c for t in (self.imu, self.prior) if t is not None for c in t.connections)
        connections = () if copying else tuple(self.info.connections) + side
        index = 0
        for conn, log_ns, raw in bags.messages(self.reader, connections, self._damaged):
            frame = None
            if _key(conn) in image_conns:
                frame = bags.decode_frame(self.reader, self.info.msgtype, index, log_ns, raw)
                index += 1
            yield conn, log_ns, raw, frame

    def _damaged(self, damage: bags.DamagedBagError) -> None:
        """A damaged record ends the pass: the output keeps what came before."""
        self.stats.damaged = str(damage)

    def run(
        self,
        progress: Progress | None,
        copier: bag_writer.BagCopier | None = None,
        topics: bag_writer.CompassTopics | None = None,
        sink: FrameSink | None = None,
    ) -> RunStats:
        """Copy every message (with ``copier``), take IMU rates and priors, run every frame.

        With fusion, IMU z rates and compass readings feed the heading filter on the bag's log
        time (the order the messages are read in; header stamps of different sensors may interleave).
        """
        count = self.info.msgcount
        bar = iter(progress(range(count), "bag run", count) if progress is not None else range(count))
        imu_conns = {_key(c) for c in self.imu.connections} if self.imu is not None else set()
        prior_conns = {_key(c) for c in self.prior.connections} if self.prior is not None else set()
        start = time.perf_counter()
        for conn, log_ns, raw, frame in bags.prefetch(self._messages(copier is not None)):
            if copier is not None:
                self._copy(copier, conn, log_ns, raw)
            if self.fusion is not None and _key(conn) in imu_conns:
                self._gyro(conn, log_ns, raw)
            elif _key(conn) in prior_conns:
                self._position_prior(conn, log_ns, raw)
            elif frame is not None:
                next(bar, None)
                self._frame(frame, topics, sink)
        self.stats.total_s = time.perf_counter() - start
        return self.stats

    def _copy(self, copier: bag_writer.BagCopier, conn: Any, log_ns: int, raw: bytes) -> None:
        try:
            copier.write(conn, log_ns, raw)
        except bag_writer.UnreadableMessage as exc:  # one malformed message of another topic: skipped
            self.stats.skipped_messages += 1
            self.warn(f"{exc} at {log_ns * 1e-9:.3f} s; skipped")

    def _gyro(self, conn: Any, log_ns: int, raw: bytes) -> None:
        assert self.fusion is not None
        try:
            self.fusion.gyro(log_ns * 1e-9, float(self.reader.deserialize(raw, conn.msgtype).angular_velocity.z))
        except Exception as exc:  # noqa: BLE001 - a malformed IMU message is skipped, not fatal
            self.warn(f"IMU message at {log_ns * 1e-9:.3f} s cannot be read ({type(exc).__name__}); skipped")

    def _position_prior(self, conn: Any, log_ns: int, raw: bytes) -> None:
        try:
            self.latest_prior = position_prior_from_msg(self.reader.deserialize(raw, conn.msgtype))
        except Exception as exc:  # noqa: BLE001 - a malformed or unusable estimate is skipped, not fatal
            self.warn(f"position prior at {log_ns * 1e-9:.3f} s skipped: {exc}")

    def _step(self, frame: bags.BagFrame) -> FrameStep:
        """The frame through the compass; a bad frame is counted, reported and fused without an answer."""
        stamp_ns = frame.stamp_ns or frame.log_ns
        kwargs: dict[str, Any] = dict(stamp_ns=stamp_ns, frame_id=self.frame_id, fusion=self.fusion, fusion_t=frame.log_ns * 1e-9)
        if frame.image is None:
            self.stats.bad += 1
            self.warn(frame.error)
            return frame_step(self.source, None, t=frame.t, **kwargs)
        if self.mounts is not None:
            kwargs["mount"], why = self.mounts.at(frame.frame_id, frame.t)
            if kwargs["mount"] is None:
                self.stats.bad += 1
                self.stats.no_tf += 1
                self.warn(f"frame {frame.index}: {why}; no answer")
                return frame_step(self.source, None, t=frame.t, **kwargs)
        t0 = time.perf_counter()
        try:
            near = None if self.latest_prior is None else self.latest_prior.near(stamp_ns, self.options.max_prior_age)
            self.stats.with_prior += near is not None
            step = frame_step(self.source, frame.image, t=frame.t, camera=self.camera, prior=near, **kwargs)
        except ViscompassError as exc:
            self.stats.bad += 1
            self.warn(f"frame {frame.index}: {exc}")
            step = frame_step(self.source, None, t=frame.t, **kwargs)
        self.stats.compass_s += time.perf_counter() - t0
        return step

    def _frame(self, frame: bags.BagFrame, topics: bag_writer.CompassTopics | None, sink: FrameSink | None) -> None:
        self.stats.frames += 1
        step = self._step(frame)
        self.stats.answered += step.pose is not None
        if topics is not None:
            topics.write(frame.log_ns, step.pose, step.confidence, step.p_opponent_half)
            if step.belief is not None:
                topics.write_fused(frame.log_ns, step.fused_pose, step.belief.flip_probability)
        if sink is not None:
            sink.add(frame, step.reading, step.pose, step.belief)
