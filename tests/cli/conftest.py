"""Fixtures of the command-line tests: maps built by the CLI, query images, bad images, a video."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.support.cli import BETWEEN, CAMERA, QUERY_HEADINGS, build_map_file
from tests.support.datasets import write_dataset
from viscompass.cli import main
from viscompass.synthetic.panorama import render_view


@pytest.fixture(scope="session")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("bad_input")


@pytest.fixture(scope="session")
def queries(work: Path, panorama: np.ndarray) -> dict[float, Path]:
    """Good 320x240 query images at headings between the map's views."""
    folder = work / "queries"
    folder.mkdir()
    out = {}
    for heading in QUERY_HEADINGS:
        path = folder / f"q{int(heading):03d}.png"
        cv2.imwrite(str(path), render_view(panorama, CAMERA, math.radians(heading)))
        out[heading] = path
    return out


@pytest.fixture(scope="session")
def orb_map(orb_map_file: Path) -> Path:
    """The 16-view dataset built with ``viscompass map build --detector orb`` (default features)."""
    return orb_map_file


@pytest.fixture(scope="session")
def akaze_map(work: Path, small_map_dataset: Path) -> Path:
    return build_map_file(small_map_dataset, work / "akaze.vcmap", "akaze")


@pytest.fixture(scope="session")
def bad_images(work: Path) -> dict[str, Path]:
    """Image files that cannot be used, by kind."""
    folder = work / "bad_images"
    folder.mkdir()
    rng = np.random.default_rng(0)
    paths = {
        "garbage": folder / "garbage.png",
        "empty": folder / "empty.png",
        "one_pixel": folder / "one_pixel.png",
        "black": folder / "black.png",
        "int32": folder / "int32.tif",
        "tiny": folder / "tiny.png",
    }
    paths["garbage"].write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    paths["empty"].write_bytes(b"")
    assert cv2.imwrite(str(paths["one_pixel"]), np.full((1, 1, 3), 128, np.uint8))
    assert cv2.imwrite(str(paths["black"]), np.zeros((240, 320, 3), np.uint8))
    int32 = rng.integers(0, 1_000_000, (240, 320), dtype=np.int32)
    assert cv2.imwrite(str(paths["int32"]), int32)
    check = cv2.imread(str(paths["int32"]), cv2.IMREAD_UNCHANGED)
    assert check is not None and check.dtype == np.int32  # the file really holds int32 pixels
    tiny = np.zeros((6, 8, 3), np.uint8)
    tiny[::2, ::2] = 255  # 8x6: the camera's 4:3 aspect ratio, but below the 16-pixel minimum
    assert cv2.imwrite(str(paths["tiny"]), tiny)
    return paths


@pytest.fixture(scope="session")
def built_map(tmp_path_factory, small_map_dataset):
    out = tmp_path_factory.mktemp("maps") / "orb.vcmap"
    assert main(["-q", "map", "build", str(small_map_dataset), "-o", str(out), "--features", "400"]) == 0
    return out


@pytest.fixture(scope="session")
def between_dataset(tmp_path_factory, panorama, small_camera):
    images = [render_view(panorama, small_camera, math.radians(h)) for h in BETWEEN]
    return write_dataset(tmp_path_factory.mktemp("test"), images, BETWEEN)


@pytest.fixture(scope="session")
def video(tmp_path_factory, panorama, small_camera):
    path = tmp_path_factory.mktemp("video") / "walk.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (320, 240))
    assert writer.isOpened()
    for h in (30.0, 120.0, 250.0, 300.0):
        writer.write(render_view(panorama, small_camera, math.radians(h)))
    writer.release()
    return path
