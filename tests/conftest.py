"""Shared fixtures: real photographs and views rendered from them at known headings."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.support.cli import build_map_file
from tests.support.datasets import camera_yaml, write_dataset
from viscompass.camera import CameraModel
from viscompass.data import DEFAULT_PANORAMA, data_path


@pytest.fixture(scope="session")
def panorama() -> np.ndarray:
    """The shipped CC0 360-degree photograph (Blender courtyard, 1024x512)."""
    image = cv2.imread(str(data_path(DEFAULT_PANORAMA)))
    assert image is not None
    return image


@pytest.fixture(scope="session")
def small_camera() -> CameraModel:
    return CameraModel.from_fov(320, 240, 70.0)


@pytest.fixture(scope="session")
def small_map_dataset(tmp_path_factory: pytest.TempPathFactory, panorama: np.ndarray, small_camera: CameraModel) -> Path:
    """A 16-view dataset folder (320x240) rendered from the shipped panorama, with camera.yaml."""
    from viscompass.synthetic.panorama import render_view

    headings = [22.5 * i for i in range(16)]
    images = [render_view(panorama, small_camera, math.radians(h)) for h in headings]
    return write_dataset(tmp_path_factory.mktemp("map16"), images, headings, camera_yaml(small_camera))


@pytest.fixture(scope="session")
def orb_map_file(tmp_path_factory: pytest.TempPathFactory, small_map_dataset: Path) -> Path:
    """The 16-view dataset built into an ORB map file by ``viscompass map build``."""
    return build_map_file(small_map_dataset, tmp_path_factory.mktemp("maps") / "orb.vcmap", "orb")


@pytest.fixture(scope="session")
def dask_cluster(tmp_path_factory: pytest.TempPathFactory):
    """A ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 for the whole session:
    (address, worker processes). Started when a test first asks for it."""
    pytest.importorskip("distributed")
    from tests.support.cluster import running_cluster

    with running_cluster(tmp_path_factory.mktemp("dask")) as found:
        yield found
