"""``viscompass demo``: the seed paper's evaluation on the built-in RoboCup hall, end to end.

:func:`run_demo` renders the hall (map from the centre of the field, test views on the whole field
grid with game conditions) into ``output/data`` (reused when rendered with the same settings),
builds a map per detector, evaluates it with calibrated confidence and writes the report to
``output/report``.
"""

from __future__ import annotations

import json
import math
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


@dataclass
class DemoRun:
    """The evaluated runs, the report folder and whether the rendered hall was reused."""

    runs: list[Run]
    report: Path
    reused: bool


def run_demo(
    output: Path,
    *,
    grid: tuple[int, int] = (10, 7),
    headings: int = 16,
    size: tuple[int, int] = (640, 480),
    hfov_deg: float = 70.0,
    pitch_deg: float = 0.0,
    detectors: Iterable[str] = ("orb", "sift"),
    seed: int = 0,
    progress: Progress | None = None,
    warn: Callable[[str], object] | None = None,
    info: Callable[[str], object] | None = None,
) -> DemoRun:
    """Render (or reuse) the hall in ``output/data``, evaluate ``detectors`` and write ``output/report``."""

    if headings < 2:
        raise ViscompassError("give at least 2 headings")
    progress = progress or (lambda items, _desc, _total: items)
    warn = warn or (lambda _m: None)
    width, height = size
    camera = CameraModel.from_fov(width, height, hfov_deg, CameraMount(pitch=math.radians(pitch_deg)))
    data = output / "data"
    stamp = {
        "grid": list(grid),
        "headings": headings,
        "size": [width, height],
        "hfov": hfov_deg,
        "pitch": pitch_deg,
        "seed": seed,
    }
    stamp_path = data / STAMP_NAME
    reused = stamp_path.is_file() and json.loads(stamp_path.read_text()) == stamp
    if reused:
        if info is not None:
            info(f"reusing the rendered hall in {data}")
    else:
        total = headings * (1 + grid[0] * grid[1])
        bar = iter(progress(range(total), "render hall", total))
        render_hall_dataset(data, camera, grid=grid, headings=headings, seed=seed, on_image=lambda: next(bar, None))
        write_bytes_atomic(stamp_path, json.dumps(stamp).encode())
    options = EvalOptions(detectors=tuple(dict.fromkeys(detectors)), calibrate=True)
    report = output / "report"
    runs, _ = evaluate(load_dataset(data / "map"), load_dataset(data / "test"), camera, camera, report, options, progress, warn)
    return DemoRun(runs, report, reused)
