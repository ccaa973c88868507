"""``viscompass predict``: image files and dataset folders against a map, as prediction rows.

An input that cannot be used gives an empty row; with ``debug_dir`` each prediction's matched
features are drawn into a PNG (a picture that cannot be written leaves the prediction standing).
Ctrl-C raises :class:`PredictInterrupted`, which carries the rows finished before it (on a
cluster: the rows of the tasks finished, in input order).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..absolute.compass import AbsoluteCompass, CompassSettings, Prediction
from ..absolute.feature_map import FeatureMap
from ..atomic import write_bytes_atomic
from ..camera import CameraModel
from ..errors import ViscompassError
from ..images import read_image
from ..io.dataset import INDEX_NAME, load_dataset
from ..io.predictions import PredictionRow
from ..progress import Progress, no_progress
from .debug_images import draw_prediction
from .distributed import DEFAULT_CHUNK_FRAMES, chunks, completed, open_executor


@dataclass(frozen=True)
class PredictInput:
    label: str  # the 'file' column
    path: Path
    camera_file: Path | None = None  # the dataset folder's camera.yaml
    attitude: tuple[float, float] | None = None  # (pitch, roll) rad: the folder's columns, or the caller's


@dataclass
class PredictRun:
    rows: list[PredictionRow] = field(default_factory=list)
    failed: int = 0  # inputs that gave an empty row
    debug_failed: int = 0  # debug images that could not be written


class PredictInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`predict_inputs`; ``run`` holds the rows finished before it."""

    def __init__(self, run: PredictRun):
        super().__init__()
        self.run = run


def collect_inputs(items: list[str], attitude: tuple[float, float] | None = None) -> list[PredictInput]:
    """Image files as given; dataset folders expanded in their index.csv order (their rows'
    ``file`` prefixed by the folder when several inputs are given, so that labels stay unique).
    A missing image file is kept: it is reported as a bad item when read. ``attitude``
    (``(pitch, roll)``, rad) is the image files' camera attitude; a folder's rows give their own
    (``pitch_deg,roll_deg`` columns), and rows without them keep the compass's mount."""
    out: list[PredictInput] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            if not (path / INDEX_NAME).is_file():
                raise ViscompassError(f"{path} is a folder without {INDEX_NAME}; give image files or a dataset folder")
            dataset = load_dataset(path, require_heading=False)
            prefix = "" if len(items) == 1 else f"{item.rstrip('/')}/"
            out.extend(PredictInput(prefix + e.file, e.path, dataset.camera_file, e.attitude) for e in dataset.entries)
        else:
            out.append(PredictInput(item, path, attitude=attitude))
    return out


def to_row(label: str, prediction: Prediction) -> PredictionRow:
    est = prediction.estimate
    position = prediction.position
    return PredictionRow(
        file=label,
        heading_deg=prediction.heading_deg,
        confidence=est.confidence,
        matches=est.matches,
        heading_std_deg=math.degrees(est.heading_std) if est.heading is not None else None,
        p_opponent_half=est.p_opponent_half,
        estimator=est.estimator,
        x=None if position is None else position[0],
        y=None if position is None else position[1],
        position_sigma=prediction.position_sigma,
    )


def predict_inputs(
    compass: AbsoluteCompass,
    inputs: list[PredictInput],
    *,
    position: tuple[float, float, float] | None = None,
    folder_cameras: bool = True,
    debug_dir: Path | None = None,
    progress: Progress | None = None,
    warn: Callable[[str], None] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    chunk_frames: int = DEFAULT_CHUNK_FRAMES,
) -> PredictRun:
    """Predict every input; with ``folder_cameras`` a dataset folder's ``camera.yaml`` is its
    images' camera (else the compass's).

    ``workers`` > 0 predicts on a local Dask cluster of that many processes, ``scheduler`` on the
    Dask cluster at that address, in tasks of ``chunk_frames`` inputs (the map sent to each worker
    once); the rows are the same as in this process. Debug images are drawn in this process only.
    """
    warn = warn or (lambda _m: None)
    if workers or scheduler is not None:
        if debug_dir:
            raise ViscompassError("--debug-dir draws in this process; drop --workers/--scheduler to write debug images")
        return _predict_on_cluster(
            compass, inputs, position, folder_cameras, progress or no_progress, warn, workers, scheduler, chunk_frames
        )
    cameras: dict[Path, CameraModel] = {}
    if debug_dir:
        debug_dir.mkdir(parents=True, exist_ok=True)
    run = PredictRun()
    used_names: set[str] = set()
    try:
        for item in inputs if progress is None else progress(inputs, "predict", len(inputs)):
            try:
                image = read_image(item.path)
                camera = None
                if item.camera_file is not None and folder_cameras:
                    if item.camera_file not in cameras:
                        cameras[item.camera_file] = CameraModel.from_camera_info(item.camera_file, compass.camera.mount)
                    camera = cameras[item.camera_file]
                prediction = compass.predict(image, camera, position, item.attitude)
            except ViscompassError as exc:
                warn(f"{item.label}: {exc}")
                run.rows.append(PredictionRow.failed(item.label))
                run.failed += 1
                continue
            run.rows.append(to_row(item.label, prediction))
            if debug_dir:
                run.debug_failed += not _debug_image(
                    compass, image, prediction, debug_dir / f"{_unique_name(item.label, used_names)}.png", item.label, warn
                )
    except KeyboardInterrupt as exc:
        raise PredictInterrupted(run) from exc
    return run


def predict_task(
    parts: tuple[FeatureMap, CompassSettings, CameraModel | None, Any],
    inputs: list[PredictInput],
    position: tuple[float, float, float] | None,
    folder_cameras: bool,
) -> tuple[PredictRun, list[str]]:
    """A task: :func:`predict_inputs` on a slice of the inputs with the compass rebuilt from its
    parts (its descriptor index does not travel); returns the run and its warnings."""
    fmap, settings, camera, mask = parts
    warnings: list[str] = []
    run = predict_inputs(
        AbsoluteCompass(fmap, settings, camera=camera, mask=mask),
        inputs,
        position=position,
        folder_cameras=folder_cameras,
        warn=warnings.append,
    )
    return run, warnings


def _predict_on_cluster(
    compass: AbsoluteCompass,
    inputs: list[PredictInput],
    position: tuple[float, float, float] | None,
    folder_cameras: bool,
    progress: Progress,
    warn: Callable[[str], None],
    workers: int | None,
    scheduler: str | None,
    chunk_frames: int,
) -> PredictRun:
    parts = chunks(inputs, chunk_frames)
    results: list[Any] = [None] * len(parts)
    stopped = False
    try:
        with open_executor(workers, scheduler) as executor:
            shared = executor.scatter((compass.map, compass.settings, compass.camera, compass.mask), broadcast=False)
            tasks = [executor.submit(predict_task, shared, list(p), position, folder_cameras, pure=False) for p in parts]
            index = {task.key: i for i, task in enumerate(tasks)}

            def frames() -> Any:
                for task in completed(executor, tasks):
                    results[index[task.key]] = task.result()
                    yield from range(len(parts[index[task.key]]))

            try:
                for _ in progress(frames(), "predict", len(inputs)):
                    pass
            except KeyboardInterrupt:
                stopped = True
                raise
    except BaseException as exc:
        if not stopped:
            raise
        # Ctrl-C: the rows of the tasks finished so far (in input order), whatever closing the cluster raised
        raise PredictInterrupted(_merged(results, warn)) from exc
    return _merged(results, warn)


def _merged(results: list[Any], warn: Callable[[str], None]) -> PredictRun:
    """The tasks' runs (``None``: not finished) as one run in input order, their warnings passed on."""
    run = PredictRun()
    for result in results:
        if result is None:
            continue
        part, messages = result
        run.rows.extend(part.rows)
        run.failed += part.failed
        for message in messages:
            warn(message)
    return run


def _debug_image(
    compass: AbsoluteCompass, image: Any, prediction: Prediction, path: Path, label: str, warn: Callable[[str], None]
) -> bool:
    """Write the prediction's picture; ``False`` (reported) when it cannot be written."""
    import cv2

    ok, png = cv2.imencode(".png", draw_prediction(image, prediction, compass.settings.inlier_window))
    try:
        if not ok:
            raise ViscompassError("the debug image cannot be encoded")
        write_bytes_atomic(path, png.tobytes())
    except ViscompassError as exc:  # the prediction stands; only its picture is missing
        warn(f"{label}: no debug image ({exc})")
        return False
    return True


def _unique_name(label: str, used: set[str]) -> str:
    stem = Path(label).stem
    name, k = stem, 1
    while name in used:
        k += 1
        name = f"{stem}_{k}"
    used.add(name)
    return name
