"""Dataset folders rendered from a 360-degree photograph: a map set and a test set.

The map set holds views at evenly spaced headings from the panorama's standpoint (undisturbed,
as a careful recording before a game); the test set holds views at random headings with the
disturbances of a game (tilt, light, blur, noise). Both follow ``docs/conventions.md``, with a
``camera.yaml`` in ROS ``camera_info`` layout, so ``map build`` and ``predict`` read them as
they are.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from ...atomic import write_bytes_atomic
from ...camera import CameraModel, camera_info_yaml
from ...data import DEFAULT_PANORAMA, data_path
from ...errors import ViscompassError
from ...images import read_image
from ...io.dataset import CAMERA_NAME, DatasetEntry, write_index
from ...progress import Progress
from .views import random_jitter, render_view


def _write_set(root: Path, camera: CameraModel, items: list[tuple[str, float, NDArray[np.uint8]]]) -> None:
    root.mkdir(parents=True, exist_ok=True)
    entries = []
    for name, heading_deg, image in items:
        ok, png = cv2.imencode(".png", image)
        if not ok:  # pragma: no cover
            raise RuntimeError(f"cannot encode {name}")
        write_bytes_atomic(root / name, png.tobytes())
        entries.append(DatasetEntry(name, root / name, heading_deg))
    write_index(root, entries)
    write_bytes_atomic(root / CAMERA_NAME, camera_info_yaml(camera).encode())


def render_panorama_dataset(
    panorama: NDArray[np.uint8],
    out: str | Path,
    camera: CameraModel,
    *,
    map_headings: int = 16,
    test_views: int = 24,
    seed: int = 0,
    on_image: Callable[[], object] | None = None,
) -> tuple[Path, Path]:
    """Write ``out/map`` and ``out/test``; returns both folders."""
    out = Path(out)
    step = 360.0 / map_headings
    map_items = []
    for i in range(map_headings):
        heading = step * i
        map_items.append((f"map_{i:03d}.png", heading, render_view(panorama, camera, math.radians(heading))))
        if on_image:
            on_image()
    rng = np.random.default_rng(seed)
    test_items = []
    for i in range(test_views):
        heading = float(rng.uniform(0.0, 360.0))
        image = render_view(panorama, camera, math.radians(heading), random_jitter(rng), rng)
        test_items.append((f"test_{i:03d}.png", round(heading, 4), image))
        if on_image:
            on_image()
    _write_set(out / "map", camera, map_items)
    _write_set(out / "test", camera, test_items)
    return out / "map", out / "test"


@dataclass(frozen=True)
class PanoramaSets:
    """The folders written and the number of views in each."""

    map_dir: Path
    test_dir: Path
    map_views: int
    test_views: int


def render_panorama_sets(
    out: str | Path,
    *,
    panorama: Path | None = None,
    map_headings: int = 16,
    test_views: int = 24,
    size: tuple[int, int] = (640, 480),
    hfov_deg: float = 70.0,
    seed: int = 0,
    progress: Progress | None = None,
) -> PanoramaSets:
    """Read ``panorama`` (an equirectangular photo; default: the shipped CC0 courtyard) and write
    ``out/map`` and ``out/test`` (see :func:`render_panorama_dataset`) with a pinhole camera of
    ``size`` and ``hfov_deg``."""
    if map_headings < 2 or test_views < 0:
        raise ViscompassError("give at least 2 map headings and a non-negative number of test views")
    image = read_image(panorama or data_path(DEFAULT_PANORAMA))
    camera = CameraModel.from_fov(size[0], size[1], hfov_deg)
    total = map_headings + test_views
    bar = iter(range(total)) if progress is None else iter(progress(range(total), "render", total))
    map_dir, test_dir = render_panorama_dataset(
        image, out, camera, map_headings=map_headings, test_views=test_views, seed=seed, on_image=lambda: next(bar, None)
    )
    return PanoramaSets(map_dir, test_dir, map_headings, test_views)
