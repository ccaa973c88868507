"""The compass node's logic, free of any transport (DDS and rclpy layers call into it).

- **Newest frame only.** The transport hands every received image to :meth:`CompassNode.offer`;
  it replaces the one waiting, so the worker never works through a queue of old frames
  (replaced frames are counted as ``dropped``).
- **Stale frames.** A frame older than ``max_age`` when its turn comes is dropped (``stale``).
- **Rate limit.** At most ``max_rate`` frames per second are processed (0: no limit).
- **Second half.** The heading is flipped by 180 degrees while ``second_half`` is set.
- **Image scale** (``image_scale``, absolute compass): each image is scaled down before the
  compass (the camera model follows the image's size): at 0.5 the detector sees a quarter of
  the pixels, for a live camera whose frames come faster than the full image can be processed.
- **Bad frames** (unknown encoding, wrong size, undecodable) are counted and skipped.
- **Fusion** (``fuse`` / ``imu_topic``, absolute compass): IMU z rates are buffered in arrival
  order (an IMU's stamps increase) and fed to the heading filter (:mod:`viscompass.fusion`) up to
  each frame's stamp before its fix, so the filter sees time order although images and IMU come
  on different threads; samples older than the filter's time are dropped and counted
  (``imu_late``). A transport may instead leave the IMU messages queued and hand them over
  when the worker asks, before each fix (:attr:`CompassNode.imu_queued`; the DDS transport's
  reader history), so that no callback per sample takes the GIL from the compass; the rclpy
  transport subscribes raw and reads only the stamp and the z rate (:meth:`CompassNode.imu_cdr`).
  A fall message makes the heading unknown; the second-half flag turns the belief by 180
  degrees with the fixes.
- **A moving head** (``mount_from_tf``): the camera's mount per frame is the tf rotation of the
  image's ``frame_id`` (an optical frame) in ``base_frame`` at the frame's stamp, looked up
  when the frame is processed (:meth:`viscompass.ros.tf.TfBuffer.mount`): the bearings carry
  the head's pan and tilt and the published heading is the base's. A frame whose transform is
  missing, or further than ``tf_max_gap`` from every sample of a moving edge, is counted
  (``no_tf``) and skipped, never answered with a wrong mount.
- **Position prior** (``position_prior_topic``, absolute compass): the newest
  ``PoseWithCovarianceStamped`` of a localisation filter constrains the compass's pose solution
  (two landmarks then suffice) for frames stamped within ``max_prior_age`` of it. It is in the
  output frame, so in the second half it is turned back into the map's frame.
"""

from __future__ import annotations

import collections
import math
import os
import re
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..absolute.feature_map import FeatureMap, MapView, build_feature_map
from ..atomic import write_bytes_atomic
from ..camera import CameraModel, CameraMount, camera_info_yaml
from ..errors import ViscompassError
from ..features import create_detector
from ..fusion.heading_filter import HeadingBelief
from ..fusion.online import OnlineFusion
from ..io.dataset import CAMERA_NAME, DatasetEntry, write_index
from .frame_step import frame_step
from .heading_sources import HeadingReading, HeadingSource
from .params import NodeParams
from .pose import PoseFields
from .rosmsg import (
    PositionPrior,
    camera_from_info_msg,
    image_from_msg,
    imu_rate_from_cdr,
    position_prior_from_msg,
    stamp_to_ns,
)
from .tf import TfBuffer
from .window import SampleWindow


@dataclass(frozen=True)
class Frame:
    """An image message as received: the message, its receive time (monotonic s) and stamp."""

    msg: Any
    received: float
    stamp_ns: int


@dataclass(frozen=True)
class NodeOutput:
    """What to publish for one frame."""

    pose: PoseFields | None  # None: no answer, or below min_confidence
    confidence: float
    p_opponent_half: float | None
    received: float
    reading: HeadingReading
    fused: HeadingBelief | None = None  # with fusion: the filter's belief at the frame's stamp
    fused_pose: PoseFields | None = None
    fusion_cpu: float = 0.0  # CPU time (s) of this thread in the fusion step (IMU samples, fix, belief)
    #: the frame as received and its decoded image (for the live page and the debug image)
    frame: Frame | None = field(default=None, repr=False, compare=False)
    image: Any = field(default=None, repr=False, compare=False)


@dataclass
class NodeStats:
    received: int = 0
    processed: int = 0
    published: int = 0
    dropped: int = 0  # replaced by a newer frame before their turn
    stale: int = 0  # older than max_age when their turn came
    bad: int = 0  # could not be decoded or used
    imu_late: int = 0  # IMU samples (or fixes) older than the heading filter's time, dropped
    prior_used: int = 0  # frames estimated with a position prior
    publish_failed: int = 0  # outputs whose publishing raised (counted in bad too)
    no_tf: int = 0  # with mount_from_tf: frames skipped as their camera transform was missing or stale
    worker_cpu_s: float = 0.0  # CPU time of the thread that ran :meth:`CompassNode.spin`, when it ended
    #: per published frame, the latest 100 000 (an hour at 30 Hz): received to published, seconds
    latencies: SampleWindow = field(default_factory=SampleWindow)
    #: per published frame: (waiting for the worker, decode + compass, publishing), seconds
    stages: SampleWindow = field(default_factory=lambda: SampleWindow(width=3))
    #: per published frame, the worker thread's CPU time: (decode + compass, fusion, publishing), seconds
    cpu: SampleWindow = field(default_factory=lambda: SampleWindow(width=3))
    #: counts of the node's other parts (the live feed's, :meth:`viscompass.ros.live_feed.LiveFeed.counts`),
    #: read at each :meth:`summary`
    more_counts: list[Callable[[], dict[str, int]]] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            k: getattr(self, k)
            for k in (
                "received",
                "processed",
                "published",
                "dropped",
                "stale",
                "bad",
                "imu_late",
                "prior_used",
                "publish_failed",
                "no_tf",
                "worker_cpu_s",
            )
        }
        for counts in self.more_counts:
            out.update(counts())
        lat = self.latencies.values()[:, 0] * 1e3
        if lat.size:
            out.update(
                latency_ms_median=round(float(np.median(lat)), 3),
                latency_ms_p99=round(float(np.percentile(lat, 99)), 3),
                latency_ms_max=round(float(lat.max()), 3),
            )
        stages = self.stages.values() * 1e3
        for i, name in enumerate(("wait", "compass", "publish")):
            if stages.size:
                out[f"{name}_ms_median"] = round(float(np.median(stages[:, i])), 3)
                out[f"{name}_ms_p99"] = round(float(np.percentile(stages[:, i], 99)), 3)
        cpu = self.cpu.values() * 1e3
        for i, name in enumerate(("compass", "fusion", "publish")):
            if cpu.size:
                out[f"{name}_cpu_ms_median"] = round(float(np.median(cpu[:, i])), 3)
                out[f"{name}_cpu_ms_p99"] = round(float(np.percentile(cpu[:, i], 99)), 3)
        out["process_cpu_s"] = round(time.process_time(), 3)
        out["thread_cpu_s"] = thread_cpu_seconds()
        return out


def scaled(image: np.ndarray, scale: float) -> np.ndarray:
    """``image`` resized by ``scale`` (area averaging; at least 1 pixel a side); as it is at 1."""
    if scale == 1.0:
        return image
    h, w = image.shape[:2]
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA)


def thread_cpu_seconds() -> dict[str, float]:
    """CPU time (s) of this process's threads so far, summed by thread name (Linux ``/proc``;
    empty elsewhere): where the node's CPU goes -- the compass worker, the DDS receive threads
    running the message callbacks, the main thread."""
    out: dict[str, float] = {}
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    python_names = {t.native_id: t.name for t in threading.enumerate()}
    try:
        tasks = list(Path("/proc/self/task").iterdir())
    except OSError:
        return out
    for task in tasks:
        try:
            stat = (task / "stat").read_text()
        except OSError:  # the thread ended meanwhile
            continue
        name = python_names.get(int(task.name), stat[stat.index("(") + 1 : stat.rindex(")")])
        fields = stat[stat.rindex(")") + 2 :].split()
        out[name] = round(out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick, 2)  # utime + stime
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


class CompassNode:
    """Frames in, :class:`NodeOutput` out, with the node's dropping, rate and flip rules."""

    def __init__(
        self,
        source: HeadingSource,
        params: NodeParams,
        camera_mount: CameraMount | None = None,
        clock: Callable[[], float] = time.monotonic,
        warn: Callable[[str], None] | None = None,
    ):
        self.source = source
        self.params = params
        self.clock = clock
        self.warn = warn or (lambda _m: None)
        self.stats = NodeStats()
        self.second_half = params.second_half
        self.camera: CameraModel | None = None
        self._mount = camera_mount
        self._info_key: tuple | None = None
        self._slot: Frame | None = None
        self._cond = threading.Condition()
        self._next_allowed = -math.inf
        self._bad_kinds: set[str] = set()
        self.fusion = OnlineFusion() if params.fusing else None
        self._imu: collections.deque[tuple[float, float]] = collections.deque(maxlen=10_000)
        self._imu_lock = threading.Lock()  # the IMU buffer and the fall count: listener vs worker thread
        #: with fusion, a transport may keep the IMU messages queued instead of calling :meth:`imu` for
        #: each (a DDS reader's own history): this takes the queued ones, called on the worker before
        #: each fix -- no callback per sample contends for the GIL while the compass works
        self.imu_queued: Callable[[], list[Any]] | None = None
        self._falls = 0
        self._pending_turn = 0.0
        self._prior: PositionPrior | None = None
        self._prior_lock = threading.Lock()
        #: with ``mount_from_tf``: /tf and /tf_static, a few seconds of history
        self.tf = _tf_buffer(params)
        #: called with each published output on the worker thread, after its messages went out; each
        #: must return at once (hand the output over to a thread of its own: :mod:`viscompass.ros.live_feed`)
        self.after_publish: list[Callable[[NodeOutput], None]] = []

    def configure(self, params: NodeParams) -> None:
        """Take ``params`` before the first frame (e.g. with the transport's own overrides, rclpy's
        ``--ros-args``): the second-half flag, and the heading filter and tf buffer they ask for
        (made, kept or dropped), as if the node had been made with them."""
        if params.fusing != (self.fusion is not None):
            self.fusion = OnlineFusion() if params.fusing else None
        if not params.mount_from_tf or self.tf is None or self.tf.max_gap != params.tf_max_gap:
            self.tf = _tf_buffer(params)
        self.params = params
        with self._imu_lock:  # no fix was made yet: the belief needs no turn
            self.second_half, self._pending_turn = bool(params.second_half), 0.0

    # ----------------------------------------------------------------- transport side
    def offer(self, msg: Any, received: float | None = None) -> None:
        """A new image message; replaces the one waiting (which counts as dropped)."""
        received = self.clock() if received is None else received
        try:
            stamp = stamp_to_ns(msg.header.stamp)
        except (AttributeError, TypeError, ValueError):
            stamp = 0
        with self._cond:
            self.stats.received += 1
            if self._slot is not None:
                self.stats.dropped += 1
            self._slot = Frame(msg, received, stamp)
            self._cond.notify_all()

    def set_camera_info(self, msg: Any) -> None:
        """Use the camera of a ``CameraInfo`` message (kept until one with other values comes)."""
        if not self.params.use_camera_info or self.source.relative:
            return
        key = (int(msg.width), int(msg.height), tuple(msg.k), tuple(msg.d), str(msg.distortion_model))
        if key == self._info_key:
            return
        try:
            self.camera = camera_from_info_msg(msg, self._mount, origin="camera_info message")
            self._info_key = key
        except ViscompassError as exc:
            self._report_bad("camera_info", f"camera_info ignored: {exc}")

    def imu(self, msg: Any) -> None:
        """A ``sensor_msgs/Imu`` message: its z rate is buffered for the heading filter."""
        try:
            stamp = stamp_to_ns(msg.header.stamp)
            rate = float(msg.angular_velocity.z)
        except (AttributeError, TypeError, ValueError) as exc:
            self._report_bad("imu", f"malformed IMU message ({type(exc).__name__})")
            return
        self._imu_sample(stamp, rate)

    def imu_cdr(self, data: bytes) -> None:
        """A serialised ``sensor_msgs/Imu`` (CDR, e.g. an rclpy ``raw`` subscription's): as
        :meth:`imu`, reading only the stamp and the z rate (:func:`.rosmsg.imu_rate_from_cdr`)."""
        try:
            stamp, rate = imu_rate_from_cdr(data)
        except (TypeError, ValueError, struct.error) as exc:
            self._report_bad("imu", f"malformed IMU message ({type(exc).__name__})")
            return
        self._imu_sample(stamp, rate)

    def _imu_sample(self, stamp_ns: int, rate: float) -> None:
        if not stamp_ns:
            self._report_bad("imu_unstamped", "an IMU message without a header stamp cannot be fused")
            return
        with self._imu_lock:
            self._imu.append((stamp_ns * 1e-9, rate))

    def position_prior(self, msg: Any) -> None:
        """A ``geometry_msgs/PoseWithCovarianceStamped`` from a localisation filter: kept as the
        position prior (:func:`viscompass.ros.rosmsg.position_prior_from_msg`)."""
        try:
            prior = position_prior_from_msg(msg)
        except ViscompassError as exc:
            self._report_bad(f"prior: {re.sub(r'[0-9]+', '#', str(exc))}", str(exc))
            return
        with self._prior_lock:
            self._prior = prior

    def _prior_for(self, stamp_ns: int) -> tuple[float, float, float] | None:
        """The prior for a frame stamped ``stamp_ns``, in the map's frame; ``None`` when there is
        none near that stamp (or the frame is unstamped)."""
        with self._prior_lock:
            prior = self._prior
        near = None if prior is None else prior.near(stamp_ns, self.params.max_prior_age)
        if near is not None and self.second_half:  # the estimate is in the output frame: turn it back
            return -near[0], -near[1], near[2]
        return near

    def fall(self) -> None:
        """The robot fell: the fused heading is unknown from the next frame on."""
        with self._imu_lock:
            self._falls += 1

    def _before_fix(self, fusion: OnlineFusion, t: float) -> None:
        """Feed the buffered IMU samples up to ``t`` (first those the transport queued,
        :attr:`imu_queued`), a pending second-half turn and a fall."""
        if self.imu_queued is not None:
            try:
                queued = self.imu_queued()
            except Exception as exc:  # noqa: BLE001 - a sample that does not deserialise must not stop the node
                self._report_bad("imu", f"malformed IMU message ({type(exc).__name__}: {exc})")
                queued = []
            for msg in queued:
                self.imu(msg)
        with self._imu_lock:
            samples = []
            while self._imu and self._imu[0][0] <= t:
                samples.append(self._imu.popleft())
            fell, self._falls = self._falls > 0, 0
            turn, self._pending_turn = self._pending_turn, 0.0
        if samples:
            fusion.gyro_samples([stamp for stamp, _ in samples], [rate for _, rate in samples])
        if turn:
            fusion.rotate(turn)
        if fell:
            fusion.fall(t)

    def set_second_half(self, flag: bool) -> None:
        flag = bool(flag)
        if flag != self.second_half and self.fusion is not None:
            with self._imu_lock:  # applied by the worker before the next fix
                self._pending_turn += math.pi  # the fixes turn by 180 degrees from now on: so does the belief
        self.second_half = flag

    def wake(self) -> None:
        """Let a waiting :meth:`take` return (e.g. at shutdown)."""
        with self._cond:
            self._cond.notify_all()

    # ----------------------------------------------------------------- worker side
    def take(self, timeout: float) -> Frame | None:
        """The newest fresh frame once the rate limit allows one; ``None`` after ``timeout``."""
        deadline = self.clock() + timeout
        with self._cond:
            while True:
                now = self.clock()
                if self._slot is not None and now >= self._next_allowed:
                    frame, self._slot = self._slot, None
                    if now - frame.received > self.params.max_age:
                        self.stats.stale += 1
                        continue
                    if self.params.max_rate > 0:  # keep the schedule (no drift) unless it fell behind a period
                        period = 1.0 / self.params.max_rate
                        late = now - self._next_allowed
                        self._next_allowed = (self._next_allowed if late < period else now) + period
                    return frame
                if now >= deadline:
                    return None
                wait = deadline - now
                if self._slot is not None:
                    wait = min(wait, self._next_allowed - now)
                self._cond.wait(max(wait, 1e-4))

    def process(self, frame: Frame) -> NodeOutput | None:
        """Decode and estimate one frame; ``None`` (counted as bad) when it cannot be used."""
        # the filter runs on header stamps, the IMU's clock: an unstamped frame is not fused
        fusion_t = frame.stamp_ns * 1e-9 if frame.stamp_ns else None
        mount = None
        if self.tf is not None:
            mount = self._mount_for(frame)
            if mount is None:
                return None
        try:
            image = scaled(image_from_msg(frame.msg), self.params.image_scale)
            t = frame.stamp_ns * 1e-9 if frame.stamp_ns else frame.received  # the camera's clock when it stamps
            prior = self._prior_for(frame.stamp_ns)
            step = frame_step(
                self.source,
                image,
                t=t,
                stamp_ns=frame.stamp_ns,
                frame_id=self.params.output_frame,
                camera=self.camera,
                prior=prior,
                flip=self.second_half,
                min_confidence=self.params.min_confidence,
                fusion=self.fusion,
                fusion_t=fusion_t,
                before_fix=self._before_fix,
                mount=mount,
            )
        except ViscompassError as exc:
            self._report_bad(re.sub(r"[0-9]+", "#", str(exc)), str(exc))
            return None
        except Exception as exc:  # noqa: BLE001 - a malformed message must never stop the node
            self._report_bad(type(exc).__name__, f"malformed image message ({type(exc).__name__}: {exc})")
            return None
        self.stats.processed += 1
        self.stats.prior_used += prior is not None
        if self.fusion is not None:
            self.stats.imu_late = self.fusion.late
            if fusion_t is None:
                self._report_bad("unstamped", "an image without a header stamp cannot be fused with the IMU")
        reading = step.reading
        assert reading is not None  # the frame had an image
        return NodeOutput(
            step.pose,
            reading.confidence,
            reading.p_opponent_half,
            frame.received,
            reading,
            step.belief,
            step.fused_pose,
            step.fusion_cpu,
            frame=frame,
            image=image,
        )

    def _mount_for(self, frame: Frame) -> CameraMount | None:
        """The frame's camera mount from tf (``base_frame`` <- its ``frame_id`` at its stamp);
        ``None`` (counted as ``no_tf``, warned once per kind) when it cannot be had."""
        assert self.tf is not None
        base = self.params.base_frame
        try:
            optical = str(frame.msg.header.frame_id)
        except AttributeError:
            optical = ""
        why = ""
        if not frame.stamp_ns or not optical:
            why = "an image without a header stamp and frame_id has no camera transform"
        else:
            try:
                mount = self.tf.mount(base, optical, frame.stamp_ns * 1e-9)
            except ViscompassError as exc:
                mount, why = None, f"{exc}; publish the camera's tf chain (robot_state_publisher) or set base_frame"
            if mount is not None:
                return mount
            why = why or (
                f"no tf {base} <- {optical} within tf_max_gap {self.params.tf_max_gap} s of the frame's stamp "
                "(stale or missing); check that /tf is published at the camera's rate and the clocks agree"
            )
        self.stats.no_tf += 1
        kind = "no_tf: " + re.sub(r"[0-9]+", "#", why.split(";")[0])
        if kind not in self._bad_kinds:
            self._bad_kinds.add(kind)
            self.warn(f"frame skipped: {why} (further frames like it are only counted)")
        return None

    def published(
        self,
        output: NodeOutput,
        taken: float | None = None,
        processed: float | None = None,
        cpu: tuple[float, float, float] | None = None,
    ) -> None:
        """Record that ``output`` went out now (for the latency figures); ``taken`` and
        ``processed`` are the clock when the worker took the frame and finished it, ``cpu`` the
        worker thread's CPU time (:func:`time.thread_time`) then and now."""
        now = self.clock()
        self.stats.published += 1
        self.stats.latencies.append(now - output.received)
        if taken is not None and processed is not None:
            self.stats.stages.append(taken - output.received, processed - taken, now - processed)
        if cpu is not None:
            c0, c1, c2 = cpu
            self.stats.cpu.append(c1 - c0 - output.fusion_cpu, output.fusion_cpu, c2 - c1)

    def _report_bad(self, kind: str, message: str) -> None:
        self.stats.bad += 1
        if kind not in self._bad_kinds:  # each kind of problem once, then only counted
            self._bad_kinds.add(kind)
            self.warn(f"{message} (skipped; further frames like it are only counted)")

    def spin(self, publish: Callable[[NodeOutput], None], stop: threading.Event, max_frames: int | None = None) -> None:
        """The worker loop: take, process, publish, until ``stop`` is set (or ``max_frames``)."""
        try:
            self._spin(publish, stop, max_frames)
        finally:
            self.stats.worker_cpu_s = round(time.thread_time(), 3)

    def _spin(self, publish: Callable[[NodeOutput], None], stop: threading.Event, max_frames: int | None) -> None:
        while not stop.is_set():
            frame = self.take(0.1)
            if frame is None:
                continue
            taken, cpu_taken = self.clock(), time.thread_time()
            output = self.process(frame)
            if output is not None:
                processed, cpu_processed = self.clock(), time.thread_time()
                try:
                    publish(output)
                except Exception as exc:  # noqa: BLE001 - a failed write (e.g. a DDS timeout) must not stop the node
                    self.stats.publish_failed += 1
                    self._report_bad("publish", f"publishing failed ({type(exc).__name__}: {exc})")
                else:
                    self.published(output, taken, processed, (cpu_taken, cpu_processed, time.thread_time()))
                    for hook in self.after_publish:
                        hook(output)
            if max_frames is not None and self.stats.processed + self.stats.bad + self.stats.no_tf >= max_frames:
                stop.set()


def _tf_buffer(params: NodeParams) -> TfBuffer | None:
    """The node's tf buffer with ``mount_from_tf`` (``tf_max_gap``, a few seconds of history)."""
    return TfBuffer(max_gap=params.tf_max_gap, history=10.0) if params.mount_from_tf else None


#: The most frames a recording captures (they are held in memory until the map is built).
MAX_CAPTURES = 5000


class Recorder:
    """Recording mode: frames are captured into a map when a trigger arrives.

    The heading is given (rad) or taken from tf (``heading_frame`` -> ``base_frame`` at the
    frame's stamp); a non-finite one is refused, and so is every frame beyond ``max_captures``.
    With ``mount_from_tf`` each capture keeps its camera's attitude (tf ``base_frame`` <- the
    image's ``frame_id`` at its stamp): it is mapped at the camera's heading (the base's plus the
    head's pan) with its own pitch and roll, and a frame without that transform is refused.
    With ``captures_dir`` every capture is also written there as a dataset folder (its PNG,
    ``index.csv`` rewritten atomically, ``camera.yaml`` once a camera is known), which
    ``viscompass map build`` reads: a crash before :meth:`build` makes the map loses nothing.
    """

    def __init__(
        self,
        params: NodeParams,
        camera: CameraModel | None,
        warn: Callable[[str], None] | None = None,
        hfov_deg: float | None = None,
        mount: CameraMount | None = None,
        max_captures: int = MAX_CAPTURES,
        captures_dir: Path | None = None,
    ):
        """``camera`` (e.g. ``--camera``) is replaced by ``camera_info`` messages; ``hfov_deg`` is
        the fallback without either, sized to the first captured frame."""
        self.params = params
        self.max_captures = max_captures
        self.captures_dir = captures_dir
        self._entries: list[DatasetEntry] = []
        self._camera_yaml: str | None = None
        self.camera = camera
        self.hfov_deg = hfov_deg
        self.mount = mount
        self.tf = TfBuffer(max_gap=0.5, history=30.0)  # live: a bounded history
        self.warn = warn or (lambda _m: None)
        self._latest: Frame | None = None
        self._lock = threading.Lock()
        self.captured: list[tuple[str, float, np.ndarray]] = []
        #: per capture, with ``mount_from_tf``: the camera's (pitch, roll), rad; ``captured`` then holds the camera's heading
        self.attitudes: list[tuple[float, float] | None] = []

    def offer(self, msg: Any, received: float | None = None) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        with self._lock:
            self._latest = Frame(msg, time.monotonic() if received is None else received, stamp)

    def set_camera_info(self, msg: Any) -> None:
        try:
            self.camera = camera_from_info_msg(msg, self.mount, origin="camera_info message")
        except ViscompassError as exc:
            self.warn(f"camera_info ignored: {exc}")

    def capture(self, heading: float | None = None) -> bool:
        """Capture the newest frame at ``heading`` (rad), or the tf heading when ``None``."""
        if heading is not None and not math.isfinite(heading):
            self.warn(f"frame not captured: the heading {heading} is not a finite angle")
            return False
        if len(self.captured) >= self.max_captures:
            self.warn(f"frame not captured: the recording holds the maximum of {self.max_captures} frames; press q to save")
            return False
        with self._lock:
            frame = self._latest
        if frame is None:
            self.warn("frame not captured: no image received yet; check the image topic")
            return False
        try:
            image = image_from_msg(frame.msg)
        except ViscompassError as exc:
            self.warn(f"frame not captured: {exc}")
            return False
        if heading is None:
            try:
                heading = self.tf.yaw(self.params.heading_frame, self.params.base_frame, frame.stamp_ns * 1e-9)
            except ViscompassError as exc:
                self.warn(f"frame not captured: {exc}")
                return False
            if heading is None:
                self.warn(
                    f"frame not captured: no tf {self.params.heading_frame} -> {self.params.base_frame} near the frame's stamp"
                )
                return False
            if not math.isfinite(heading):
                self.warn(
                    f"frame not captured: the tf heading {self.params.heading_frame} -> {self.params.base_frame} is not finite"
                )
                return False
        attitude = None
        if self.params.mount_from_tf:
            mount = self._mount(frame)
            if mount is None:
                return False
            heading, attitude = heading + mount.yaw, (mount.pitch, mount.roll)
        heading = float(heading) % (2.0 * math.pi)
        self.captured.append((f"capture_{len(self.captured):04d}", heading, image))
        self.attitudes.append(attitude)
        if self.captures_dir is not None:
            self._save_capture(self.captures_dir, *self.captured[-1])
        if len(self.captured) == self.max_captures:
            self.warn(f"{self.max_captures} frames captured, the maximum: further captures are refused; press q to save")
        return True

    def _mount(self, frame: Frame) -> CameraMount | None:
        """The captured frame's camera mount from tf (``None``, warned, when there is none)."""
        optical = str(getattr(frame.msg.header, "frame_id", ""))
        base = self.params.base_frame
        try:
            mount = self.tf.mount(base, optical, frame.stamp_ns * 1e-9, self.params.tf_max_gap) if optical else None
        except ViscompassError as exc:
            self.warn(f"frame not captured: {exc}")
            return None
        if mount is None:
            self.warn(
                f"frame not captured: no tf {base} <- {optical or '(the image has no frame_id)'} within "
                f"{self.params.tf_max_gap} s of the frame's stamp; the head's transform is needed with mount_from_tf"
            )
        return mount

    def _save_capture(self, root: Path, name: str, heading: float, image: np.ndarray) -> None:
        """Add the capture to the dataset folder ``root``; a failure leaves it in memory only (warned)."""
        try:
            ok, png = cv2.imencode(".png", image)
            if not ok:
                raise ViscompassError("it cannot be encoded as PNG")
            root.mkdir(parents=True, exist_ok=True)
            write_bytes_atomic(root / f"{name}.png", png.tobytes())
            attitude = self.attitudes[-1]
            pitch, roll = (None, None) if attitude is None else (math.degrees(attitude[0]), math.degrees(attitude[1]))
            self._entries.append(
                DatasetEntry(f"{name}.png", root / f"{name}.png", math.degrees(heading), pitch_deg=pitch, roll_deg=roll)
            )
            write_index(root, self._entries)
            camera = self._camera(self.captured[0][2])
            text = None if camera is None else camera_info_yaml(camera)
            if text is not None and text != self._camera_yaml:
                write_bytes_atomic(root / CAMERA_NAME, text.encode())
                self._camera_yaml = text
        except (OSError, ViscompassError) as exc:
            self.warn(f"{name} is kept in memory only: cannot write it to {root} ({exc})")

    def _camera(self, image: np.ndarray) -> CameraModel | None:
        """The camera of the map: ``camera``, else ``hfov_deg`` sized to ``image`` (the first capture)."""
        if self.camera is None and self.hfov_deg is not None:
            h, w = image.shape[:2]
            return CameraModel.from_fov(w, h, self.hfov_deg, self.mount)
        return self.camera

    def build(self) -> FeatureMap:
        """The map of the captured frames (refused without frames or camera)."""
        if not self.captured:
            raise ViscompassError("no frame was captured; nothing to save")
        bad = [name for name, h, _ in self.captured if not math.isfinite(h)]
        if bad:
            raise ViscompassError(f"{bad[0]} has a non-finite heading; the map would not load again, so it is not saved")
        camera = self._camera(self.captured[0][2])
        if camera is None:
            raise ViscompassError("no camera: publish camera_info, or give --camera YAML or --hfov DEG")
        views = [
            MapView(name, h, partial(np.asarray, img), attitude=a) for (name, h, img), a in zip(self.captured, self.attitudes)
        ]
        detector = create_detector(self.params.detector, self.params.features)
        return build_feature_map(views, detector, camera, source="viscompass ros-node --record")
