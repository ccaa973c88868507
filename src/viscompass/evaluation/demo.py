"""``viscompass demo``: the seed paper's evaluation on the built-in RoboCup hall, end to end.

:func:`run_demo` renders the hall (map from the centre of the field, test views over the field
grid with game conditions) into ``output/data``, builds a map per detector, evaluates it with
calibrated confidence and writes the report to ``output/report`` (emptied of an earlier run's
files first). The rendered images are removed afterwards unless ``keep_images`` is set; kept
images are reused by a later run with the same settings.

The defaults are sized to finish in about 1-2 minutes on two loaded cores and to write under
100 MB: ORB only, 5 x 4 test positions (2.25 m x 2 m apart), 8 headings. The seed paper's scale
is ``grid=(10, 7), headings=16, detectors=("orb", "sift")`` (about 1140 views, 550 MB, 10 minutes).
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from ..atomic import write_bytes_atomic
from ..camera import CameraModel, CameraMount
from ..errors import ViscompassError
from ..io.dataset import load_dataset
from ..progress import Progress
from ..synthetic.hall.scene import render_hall_dataset
from .protocol import EvalOptions, evaluate
from .runner import Run

STAMP_NAME = "demo.json"
#: The demo's defaults (the CLI's too): a quick run, ORB only.
DEMO_GRID = (5, 4)
DEMO_HEADINGS = 8
DEMO_DETECTORS = ("orb",)
#: Bytes per pixel of a rendered view as PNG (measured on the hall: about 0.48 MB per 640 x 480 test view).
PNG_BYTES_PER_PIXEL = 1.6
#: The files an evaluation writes into its report folder; a rerun removes them first.
REPORT_PATTERNS = ("*.png", "predictions_*.csv", "metrics.json", "report.html", "map_*.vcmap")


@dataclass
class DemoRun:
    """The evaluated runs, the report folder and whether the rendered hall was reused."""

    runs: list[Run]
    report: Path
    reused: bool


def demo_views(grid: tuple[int, int], headings: int) -> int:
    """The number of views the demo renders: the map's ``headings`` and ``headings`` per grid position."""
    return headings * (1 + grid[0] * grid[1])


def demo_megabytes(grid: tuple[int, int], headings: int, size: tuple[int, int]) -> float:
    """An estimate of the rendered images' size on disk, in MB."""
    return demo_views(grid, headings) * size[0] * size[1] * PNG_BYTES_PER_PIXEL / 1e6


def clean_report(report: Path) -> int:
    """Remove an earlier evaluation's files from ``report`` (only the names it writes); returns how many."""
    removed = 0
    for pattern in REPORT_PATTERNS:
        for path in report.glob(pattern):
            if path.is_file():
                path.unlink()
                removed += 1
    return removed


def run_demo(
    output: Path,
    *,
    grid: tuple[int, int] = DEMO_GRID,
    headings: int = DEMO_HEADINGS,
    size: tuple[int, int] = (640, 480),
    hfov_deg: float = 70.0,
    pitch_deg: float = 0.0,
    detectors: Iterable[str] = DEMO_DETECTORS,
    seed: int = 0,
    keep_images: bool = False,
    progress: Progress | None = None,
    warn: Callable[[str], object] | None = None,
    info: Callable[[str], object] | None = None,
) -> DemoRun:
    """Render (or reuse) the hall in ``output/data``, evaluate ``detectors`` and write ``output/report``.

    Without ``keep_images`` the rendered images are removed when the report is written.
    """

    if headings < 2:
        raise ViscompassError("give at least 2 headings")
    progress = progress or (lambda items, _desc, _total: items)
    warn = warn or (lambda _m: None)
    say = info or (lambda _m: None)
    width, height = size
    camera = CameraModel.from_fov(width, height, hfov_deg, CameraMount(pitch=math.radians(pitch_deg)))
    data = output / "data"
    stamp = {"grid": list(grid), "headings": headings, "size": [width, height], "hfov": hfov_deg, "pitch": pitch_deg}
    stamp["seed"] = seed
    stamp_path = data / STAMP_NAME
    reused = stamp_path.is_file() and json.loads(stamp_path.read_text()) == stamp
    if reused:
        say(f"reusing the rendered hall in {data}")
    else:
        total = demo_views(grid, headings)
        after = "kept for a rerun" if keep_images else "removed afterwards; --keep-images keeps them for a rerun"
        say(f"rendering {total} views into {data} (about {demo_megabytes(grid, headings, size):.0f} MB, {after})")
        stamp_path.unlink(missing_ok=True)
        bar = iter(progress(range(total), "render hall", total))
        render_hall_dataset(data, camera, grid=grid, headings=headings, seed=seed, on_image=lambda: next(bar, None))
        write_bytes_atomic(stamp_path, json.dumps(stamp).encode())
    options = EvalOptions(detectors=tuple(dict.fromkeys(detectors)), calibrate=True)
    report = output / "report"
    if clean_report(report):
        say(f"removed the previous run's files from {report}")
    try:
        map_set, test_set = load_dataset(data / "map"), load_dataset(data / "test")
        runs, _ = evaluate(map_set, test_set, camera, camera, report, options, progress, warn)
    finally:
        if not keep_images:
            shutil.rmtree(data, ignore_errors=True)
    return DemoRun(runs, report, reused)
