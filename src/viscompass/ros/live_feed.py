"""The node's live page and debug image, off the frame path.

:class:`LiveFeed` is called by the node's worker after each frame's messages went out
(:attr:`viscompass.ros.node.CompassNode.after_publish`): :meth:`LiveFeed.offer` only appends the
output to a short queue, which the feed's own thread empties every 50 ms: the worker neither
waits for it nor wakes it (a thread woken per frame would take the GIL from the worker). That
thread shows every output on the live page (:class:`viscompass.io.live_web.LiveView`, the
page of ``viscompass live --web``, which draws and encodes a frame only when a browser asks for
it) and draws the newest frame with its matched features and its heading
(:func:`viscompass.io.live_web.draw_view`) for the transport's debug image publisher, at most
``debug_image_rate`` times a second (a period from the end of one to the start of the next, so
a slow writer lowers the rate). Frames that come while it waits for its next slot are replaced
by newer ones (``skipped``); outputs that come while the thread is starved of CPU drop out of
the short queue (``dropped``). Both are counted, never waited for, and are in the node's
stats (:meth:`LiveFeed.counts`, ``ros-node --stats``).
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from ..io.live_web import LiveView, ViewFrame, draw_view, encode_jpeg
from .node import CompassNode, NodeOutput
from .params import NodeParams

#: Outputs waiting for the feed's thread, at most (each holds its frame's image).
QUEUE_LENGTH = 16
#: Seconds between the feed's looks at the queue (the page polls every 0.25 s).
POLL_S = 0.05
#: ``format`` of the debug image's ``CompressedImage``, as image_transport's ``compressed`` plugin writes a JPEG.
DEBUG_IMAGE_FORMAT = "bgr8; jpeg compressed bgr8"


@dataclass(frozen=True)
class DebugImage:
    """A debug image to publish: the JPEG and the input image's header stamp and ``frame_id``."""

    jpeg: bytes
    stamp_ns: int
    frame_id: str
    width: int
    height: int


def view_frame(output: NodeOutput, number: int) -> ViewFrame:
    """The live page's view of a node output (the published heading, in degrees; its time is the
    frame's stamp, or its receive time without one)."""
    r = output.reading
    frame = output.frame
    stamp = frame.stamp_ns if frame is not None and frame.stamp_ns else None
    answered = r.angle is not None
    return ViewFrame(
        frame=number,
        t=stamp / 1e9 if stamp is not None else output.received,
        heading_deg=math.degrees(r.angle) % 360.0 if r.angle is not None else None,
        std_deg=math.degrees(r.angle_std) if answered and math.isfinite(r.angle_std) else None,
        confidence=float(r.confidence),
        p_opponent_half=None if r.p_opponent_half is None else float(r.p_opponent_half),
        image=output.image,
        points=r.points,
        votes=r.votes,
        stamp_ns=stamp,
    )


def frame_id_of(output: NodeOutput) -> str:
    """The ``frame_id`` of the output's input image (empty without one)."""
    header = getattr(getattr(output.frame, "msg", None), "header", None)
    return str(getattr(header, "frame_id", "") or "")


class LiveFeed:
    """The live page and/or the debug image of a running node (see the module's docstring).

    Parameters
    ----------
    view
        The live page (started by the caller), or ``None``.
    publish_debug
        Publishes one :class:`DebugImage` (called on the feed's thread), or ``None``.
    rate_hz
        Debug images per second, at most.
    warn
        Told once when drawing or publishing a debug image fails (further failures are counted).
    """

    def __init__(
        self,
        view: LiveView | None,
        publish_debug: Callable[[DebugImage], None] | None,
        rate_hz: float = 10.0,
        warn: Callable[[str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.view = view
        self.publish_debug = publish_debug
        self.period = 1.0 / rate_hz
        self.warn = warn or (lambda _m: None)
        self.clock = clock
        self.offered = 0
        self.dropped = 0  # fell out of the queue before the feed's thread saw them
        self.skipped = 0  # replaced by a newer frame while waiting for the next debug image slot
        self.debug_published = 0
        self.failed = 0
        self._queue: collections.deque[NodeOutput] = collections.deque(maxlen=QUEUE_LENGTH)
        self._stop = threading.Event()
        self._next_debug = -math.inf
        self._thread = threading.Thread(target=self._run, name="compass-live-feed", daemon=True)

    def counts(self) -> dict[str, int]:
        """The feed's counts, as the node's stats name them: outputs offered to the feed and dropped
        from its queue; debug images skipped (replaced by a newer frame), published and failed."""
        return {
            "feed_offered": self.offered,
            "feed_dropped": self.dropped,
            "debug_image_skipped": self.skipped,
            "debug_image_published": self.debug_published,
            "debug_image_failed": self.failed,
        }

    def start(self) -> LiveFeed:
        self._thread.start()
        return self

    def offer(self, output: NodeOutput) -> None:
        """The node's hook: keep ``output`` for the feed's thread and return (never blocks, wakes
        no thread: the feed looks every :data:`POLL_S`, so the worker keeps the GIL)."""
        self.offered += 1
        if len(self._queue) == QUEUE_LENGTH:
            self.dropped += 1
        self._queue.append(output)  # thread-safe; the oldest falls out when full

    def close(self) -> None:
        """Stop the thread and the page (if any)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        if self.view is not None:
            self.view.close()

    def _run(self) -> None:
        pending: tuple[ViewFrame, str] | None = None  # the newest frame (and its frame_id) not yet published as a debug image
        number = 0
        while not self._stop.is_set():
            timeout = POLL_S if pending is None else min(POLL_S, max(0.0, self._next_debug - self.clock()))
            if self._stop.wait(timeout):
                break
            while self._queue:
                output = self._queue.popleft()
                view = view_frame(output, number)
                number += 1
                if self.view is not None:
                    self.view.show(view)
                if self.publish_debug is not None and view.image is not None:
                    self.skipped += pending is not None
                    pending = view, frame_id_of(output)
            if pending is not None and self.clock() >= self._next_debug:
                self._publish(*pending)
                pending = None
                self._next_debug = self.clock() + self.period  # from the end: a slow writer lowers the rate

    def _publish(self, view: ViewFrame, frame_id: str) -> None:
        assert self.publish_debug is not None and view.image is not None
        try:
            canvas = draw_view(view)
            height, width = canvas.shape[:2]
            self.publish_debug(DebugImage(encode_jpeg(canvas), view.stamp_ns or 0, frame_id, width, height))
        except Exception as exc:  # noqa: BLE001 - a debug image must never stop the feed (nor the node)
            self.failed += 1
            if self.failed == 1:
                self.warn(f"a debug image could not be published ({type(exc).__name__}: {exc}); further failures are counted")
        else:
            self.debug_published += 1


def start_live_feed(
    node: CompassNode,
    params: NodeParams,
    publish_debug: Callable[[DebugImage], None] | None,
    info: Callable[[str], None],
    warn: Callable[[str], None],
) -> LiveFeed | None:
    """The feed of ``params`` (``web_port``, ``debug_image``) hooked to ``node`` and started;
    ``None`` when both are off. ``publish_debug`` is the transport's publisher of the debug image
    (used with ``debug_image``); the page's address is told to ``info``."""
    if params.web_port < 0 and not params.debug_image:
        return None
    view = None
    if params.web_port >= 0:
        view = LiveView(params.web_port, params.web_host).start()
        where = "this computer only" if params.web_host in ("127.0.0.1", "localhost", "::1") else f"bound to {params.web_host}"
        info(f"live view: {view.url} ({where})")
    feed = LiveFeed(view, publish_debug if params.debug_image else None, params.debug_image_rate, warn).start()
    node.after_publish.append(feed.offer)
    node.stats.more_counts.append(feed.counts)
    return feed
