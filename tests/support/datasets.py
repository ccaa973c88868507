"""Dataset folders for the tests: the shared real data, folders of rendered views, camera files."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from viscompass.camera import CameraModel

REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO.parent / "shared" / "data"


def shared(*parts: str) -> Path:
    """A file of the project's shared real data set (``../shared/data``), or skip."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared data {path} is not available on this machine")
    return path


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
