"""The whole evaluation as one function, shared by ``viscompass eval`` and ``viscompass demo``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..absolute.mapfile import save_map
from ..camera import CameraModel, CameraMount, camera_from_options
from ..errors import ViscompassError
from ..io.dataset import Dataset, first_image_size, load_dataset
from ..progress import Progress
from ..synthetic.other_scenes import photo_files
from .distributed import open_executor, run_detector_on
from .out_of_map import calibrate_with_other_scenes, render_and_predict
from .report import summary_table, write_report
from .runner import Run, build_map, run_detector, save_calibrated_map, score_run, timing_ms


@dataclass(frozen=True)
class EvalOptions:
    detectors: tuple[str, ...] = ("orb", "sift")
    estimators: tuple[str, ...] = ("default", "seed")
    features: int = 1000
    threshold: float = 0.5
    window_deg: float = 45.0
    calibrate: bool = False
    arrow_heading_deg: float = 0.0
    field_size: tuple[float, float] | None = (9.0, 6.0)
    #: predict views of other scenes (``evaluation.out_of_map``): negatives for the calibration,
    #: and the out-of-map reliability of the report
    other_scenes: bool = True
    #: a folder of the user's images of other scenes (other fields, the venue's corridors):
    #: more negatives for the calibration (``eval --negatives DIR``); they must not show the mapped scene
    negatives: Path | None = None


@dataclass
class Evaluated:
    """What :func:`evaluate_runs` computed: the runs, the map per detector, the other scenes a map contains."""

    runs: list[Run]
    maps: dict[str, Any]
    explained: list[str]
    negative_images: int = 0  # the user's images of other scenes (``options.negatives``) that were used


def evaluate_runs(
    map_set: Dataset,
    test_set: Dataset,
    map_camera: CameraModel,
    test_camera: CameraModel,
    options: EvalOptions,
    progress: Progress,
    warn: Callable[[str], object],
    executor: Any = None,
) -> Evaluated:
    """The computation of ``viscompass eval`` without its files: a map per detector, the test set
    predicted, scored and (``options.calibrate``) calibrated with the other scenes' views as negatives.

    ``executor`` (from :func:`~viscompass.evaluation.distributed.open_executor`) predicts the test
    set in tasks of a few hundred images on Dask workers; the records are the same as in process.
    """
    done = Evaluated([], {}, [])
    photos = photo_files(options.negatives) if options.negatives is not None and options.other_scenes else []
    bad: set[Path] = set()

    def on_bad(path: Path, reason: str) -> None:
        if path not in bad:  # once, not once per detector
            bad.add(path)
            warn(f"negative image {path}: {reason}")

    for detector in options.detectors:
        fmap = build_map(map_set, detector, map_camera, options.features, lambda f, r: warn(f"map image {f}: {r}"))

        def on_skip(file: str, reason: str) -> None:
            warn(f"test image {file}: {reason}")

        if executor is None:
            det_runs = run_detector(fmap, test_set, options.estimators, test_camera, progress, on_skip)
        else:
            det_runs = run_detector_on(
                executor, fmap, test_set, options.estimators, test_camera, progress=progress, on_skip=on_skip
            )
        others = {}
        if options.other_scenes:
            others = render_and_predict(
                fmap, options.estimators, test_camera, done.explained.append, photos=photos, on_bad=on_bad
            )
        for run in det_runs:
            run.raw_scores = score_run(run, options.threshold, options.window_deg)
            run.other_scenes = others.get(run.estimator, [])
            if options.calibrate:
                try:
                    calibrate_with_other_scenes(run, run.other_scenes, options.window_deg)
                except ValueError as exc:  # too few or uniform confidences: keep the raw ones
                    warn(f"{detector}/{run.estimator}: not calibrated ({exc}); give a larger test set")
            run.scores = score_run(run, options.threshold, options.window_deg)
            run.timing_ms = timing_ms(run)
        done.maps[detector] = fmap
        done.runs.extend(det_runs)
    done.negative_images = len(photos) - len(bad)
    return done


def evaluate(
    map_set: Dataset,
    test_set: Dataset,
    map_camera: CameraModel,
    test_camera: CameraModel,
    out: Path,
    options: EvalOptions,
    progress: Progress,
    warn: Callable[[str], object],
    executor: Any = None,
) -> tuple[list[Run], dict[str, Path]]:
    """:func:`evaluate_runs`, then the maps (calibrated with ``options.calibrate``) and the report into ``out``."""
    done = evaluate_runs(map_set, test_set, map_camera, test_camera, options, progress, warn, executor)
    runs = done.runs
    maps: dict[str, Path] = {}
    out.mkdir(parents=True, exist_ok=True)
    for detector, fmap in done.maps.items():
        path = out / f"map_{detector}.vcmap"
        if options.calibrate:
            save_calibrated_map(fmap, [r for r in runs if r.detector == detector], path)
        else:
            save_map(fmap, path)
        maps[path.name] = path
    setup: dict[str, Any] = {
        "map_set": str(map_set.root),
        "test_set": str(test_set.root),
        "map_images": len(map_set),
        "test_images": len(test_set),
        "detectors": list(options.detectors),
        "estimators": list(options.estimators),
        "features": options.features,
        "threshold": options.threshold,
        "window_deg": options.window_deg,
        "calibrated": options.calibrate,
        "other_scene_views": max((len(run.other_scenes) for run in runs), default=0),
        "other_scenes_in_the_map": sorted(set(done.explained)),
        "negatives": None if options.negatives is None else str(options.negatives),
        "negative_images": done.negative_images,
        "camera": f"{test_camera.width}x{test_camera.height}, hfov {test_camera.hfov_deg:.1f} deg",
    }
    files = write_report(out, runs, setup, options.arrow_heading_deg, options.field_size)
    files.update(maps)
    return runs, files


def eval_cameras(
    map_set: Dataset, test_set: Dataset, camera: Path | None, hfov_deg: float | None, mount: CameraMount | None
) -> tuple[CameraModel, CameraModel]:
    """The map and test cameras as ``viscompass eval`` chooses them (see :func:`evaluate_folders`)."""
    image_size = first_image_size(map_set) if hfov_deg is not None else None
    map_camera = camera_from_options(camera, hfov_deg, mount, fallback_yaml=map_set.camera_file, image_size=image_size)
    if map_camera is None:
        raise ViscompassError(f"no camera model: add {map_set.root}/camera.yaml, or pass --camera YAML")
    if camera or hfov_deg:
        return map_camera, map_camera
    return map_camera, camera_from_options(None, None, mount, fallback_yaml=test_set.camera_file) or map_camera


@dataclass
class EvalRun:
    """The evaluated runs, the files written by name (the report, its data and the maps) and the number of warnings."""

    runs: list[Run]
    files: dict[str, Path]
    warnings: int


def evaluate_folders(
    map_dir: Path,
    test_dir: Path,
    out: Path,
    *,
    options: EvalOptions | None = None,
    camera: Path | None = None,
    hfov_deg: float | None = None,
    mount: CameraMount | None = None,
    progress: Progress | None = None,
    warn: Callable[[str], object] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
) -> EvalRun:
    """:func:`evaluate` over two dataset folders, with their cameras chosen as ``viscompass eval`` does.

    The map camera is ``camera`` (a ``camera_info`` YAML), else ``hfov_deg`` (sized to the map set's
    first image), else the map set's own ``camera.yaml``, with ``mount``. The test camera is the map
    camera when ``camera`` or ``hfov_deg`` is given, else the test set's own ``camera.yaml``, else
    the map camera.

    ``workers`` > 0 predicts on a local Dask cluster of that many processes, ``scheduler`` on the
    Dask cluster at that address; neither (the default) or ``workers=0`` runs in this process.
    """
    options = options or EvalOptions()
    progress = progress or (lambda items, _desc, _total: items)
    count = 0

    def counted(message: str) -> None:
        nonlocal count
        count += 1
        if warn is not None:
            warn(message)

    map_set = load_dataset(map_dir)
    test_set = load_dataset(test_dir)
    map_camera, test_camera = eval_cameras(map_set, test_set, camera, hfov_deg, mount)
    if not workers and scheduler is None:
        runs, files = evaluate(map_set, test_set, map_camera, test_camera, out, options, progress, counted)
    else:
        with open_executor(workers, scheduler) as executor:
            runs, files = evaluate(map_set, test_set, map_camera, test_camera, out, options, progress, counted, executor)
    return EvalRun(runs, files, count)


__all__ = ["EvalOptions", "EvalRun", "Evaluated", "evaluate", "evaluate_folders", "evaluate_runs", "summary_table"]
