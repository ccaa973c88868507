"""Shared fixtures: real photographs and views rendered from them at known headings."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from viscompass.camera import CameraModel
from viscompass.data import DEFAULT_PANORAMA, data_path

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


def shared(*parts: str) -> Path:
    """A file of the project's shared real data set (``../shared/data``), or skip."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared data {path} is not available on this machine")
    return path


@pytest.fixture(scope="session")
def panorama() -> np.ndarray:
    """The shipped CC0 360-degree photograph (Blender courtyard, 1024x512)."""
    image = cv2.imread(str(data_path(DEFAULT_PANORAMA)))
    assert image is not None
    return image


@pytest.fixture(scope="session")
def small_camera() -> CameraModel:
    return CameraModel.from_fov(320, 240, 70.0)


def write_dataset(root: Path, images: list[np.ndarray], headings_deg: list[float], camera_yaml: str | None = None) -> Path:
    """Write a dataset folder (index.csv + PNGs [+ camera.yaml])."""
    root.mkdir(parents=True, exist_ok=True)
    lines = ["file,heading_deg"]
    for i, (image, heading) in enumerate(zip(images, headings_deg)):
        cv2.imwrite(str(root / f"{i:04d}.png"), image)
        lines.append(f"{i:04d}.png,{heading}")
    (root / "index.csv").write_text("\n".join(lines) + "\n")
    if camera_yaml is not None:
        (root / "camera.yaml").write_text(camera_yaml)
    return root


def camera_yaml(camera: CameraModel) -> str:
    """The camera as ROS camera_info YAML (the library's writer)."""
    from viscompass.synthetic.panorama.dataset import camera_info_yaml

    return camera_info_yaml(camera)


@pytest.fixture(scope="session")
def small_map_dataset(tmp_path_factory: pytest.TempPathFactory, panorama: np.ndarray, small_camera: CameraModel) -> Path:
    """A 16-view dataset folder (320x240) rendered from the shipped panorama, with camera.yaml."""
    from viscompass.synthetic.panorama.views import render_view

    headings = [22.5 * i for i in range(16)]
    images = [render_view(panorama, small_camera, math.radians(h)) for h in headings]
    return write_dataset(tmp_path_factory.mktemp("map16"), images, headings, camera_yaml(small_camera))
