"""``viscompass.io.live_web``: the live page on 127.0.0.1, fetched by a bounded client and rendered
in headless Chromium (the screenshot shows the dial with its needle)."""

from __future__ import annotations

import json
import math
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest

from tests.support.browser import screenshot
from viscompass.absolute import AbsoluteCompass, load_map
from viscompass.errors import ViscompassError
from viscompass.io.live import LiveRow
from viscompass.io.live_web import LiveView, ViewFrame, draw_view
from viscompass.synthetic.panorama import render_view

TIMEOUT_S = 5.0
MAX_REQUESTS = 20


@pytest.fixture(scope="module")
def rows(orb_map_file, panorama, small_camera):
    compass = AbsoluteCompass(load_map(orb_map_file))
    out = []
    for k, heading in enumerate((40.0, 50.0, 60.0)):
        frame = render_view(panorama, small_camera, math.radians(heading))
        out.append(LiveRow(k, 0.5 * k, compass.predict(frame), frame))
    return out


@pytest.fixture
def view():
    with LiveView(port=0) as live:
        yield live
    assert live.requests <= MAX_REQUESTS  # the client stayed bounded


def fetch(view, path):
    with urllib.request.urlopen(view.url + path, timeout=TIMEOUT_S) as response:
        return response.status, response.headers["Content-Type"], response.read()


def test_the_page_the_state_and_the_frame(view, rows):
    assert view.url.startswith("http://127.0.0.1:")
    assert json.loads(fetch(view, "state.json")[2]) is None  # before the first frame
    for row in rows:
        view.update(row)
    status, kind, page = fetch(view, "")
    assert status == 200 and kind.startswith("text/html") and b'id="dial"' in page
    state = json.loads(fetch(view, "state.json")[2])
    assert state["frame"] == 2 and abs(state["heading_deg"] - 60.0) < 3.0 and state["confidence"] > 0.5
    assert 0 < state["std_deg"] < 10 and [h["t"] for h in state["history"]] == [0.0, 0.5, 1.0]
    status, kind, jpeg = fetch(view, "frame.jpg?n=2")
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert kind == "image/jpeg" and image.shape == rows[0].image.shape
    with pytest.raises(urllib.error.HTTPError) as missing:
        fetch(view, "../etc/passwd")
    assert missing.value.code == 404


def test_history_keeps_the_last_minute(rows):
    live = LiveView(port=0, history_s=60.0)  # not started: no port is served
    try:
        for t in (0.0, 30.0, 61.0, 90.0):
            live.update(LiveRow(int(t), t, rows[0].prediction, None))
        state = live.state()
        assert state is not None and [h["t"] for h in state["history"]] == [30.0, 61.0, 90.0]
    finally:
        live.close()


def test_chromium_shows_the_dial_with_its_needle(view, rows, tmp_path):
    for row in rows:
        view.update(row)
    shot = cv2.imread(str(screenshot(view.url, tmp_path / "live.png", 1200, 700, wait_ms=3000)))
    assert shot.shape[:2] == (700, 1200)
    b, g, r = (shot[..., i].astype(int) for i in range(3))
    needle = (r > 180) & (g < 80) & (b < 80)  # the dial's red needle (#d62728)
    assert needle.sum() > 200, "no needle in the screenshot"
    ys, xs = np.nonzero(needle)
    # the page starts with a vertical needle (0 deg); at 60 deg its script has turned it to a diagonal
    assert np.ptp(xs) > 20 and np.ptp(ys) > 10


def test_frames_are_encoded_only_when_asked_for_once_each(view, rows):
    for row in rows:
        view.update(row)
    assert view.encoded == 0  # nothing drawn for frames nobody fetched
    first = fetch(view, "frame.jpg")[2]
    assert fetch(view, "frame.jpg")[2] == first and view.encoded == 1


def test_a_view_without_field_side_or_std_is_valid_json_and_drawn(rows):
    image = rows[0].image
    relative = ViewFrame(4, 2.0, 370.0, float("inf"), 0.6, None, image, stamp_ns=2_000_000_000)
    live = LiveView(port=0)
    try:
        live.show(relative)
        state = json.loads(json.dumps(live.state(), allow_nan=False))  # what a browser can parse
    finally:
        live.close()
    assert state["heading_deg"] == pytest.approx(10.0) and state["std_deg"] is None and state["p_opponent_half"] is None
    assert state["stamp_ns"] == 2_000_000_000 and state["history"][0]["p_opponent_half"] is None
    canvas = draw_view(relative)
    assert canvas.shape == image.shape and not np.array_equal(canvas, image)  # the dial and the text band


def test_a_port_in_use_is_a_user_error_naming_the_fix():
    with LiveView(port=0) as taken:
        port = int(taken.url.rsplit(":", 1)[1].strip("/"))
        with pytest.raises(ViscompassError, match=f"cannot serve the live page on 127.0.0.1:{port}.*another port"):
            LiveView(port=port)
