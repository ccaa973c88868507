"""Headless Chromium for the tests that check how a page renders (the report, the README's picture).

:func:`chromium` finds the browser or skips the test saying how to install it (``.ci/run``
installs it with apt). :func:`screenshot` and :func:`layout` load a local file only, with no
network, bounded in time.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html import unescape
from pathlib import Path

import pytest

NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--hide-scrollbars", "--no-first-run")
TIMEOUT_S = 60

#: Injected after the page's body: writes the page size and every image's box as JSON into the DOM.
PROBE = """<script>
window.addEventListener('load', () => {
  const root = document.documentElement;
  const images = [...document.images].map(i => {
    const r = i.getBoundingClientRect();
    return {alt: i.alt, left: r.left, right: r.right, width: r.width, natural: i.naturalWidth, complete: i.complete};
  });
  const out = document.createElement('pre');
  out.id = 'layout-probe';
  out.textContent = JSON.stringify({width: root.clientWidth, height: root.scrollHeight, scroll_width: root.scrollWidth, images});
  document.body.appendChild(out);
});
</script>"""


def chromium() -> str:
    """The path of a headless-capable Chromium, or skip the test (saying why)."""
    for name in NAMES:
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("headless Chromium is not installed (apt-get install chromium; .ci/run installs it)")


def _run(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([chromium(), *FLAGS, *args], capture_output=True, text=True, timeout=TIMEOUT_S, check=False)


def screenshot(page: Path | str, out: Path, width: int, height: int, wait_ms: int = 0) -> Path:
    """A ``width`` x ``height`` PNG screenshot of the local file ``page`` or a ``http://127.0.0.1`` URL,
    after ``wait_ms`` of the page's own scripts (virtual time)."""
    target = page if isinstance(page, str) else page.resolve().as_uri()
    assert target.startswith(("file://", "http://127.0.0.1:")), target
    wait = [f"--virtual-time-budget={wait_ms}"] if wait_ms else []
    proc = _run([f"--window-size={width},{height}", *wait, f"--screenshot={out}", target])
    assert out.is_file(), proc.stderr[-2000:]
    return out


def layout(page: Path, width: int, work: Path) -> dict:
    """The rendered page's width, height and image boxes at a ``width`` px wide window (a probe script
    is injected into a copy of the page; the page itself is not changed)."""
    probe = work / f"probe-{page.name}"
    probe.write_text(page.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"), encoding="utf-8")
    proc = _run([f"--window-size={width},1000", "--virtual-time-budget=5000", "--dump-dom", probe.resolve().as_uri()])
    found = re.search(r'<pre id="layout-probe">(.*?)</pre>', proc.stdout, re.S)
    assert found, proc.stderr[-2000:]
    return json.loads(unescape(found.group(1)))
