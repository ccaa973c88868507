"""Data shipped with the package (see ``SOURCES.md`` in this folder)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def data_path(name: str) -> Path:
    """Path of a shipped data file."""
    path = Path(str(resources.files(__package__).joinpath(name)))
    if not path.is_file():  # pragma: no cover - packaging error
        raise FileNotFoundError(f"viscompass data file {name} is missing; reinstall viscompass")
    return path


DEFAULT_PANORAMA = "panoramas/blender-courtyard.jpg"
#: The nadir aerial photo ``viscompass dataset render-uav`` renders from, and its metres per pixel.
DEFAULT_AERIAL = "aerial/neon-yellowstone-road.jpg"
DEFAULT_AERIAL_GSD = 0.10
