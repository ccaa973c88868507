"""``viscompass map build|append|merge``: feature map files from dataset folders and from other maps.

Each function writes its map file and returns a :class:`MapBuild`. An image that cannot be used
is reported through ``warn`` and listed in :attr:`MapBuild.skipped`. A map is finished before it
is written (:func:`~viscompass.absolute.landmarks.finished_map`: compaction unless ``compact`` is
false, landmarks of a multi-position map); a merged map drops the confidence calibration of its
parts, with a warning.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..absolute.feature_map import FeatureMap, build_feature_map
from ..absolute.landmarks import finished_map
from ..absolute.mapfile import load_map, save_map
from ..camera import CameraModel, CameraMount, camera_from_options
from ..errors import ViscompassError
from ..features import FeatureDetector, detector_from_spec
from ..images import read_mask
from ..progress import Progress
from .dataset import first_image_size, load_dataset, map_views

Progress = Progress

CALIBRATION_DROPPED = "the confidence calibration does not describe the new map and is dropped; rerun eval --calibrate"


@dataclass
class MapBuild:
    """The written map, where it went, the skipped images and the images added to a base map."""

    fmap: FeatureMap
    output: Path
    skipped: list[str] = field(default_factory=list)
    added_images: int = 0


def dataset_map(
    dataset_dir: Path,
    detector: FeatureDetector,
    *,
    camera_file: Path | None = None,
    hfov_deg: float | None = None,
    mount: CameraMount | None = None,
    default_camera: CameraModel | None = None,
    mask: Path | None = None,
    progress: Progress | None = None,
    warn: Callable[[str], None] | None = None,
) -> tuple[FeatureMap, list[str]]:
    """The (unfinished) map of the dataset folder ``dataset_dir`` and the files skipped.

    The camera is ``camera_file``, else ``hfov_deg`` (at the first image's size), else the
    folder's ``camera.yaml``, else ``default_camera``; ``mount`` applies to the first three.
    """

    dataset = load_dataset(dataset_dir)
    size = first_image_size(dataset) if hfov_deg is not None else None
    camera = camera_from_options(camera_file, hfov_deg, mount, fallback_yaml=dataset.camera_file, image_size=size)
    camera = camera or default_camera
    if camera is None:
        raise ViscompassError(
            f"no camera model for {dataset_dir}: add {dataset_dir}/camera.yaml, or pass --camera YAML or --hfov DEG"
        )
    mask_image = read_mask(mask) if mask else None
    views = map_views(dataset)
    skipped: list[str] = []

    def skip(file: str, reason: str) -> None:
        skipped.append(file)
        if warn is not None:
            warn(f"skipping {file}: {reason}")

    bar = iter(range(len(views)) if progress is None else progress(range(len(views)), "map images", len(views)))
    fmap = build_feature_map(
        views,
        detector,
        camera,
        mask=mask_image,
        source=str(Path(dataset_dir).resolve()),
        on_progress=lambda _f: next(bar, None),
        on_skip=skip,
    )
    return fmap, skipped


def build_map(
    dataset_dir: Path,
    output: Path,
    detector: FeatureDetector,
    *,
    camera_file: Path | None = None,
    hfov_deg: float | None = None,
    mount: CameraMount | None = None,
    mask: Path | None = None,
    compact: bool = True,
    progress: Progress | None = None,
    warn: Callable[[str], None] | None = None,
) -> MapBuild:
    """Build the map of ``dataset_dir`` with ``detector`` (camera as in :func:`dataset_map`) and write it to ``output``."""

    fmap, skipped = dataset_map(
        dataset_dir, detector, camera_file=camera_file, hfov_deg=hfov_deg, mount=mount, mask=mask, progress=progress, warn=warn
    )
    fmap = finished_map(fmap, compact=compact)
    save_map(fmap, output)
    return MapBuild(fmap, output, skipped, len(fmap.images))


def append_map(
    map_path: Path,
    dataset_dir: Path,
    *,
    output: Path | None = None,
    camera_file: Path | None = None,
    hfov_deg: float | None = None,
    mount: CameraMount | None = None,
    mask: Path | None = None,
    compact: bool = True,
    progress: Progress | None = None,
    warn: Callable[[str], None] | None = None,
) -> MapBuild:
    """Add the images of ``dataset_dir`` to the map ``map_path`` (with its detector; its first
    camera, with ``mount``, unless another is described) and write it to ``output`` (default: ``map_path``)."""

    base = load_map(map_path)
    default_camera = base.cameras[0] if mount is None else base.cameras[0].with_mount(mount)
    extra, skipped = dataset_map(
        dataset_dir,
        detector_from_spec(base.detector),
        camera_file=camera_file,
        hfov_deg=hfov_deg,
        mount=mount,
        default_camera=default_camera,
        mask=mask,
        progress=progress,
        warn=warn,
    )
    merged = finished_map(base.merged(extra), compact=compact)
    _warn_calibration_dropped(warn, base)
    out = output or map_path
    save_map(merged, out)
    return MapBuild(merged, out, skipped, len(extra.images))


def merge_maps(
    map_paths: Sequence[Path], output: Path, *, compact: bool = True, warn: Callable[[str], None] | None = None
) -> MapBuild:
    """Merge the maps ``map_paths`` (two or more, one detector) and write the result to ``output``."""

    if len(map_paths) < 2:
        raise ViscompassError("merge needs at least two maps")
    maps = [load_map(path) for path in map_paths]
    merged = maps[0]
    for fmap in maps[1:]:
        merged = merged.merged(fmap)
    _warn_calibration_dropped(warn, *maps)  # after merging: maps that cannot be merged get their error alone
    merged = finished_map(merged, compact=compact)
    save_map(merged, output)
    return MapBuild(merged, output, added_images=sum(len(m.images) for m in maps[1:]))


def _warn_calibration_dropped(warn: Callable[[str], None] | None, *maps: FeatureMap) -> None:
    if warn is not None and any(fmap.calibration for fmap in maps):
        warn(CALIBRATION_DROPPED)
