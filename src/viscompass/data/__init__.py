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

#: Default nadir aerial photo of ``viscompass dataset render-uav``: ``(file under data/, metres
#: per pixel)``, e.g. ``("aerial/xyz.jpg", 0.16)``; ``None`` until a licence-clean one ships,
#: and then ``--photo`` is required.
DEFAULT_AERIAL: tuple[str, float] | None = None
