"""Inputs of the sweep tests: a small test set, a short UAV sequence and a spec over them."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tests.support.datasets import write_dataset
from tests.support.images import nadir_view
from viscompass.camera import CameraModel
from viscompass.data import DEFAULT_AERIAL, data_path

#: Columns of results.csv that are measured (they vary between runs).
TIMING = {"detect_ms", "match_ms", "estimate_ms", "fps", "map_s", "predict_s", "cell_s"}


def write_test_set(root: Path, panorama: np.ndarray, camera: CameraModel, count: int = 6) -> Path:
    """``count`` views of the panorama at headings off the map's 22.5-degree grid."""
    from viscompass.synthetic.panorama import render_view

    headings = [(37.0 * i + 5.0) % 360.0 for i in range(count)]
    return write_dataset(root, [render_view(panorama, camera, math.radians(h)) for h in headings], headings)


def write_sequence(root: Path, frames: int = 10) -> Path:
    """A short downward sequence of the shipped aerial photo (160x120) and its ``truth.csv``."""
    photo = cv2.imread(str(data_path(DEFAULT_AERIAL)))
    (root / "frames").mkdir(parents=True)
    lines = ["frame,t,yaw_deg"]
    for k in range(frames):
        yaw = 2.0 * k
        cv2.imwrite(str(root / "frames" / f"{k:05d}.png"), nadir_view(photo, yaw, dx=1.0 * k, size=(320, 240)))
        lines.append(f"{k},{k / 30:.6f},{yaw:.6f}")
    (root / "truth.csv").write_text("\n".join(lines) + "\n")
    return root


#: The default grid of :func:`write_spec`: 4 eval cells (2 feature counts x 2 ratios).
GRID = "  detector: orb\n  features: [200, 400]\n  ratio: [0.7, 0.8]\n"


def write_spec(
    path: Path, map_set: Path, test_set: Path, sequence: Path | None = None, extra: str = "", grid: str = GRID
) -> Path:
    """A spec of the eval cells of ``grid`` (default :data:`GRID`) in chunks of 3 images [+ 2 track cells]."""
    text = f"""datasets:
  - name: pano
    map_set: {map_set}
    test_set: {test_set}
grid:
{grid}chunk_frames: 3
"""
    if sequence is not None:
        text += f"""sequences:
  - name: uav
    input: {sequence / "frames"}
    truth: {sequence / "truth.csv"}
track:
  method: [pl, phase]
"""
    path.write_text(text + extra)
    return path


def results(path: Path, timing: bool = False) -> list[dict[str, str]]:
    """The rows of a results.csv, without the measured columns unless ``timing``."""
    with open(path, newline="") as handle:
        return [{k: v for k, v in row.items() if timing or k not in TIMING} for row in csv.DictReader(handle)]


def eval_alone(map_set: Path, test_set: Path, options: Any, executor: Any = None) -> Any:
    """What ``viscompass eval`` computes (maps, predictions, scores, calibration) without its files."""
    from viscompass.evaluation.protocol import eval_cameras, evaluate_runs
    from viscompass.io.dataset import load_dataset

    maps, tests = load_dataset(map_set), load_dataset(test_set)
    map_camera, test_camera = eval_cameras(maps, tests, None, None, None)
    return evaluate_runs(maps, tests, map_camera, test_camera, options, lambda items, _d, _t: items, lambda _m: None, executor)
