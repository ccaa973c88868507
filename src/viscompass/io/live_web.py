"""A local live view of the compass in a browser: ``viscompass live --web [PORT]``.

:class:`LiveView` serves, on ``127.0.0.1`` by default, one page that shows the current frame
with its matched features, the heading on a dial with its uncertainty (a wedge of +-2 standard
deviations), and the confidence and P(facing the opponent half) over the last minute. The page
polls ``/state.json`` and ``/frame.jpg``; nothing else is served. The server runs in a daemon
thread and stops with :meth:`LiveView.close`.
"""

from __future__ import annotations

import json
import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import ViscompassError
from ..images import draw_text_box
from .live import LiveRow

#: The port of ``live --web`` without a number.
DEFAULT_WEB_PORT = 8765
#: Seconds of confidence and field side history the page plots.
HISTORY_S = 60.0
#: JPEG quality of the page's frame and the node's debug image.
JPEG_QUALITY = 80

PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>viscompass live</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body { font-family: system-ui, sans-serif; margin: 1em; color: #222; background: #fafafa; }
main { display: flex; flex-wrap: wrap; gap: 1em; align-items: flex-start; }
section { background: #fff; border: 1px solid #ddd; border-radius: 6px; padding: 0.6em; }
#frame { max-width: 640px; width: 100%; display: block; }
#readout { font-size: 1.1em; margin: 0.3em 0; }
.legend span { margin-right: 1em; }
</style></head><body>
<h1>viscompass live</h1>
<main>
<section><img id="frame" alt="the current frame with its matched features" src="frame.jpg">
<div class="legend">circles: matched features, filled where they agree with the answer</div></section>
<section><svg id="dial" width="260" height="260" viewBox="-130 -130 260 260" role="img" aria-label="heading dial">
<circle r="110" fill="#fff" stroke="#333" stroke-width="2"/>
<text x="0" y="-92" text-anchor="middle" font-size="13">0° opponent goal</text>
<text x="-100" y="5" text-anchor="start" font-size="13">90°</text>
<text x="0" y="104" text-anchor="middle" font-size="13">180°</text>
<text x="100" y="5" text-anchor="end" font-size="13">270°</text>
<path id="wedge" fill="#1f77b4" fill-opacity="0.25" d=""/>
<line id="needle" x1="0" y1="0" x2="0" y2="-85" stroke="#d62728" stroke-width="5" stroke-linecap="round"/>
<circle r="6" fill="#333"/></svg>
<div id="readout">waiting for the first frame</div>
<div class="legend"><span style="color:#d62728">needle: heading</span>
<span style="color:#1f77b4">wedge: ±2 std</span></div></section>
<section><svg id="history" width="420" height="200" viewBox="0 0 420 200" role="img" aria-label="the last minute">
<rect x="30" y="10" width="380" height="160" fill="#fff" stroke="#ccc"/>
<text x="26" y="16" text-anchor="end" font-size="11">1</text><text x="26" y="172" text-anchor="end" font-size="11">0</text>
<text x="220" y="192" text-anchor="middle" font-size="11">the last minute (s)</text>
<polyline id="conf" fill="none" stroke="#2ca02c" stroke-width="2" points=""/>
<polyline id="side" fill="none" stroke="#9467bd" stroke-width="2" points=""/></svg>
<div class="legend"><span style="color:#2ca02c">confidence</span>
<span style="color:#9467bd">P(facing the opponent half)</span></div></section>
</main>
<script>
const deg = Math.PI / 180;
function point(a, r) { return [(-Math.sin(a * deg) * r).toFixed(1), (-Math.cos(a * deg) * r).toFixed(1)]; }
function draw(s) {
  document.getElementById('frame').src = 'frame.jpg?n=' + s.frame;
  const out = document.getElementById('readout');
  if (s.heading_deg === null) { out.textContent = 'frame ' + s.frame + ': no answer'; }
  else {
    out.textContent = 'heading ' + s.heading_deg.toFixed(1) + '° ± ' + (s.std_deg === null ? '?' : s.std_deg.toFixed(1))
      + '°, confidence ' + s.confidence.toFixed(2)
      + (s.p_opponent_half === null ? '' : ', P(opponent half) ' + s.p_opponent_half.toFixed(2));
    const [x, y] = point(s.heading_deg, 85);
    const needle = document.getElementById('needle');
    needle.setAttribute('x2', x); needle.setAttribute('y2', y);
    const w = Math.min(2 * (s.std_deg === null ? 90 : s.std_deg), 179);
    const [ax, ay] = point(s.heading_deg - w, 100), [bx, by] = point(s.heading_deg + w, 100);
    document.getElementById('wedge').setAttribute('d',
      `M0,0 L${ax},${ay} A100,100 0 ${w > 90 ? 1 : 0} 0 ${bx},${by} Z`);
  }
  const t1 = s.t, plot = (key) => s.history.filter(h => h[key] !== null)
    .map(h => (30 + 380 * (1 - (t1 - h.t) / 60)).toFixed(1) + ',' + (170 - 160 * h[key]).toFixed(1)).join(' ');
  document.getElementById('conf').setAttribute('points', plot('confidence'));
  document.getElementById('side').setAttribute('points', plot('p_opponent_half'));
}
async function poll() {
  try { const r = await fetch('state.json', {cache: 'no-store'}); if (r.ok) { const s = await r.json(); if (s) draw(s); } }
  catch (e) {}
  setTimeout(poll, 250);
}
poll();
</script></body></html>
"""


@dataclass(frozen=True)
class ViewFrame:
    """One frame as the live page (and the node's debug image) shows it.

    heading_deg : the answer (degrees, counter-clockwise from the field's +x axis), ``None`` without one.
    std_deg : its standard deviation (degrees); the dial's wedge is +-2 of them.
    p_opponent_half : P(facing the opponent half); ``None`` for a relative compass.
    points, votes : the matched features (pixels, (M, 2)) and the heading each votes for (rad).
    stamp_ns : the frame's header stamp, where it has one (the ROS node's frames).
    """

    frame: int
    t: float
    heading_deg: float | None
    std_deg: float | None
    confidence: float
    p_opponent_half: float | None
    image: NDArray[np.uint8] | None = field(default=None, repr=False, compare=False)
    points: NDArray[np.float32] | None = field(default=None, repr=False, compare=False)
    votes: NDArray[np.float64] | None = field(default=None, repr=False, compare=False)
    stamp_ns: int | None = None

    @classmethod
    def of_row(cls, row: LiveRow) -> ViewFrame:
        """The view of a ``live`` row (a failed frame: no answer, confidence 0)."""
        p = row.prediction
        if p is None:
            return cls(row.frame, row.t, None, None, 0.0, 0.5, row.image)
        answered = p.heading_deg is not None
        return cls(
            row.frame,
            row.t,
            p.heading_deg,
            math.degrees(p.estimate.heading_std) if answered else None,
            float(p.confidence),
            float(p.estimate.p_opponent_half),
            row.image,
            p.points,
            p.votes,
        )

    def state(self) -> dict[str, Any]:
        """The fields of ``/state.json`` (without the history)."""
        out: dict[str, Any] = {
            "frame": self.frame,
            "t": self.t,
            "heading_deg": None if self.heading_deg is None else float(self.heading_deg) % 360.0,
            "std_deg": self.std_deg if self.heading_deg is not None and _finite(self.std_deg) else None,
            "confidence": float(self.confidence),
            "p_opponent_half": self.p_opponent_half,
        }
        if self.stamp_ns is not None:
            out["stamp_ns"] = int(self.stamp_ns)
        return out


def _finite(value: float | None) -> bool:
    return value is not None and math.isfinite(value)


def draw_matches(image: NDArray[np.uint8], row: LiveRow) -> NDArray[np.uint8]:
    """A BGR copy of ``image`` with the prediction's matched features (filled: within 5 degrees of the answer)."""
    return draw_view(replace(ViewFrame.of_row(row), image=image), text=False)


def _offsets(inside: Callable[[NDArray[np.float64]], NDArray[np.bool_]]) -> NDArray[np.intp]:
    dy, dx = np.mgrid[-6:7, -6:7]
    keep = inside(np.hypot(dx, dy))
    return np.stack([dx[keep], dy[keep]], axis=1).astype(np.intp)


#: Pixel offsets of a matched feature's mark (radius 5): filled where it agrees with the answer, a ring where not.
_DISK = _offsets(lambda r: r <= 5.2)
_RING = _offsets(lambda r: (r >= 4.5) & (r <= 5.5))
MARK_BGR = (40, 200, 255)


def _stamp(canvas: NDArray[np.uint8], centres: NDArray[np.intp], offsets: NDArray[np.intp]) -> None:
    """Paint ``offsets`` around each of ``centres`` (x, y) in :data:`MARK_BGR`, clipped to the canvas
    (one array operation for all marks, where one ``cv2.circle`` per feature would hold the GIL 300 times)."""
    if not len(centres):
        return
    pix = (centres[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
    h, w = canvas.shape[:2]
    pix = pix[(pix[:, 0] >= 0) & (pix[:, 0] < w) & (pix[:, 1] >= 0) & (pix[:, 1] < h)]
    canvas[pix[:, 1], pix[:, 0]] = MARK_BGR


def draw_view(view: ViewFrame, text: bool = True) -> NDArray[np.uint8]:
    """A BGR copy of the view's image with its matched features (filled: within 5 degrees of the
    answer) and, with ``text``, a small dial with the heading needle at the top right and a text
    band (heading, std, confidence, field side) at the top left. Needs ``view.image``."""
    assert view.image is not None
    image = view.image
    canvas = np.asarray(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image[..., :3].copy(), np.uint8)
    heading = None if view.heading_deg is None else math.radians(view.heading_deg)
    if view.points is not None and view.votes is not None and len(view.points):
        votes = np.asarray(view.votes, np.float64)
        off = np.full(votes.shape, np.inf) if heading is None else np.abs((votes - heading + math.pi) % (2 * math.pi) - math.pi)
        centres = np.rint(np.asarray(view.points, np.float64)).astype(np.intp).reshape(-1, 2)
        agrees = off < math.radians(5)
        _stamp(canvas, centres[agrees], _DISK)
        _stamp(canvas, centres[~agrees], _RING)
    if not text:
        return np.asarray(canvas, dtype=np.uint8)
    h, w = canvas.shape[:2]
    r = max(12, min(h, w) // 10)
    centre = (w - r - 6, r + 6)
    cv2.circle(canvas, centre, r, (255, 255, 255), -1, cv2.LINE_AA)
    cv2.circle(canvas, centre, r, (60, 60, 60), 1, cv2.LINE_AA)
    if heading is not None:  # as on the page's dial: 0 up (the opponent goal), counter-clockwise
        tip = (int(round(centre[0] - math.sin(heading) * (r - 3))), int(round(centre[1] - math.cos(heading) * (r - 3))))
        cv2.line(canvas, centre, tip, (40, 39, 214), max(2, r // 8), cv2.LINE_AA)
    if heading is None:
        line = f"frame {view.frame}: no answer"
    else:
        line = f"heading {math.degrees(heading) % 360.0:5.1f} deg"
        if view.std_deg is not None and math.isfinite(view.std_deg):
            line += f" +- {view.std_deg:.1f}"
        line += f"  conf {view.confidence:.2f}"
        if view.p_opponent_half is not None:
            line += f"  P(opp) {view.p_opponent_half:.2f}"
    return np.asarray(draw_text_box(canvas, [line], scale=max(0.35, min(0.6, w / 1100))), dtype=np.uint8)


def encode_jpeg(image: NDArray[np.uint8], quality: int = JPEG_QUALITY) -> bytes:
    """``image`` as JPEG bytes (raises ``ViscompassError`` when OpenCV cannot encode it)."""
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ViscompassError(f"cannot encode a {image.shape} image as JPEG")
    return bytes(data.tobytes())


class LiveView:
    """The live page's state and its HTTP server (see the module's docstring).

    :meth:`show` (or :meth:`update`) only stores the frame: it is drawn and encoded when
    ``/frame.jpg`` asks for it, once per frame, in the server's thread, so a caller's frame loop
    never waits for a JPEG nobody looks at.

    Parameters
    ----------
    port : int
        TCP port; 0 picks a free one (see :attr:`url`).
    host : str
        The address to bind, ``127.0.0.1`` (this computer only) unless asked otherwise.
    history_s : float
        Seconds of history the page plots.
    """

    def __init__(self, port: int = DEFAULT_WEB_PORT, host: str = "127.0.0.1", history_s: float = HISTORY_S) -> None:
        self.history_s = history_s
        self._lock = threading.Lock()
        self._render_lock = threading.Lock()
        self._state: dict[str, Any] | None = None
        self._view: ViewFrame | None = None  # the newest frame with an image, drawn on request
        self._jpeg = b""
        self._jpeg_of: ViewFrame | None = None
        self._history: deque[dict[str, Any]] = deque()
        self.requests = 0
        self.encoded = 0  # frames drawn and encoded for /frame.jpg
        try:
            self._server = ThreadingHTTPServer((host, port), self._handler())
        except OSError as exc:
            raise ViscompassError(
                f"cannot serve the live page on {host}:{port} ({exc.strerror or exc}); pick another port (0: a free one)"
            ) from None
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, name="viscompass-live-web", daemon=True)

    @property
    def url(self) -> str:
        """The page's address."""
        host, port = self._server.server_address[:2]
        return f"http://{host!s}:{port}/"

    def start(self) -> LiveView:
        """Serve in a daemon thread; returns the view."""
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving and release the port."""
        if self._thread.is_alive():
            self._server.shutdown()
        self._server.server_close()

    def __enter__(self) -> LiveView:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def update(self, row: LiveRow) -> None:
        """Show ``row`` (its frame with the matched features, when it carries one) on the page."""
        self.show(ViewFrame.of_row(row))

    def show(self, view: ViewFrame) -> None:
        """Show ``view`` on the page: its answer now, its image (when it has one) when asked for."""
        state = view.state()
        with self._lock:
            self._history.append({"t": view.t, "confidence": state["confidence"], "p_opponent_half": view.p_opponent_half})
            while self._history and self._history[0]["t"] < view.t - self.history_s:
                self._history.popleft()
            state["history"] = list(self._history)
            self._state = state
            if view.image is not None:
                self._view = view

    def state(self) -> dict[str, Any] | None:
        """What ``/state.json`` serves: the newest frame's answer and the history (``None`` before the first)."""
        with self._lock:
            return None if self._state is None else dict(self._state)

    def frame_jpeg(self) -> bytes:
        """The newest frame with its matched features as JPEG (drawn once per frame; empty before the first)."""
        with self._render_lock:
            with self._lock:
                view = self._view
            if view is not None and view is not self._jpeg_of:
                self._jpeg = encode_jpeg(draw_view(view, text=False))
                self._jpeg_of = view
                self.encoded += 1
            return self._jpeg

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        view = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 - the http.server name
                view.requests += 1
                path = self.path.split("?", 1)[0]
                if path in ("/", "/index.html"):
                    self._send(200, "text/html; charset=utf-8", PAGE.encode())
                elif path == "/state.json":
                    self._send(200, "application/json", json.dumps(view.state()).encode())
                elif path == "/frame.jpg" and (body := view.frame_jpeg()):
                    self._send(200, "image/jpeg", body)
                else:
                    self._send(404, "text/plain", b"not found\n")

            def _send(self, code: int, kind: str, body: bytes) -> None:
                self.send_response(code)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - quiet: no line per request
                return

        return Handler
