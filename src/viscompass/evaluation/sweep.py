"""``viscompass sweep``: a grid of settings over dataset pairs and UAV sequences, on Dask.

Each absolute cell runs the code of ``viscompass eval`` for one detector and estimator (map
building, :func:`~viscompass.evaluation.runner.run_detector`, the views of other scenes,
scoring, calibration with those views as negatives, the same ``metrics.json``); each relative
cell runs ``viscompass track`` and ``eval-track``. The work is split into tasks: one per map
(dataset, detector, feature count), shared by all cells that use it, one per slice of
``chunk_frames`` test images, one per cell's other-scene views (shared by the cells with the same
map and compass settings), one per sequence. Results go to
``DIR/cells/<id>/`` as each cell finishes (atomically), so a killed sweep loses nothing finished
and a rerun computes only the missing cells; ``DIR/results.csv`` (and ``results.parquet`` with
pyarrow) holds one row per cell, ``DIR/report.html`` the trade-off plots.

Every number of a row is the same whatever the number of workers, except the timings
(:data:`TIMING_COLUMNS`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

from ..absolute.compass import CompassSettings
from ..atomic import write_bytes_atomic
from ..errors import ViscompassError
from ..io.dataset import Dataset, load_dataset
from ..io.predictions import save_rows
from ..io.sequences import FrameSequence
from ..io.track_run import track_sequence
from ..io.yaw_csv import read_yaw_csv, save_track
from ..progress import Progress, no_progress
from .distributed import chunks, completed, open_executor, predict_chunk
from .out_of_map import calibrate_with_other_scenes, render_and_predict
from .protocol import eval_cameras
from .report import metrics_dict
from .runner import Record, Run, build_map, score_run, timing_ms
from .sweep_report import write_sweep_report
from .sweep_spec import EVAL_SETTINGS, TRACK_SETTINGS, Cell, SweepSpec, identify_cells, read_spec
from .track_metrics import compare, track_metrics

RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
CELLS_DIR = "cells"
#: Columns measured, not computed: they vary from run to run.
TIMING_COLUMNS = ("detect_ms", "match_ms", "estimate_ms", "fps", "map_s", "predict_s", "cell_s")
EVAL_COLUMNS = (
    "n", "tp_share", "fp_share", "roc_auc", "answered", "median_error_deg", "p90_error_deg", "within_10", "within_45",
    "field_side_accuracy", "field_side_brier", "pose_share", "median_position_error_m",
)  # fmt: skip
TRACK_COLUMNS = ("frames", "mean_abs_deg", "rms_deg", "max_abs_deg", "drift_deg_per_min", "lost_frames")
COLUMNS = (
    ("cell", "kind", "source", *EVAL_SETTINGS, *TRACK_SETTINGS) + EVAL_COLUMNS + TRACK_COLUMNS + TIMING_COLUMNS + ("status",)
)


@dataclass
class SweepRun:
    """What a sweep did: the result rows in spec order, the ids computed now, reused, failed (id -> reason)."""

    rows: list[dict[str, Any]]
    computed: list[str] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)


# ------------------------------------------------------------------ tasks (run on the workers)
def map_task(map_set: Dataset, detector: str, features: int, camera: Any) -> tuple[Any, list[tuple[str, str]], float]:
    """Build a map: (map, skipped map images, seconds)."""
    skipped: list[tuple[str, str]] = []
    t0 = time.perf_counter()
    fmap = build_map(map_set, detector, camera, features, lambda f, r: skipped.append((f, r)))
    return fmap, skipped, time.perf_counter() - t0


def chunk_task(built: tuple[Any, Any, float], test: Dataset, estimator: str, camera: Any, settings: CompassSettings) -> Any:
    """Predict a slice of a test set with a built map: (records, skipped images, seconds)."""
    t0 = time.perf_counter()
    (records,), skipped = predict_chunk(built[0], test, (estimator,), camera, settings)
    return records, skipped, time.perf_counter() - t0


def others_task(built: tuple[Any, Any, float], estimator: str, camera: Any, settings: CompassSettings) -> Any:
    """Predict the views of other scenes with a built map, as ``eval`` does for its calibration
    negatives and its out-of-map reliability: (records, other scenes the map contains, seconds)."""
    t0 = time.perf_counter()
    dropped: list[str] = []
    records = render_and_predict(built[0], (estimator,), camera, dropped.append, settings=settings)[estimator]
    return records, dropped, time.perf_counter() - t0


def track_task(source: Path, method: str, fps: float | None) -> tuple[Any, list[str], float, float]:
    """Track a sequence: (rows, bad frames, tracking seconds, task seconds)."""
    t0 = time.perf_counter()
    run = track_sequence(source, method=method, fps=fps)
    return run.rows, run.bad, run.elapsed_s, time.perf_counter() - t0


# ------------------------------------------------------------------ the parent's side
def _json(value: Any) -> Any:
    """``value`` with NaN as None, for JSON and CSV."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: _json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json(v) for v in value]
    return value


def _write_json(path: Path, payload: dict[str, Any]) -> None:
    write_bytes_atomic(path, (json.dumps(_json(payload), indent=2) + "\n").encode())


def finished_row(out: Path, cell: Cell) -> dict[str, Any] | None:
    """The results row of a cell computed earlier (its ``metrics.json`` with this id), else None."""
    path = out / CELLS_DIR / cell.id / "metrics.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    row = data.get("row") if isinstance(data, dict) else None
    return row if isinstance(row, dict) and row.get("cell") == cell.id else None


@dataclass
class _EvalCell:
    cell: Cell
    key: tuple[Any, ...]
    others: tuple[Any, ...]  # the key of its other scenes' task
    parts: list[Any]
    remaining: int
    skipped: list[tuple[str, str]] = field(default_factory=list)
    predict_s: float = 0.0


class _Sweep:
    """The bookkeeping of one sweep run: tasks submitted, results gathered, cells finished."""

    def __init__(
        self, spec: SweepSpec, out: Path, result: SweepRun, done: dict[str, dict[str, Any]], warn: Callable[[str], object]
    ):
        self.spec, self.out, self.result, self.done, self.warn = spec, out, result, done, warn
        self.tasks: list[tuple[Any, Callable[[Any], None], int]] = []  # (task, on_result, frames it counts)
        self.cells: dict[str, _EvalCell] = {}
        self.maps: dict[tuple[Any, ...], tuple[list[tuple[str, str]], float] | None] = {}
        self.failed_maps: dict[tuple[Any, ...], str] = {}
        self.others: dict[tuple[Any, ...], Any] = {}  # (map key, settings) -> other scenes' records, or an error

    # -------------------------------------------------------------- submission
    def submit_eval(self, executor: Any, cells: list[Cell], chunk_frames: int) -> None:
        by_map: dict[tuple[Any, ...], list[Cell]] = {}
        for cell in cells:
            by_map.setdefault((cell.source, cell.settings["detector"], cell.settings["features"]), []).append(cell)
        for key, group in by_map.items():
            pair = self.spec.datasets[key[0]]
            try:
                map_set, test_set = load_dataset(pair.map_set), load_dataset(pair.test_set)
                map_camera, test_camera = eval_cameras(map_set, test_set, pair.camera, pair.hfov, None)
            except ViscompassError as exc:
                for cell in group:
                    self.fail(cell, str(exc))
                continue
            built = executor.submit(map_task, map_set, key[1], key[2], map_camera, pure=False)
            self.maps[key] = None
            self.tasks.append((executor.submit(_map_info, built, pure=False), partial(self.map_done, key), 0))
            parts = chunks(test_set.entries, chunk_frames)
            for cell in group:
                s = cell.settings
                horizon = None if s["horizon"] is None else math.radians(s["horizon"])
                settings = CompassSettings(
                    estimator=s["estimator"], ratio=s["ratio"], min_elevation=horizon, matcher=s["matcher"]
                )
                okey = (key, settings)
                if okey not in self.others:
                    self.others[okey] = None
                    task = executor.submit(others_task, built, s["estimator"], test_camera, settings, pure=False)
                    self.tasks.append((task, partial(self.others_done, okey), 0))
                state = _EvalCell(cell, key, okey, [None] * len(parts), len(parts))
                self.cells[cell.id] = state
                for i, part in enumerate(parts):
                    task = executor.submit(
                        chunk_task,
                        built,
                        replace(test_set, entries=tuple(part)),
                        s["estimator"],
                        test_camera,
                        settings,
                        pure=False,
                    )
                    self.tasks.append((task, partial(self.chunk_done, state, i), len(part)))

    def submit_track(self, executor: Any, cells: list[Cell]) -> None:
        for cell in cells:
            q = self.spec.sequences[cell.source]
            try:
                with FrameSequence(q.input, q.fps) as sequence:
                    frames = sequence.count or 0
            except ViscompassError as exc:
                self.fail(cell, str(exc))
                continue
            task = executor.submit(track_task, q.input, cell.settings["method"], q.fps, pure=False)
            self.tasks.append((task, partial(self.track_done, cell), frames))

    # -------------------------------------------------------------- results
    def run(self, executor: Any, progress: Progress) -> None:
        owner = {_key(task): (on_result, frames) for task, on_result, frames in self.tasks}

        def frames() -> Iterator[None]:
            for task in completed(executor, [t for t, _, _ in self.tasks]):
                on_result, count = owner[_key(task)]
                try:
                    value = task.result()
                except Exception as exc:  # noqa: BLE001 - a failed task fails its cell, never the sweep
                    on_result(exc)
                else:
                    on_result(value)
                yield from (None for _ in range(count))

        total = sum(count for _, _, count in self.tasks)
        for _ in progress(frames(), "sweep", total):
            pass

    def map_done(self, key: tuple[Any, ...], value: Any) -> None:
        if isinstance(value, BaseException):
            self.failed_maps[key] = f"map not built: {value}"
        else:
            self.maps[key] = value
            for f, r in value[0]:
                self.warn(f"map image {f}: {r}")
        for state in [s for s in self.cells.values() if s.key == key]:
            self.maybe_finish(state)

    def others_done(self, okey: tuple[Any, ...], value: Any) -> None:
        self.others[okey] = value
        for state in [s for s in self.cells.values() if s.others == okey]:
            self.maybe_finish(state)

    def chunk_done(self, state: _EvalCell, index: int, value: Any) -> None:
        if state.cell.id not in self.cells:
            return  # the cell failed already
        if isinstance(value, BaseException):
            self.fail(state.cell, str(value) if state.key not in self.failed_maps else self.failed_maps[state.key])
            return
        records, skipped, seconds = value
        state.parts[index] = records
        state.skipped += skipped
        state.predict_s += seconds
        state.remaining -= 1
        self.maybe_finish(state)

    def maybe_finish(self, state: _EvalCell) -> None:
        if state.cell.id not in self.cells:
            return
        others = self.others.get(state.others)
        if state.key in self.failed_maps:
            self.fail(state.cell, self.failed_maps[state.key])
        elif isinstance(others, BaseException):
            self.fail(state.cell, f"other scenes not predicted: {others}")
        elif state.remaining == 0 and self.maps.get(state.key) is not None and others is not None:
            del self.cells[state.cell.id]
            self.guard(state.cell, lambda: self.finish_eval(state))

    def track_done(self, cell: Cell, value: Any) -> None:
        if isinstance(value, BaseException):
            self.fail(cell, str(value))
        else:
            self.guard(cell, lambda: self.finish_track(cell, value))

    def guard(self, cell: Cell, finish: Callable[[], None]) -> None:
        try:
            finish()
        except ViscompassError as exc:
            self.fail(cell, str(exc))

    def fail(self, cell: Cell, reason: str) -> None:
        self.cells.pop(cell.id, None)
        self.result.failed[cell.id] = reason
        self.warn(f"cell {cell.id} ({cell.label()}) failed: {reason}")

    def finish_eval(self, state: _EvalCell) -> None:
        cell, s = state.cell, state.cell.settings
        for f, r in state.skipped:
            self.warn(f"test image {f}: {r}")
        records: list[Record] = [r for part in state.parts for r in part]
        run = Run(s["detector"], s["estimator"], records)
        run.raw_scores = score_run(run, s["threshold"], s["window"])
        run.other_scenes, explained, others_s = self.others[state.others]
        if s["calibrate"]:  # as eval --calibrate: the other scenes' views are the negatives
            try:
                calibrate_with_other_scenes(run, run.other_scenes, s["window"])
            except ValueError as exc:
                self.warn(f"cell {cell.id}: not calibrated ({exc}); give a larger test set")
        run.scores = score_run(run, s["threshold"], s["window"])
        run.timing_ms = timing_ms(run)
        pair = self.spec.datasets[cell.source]
        setup = {"map_set": str(pair.map_set), "test_set": str(pair.test_set), "test_images": len(records)}
        setup |= {"threshold": s["threshold"], "window_deg": s["window"], "calibrated": s["calibrate"], "settings": dict(s)}
        setup |= {"other_scene_views": len(run.other_scenes), "other_scenes_in_the_map": sorted(set(explained))}
        metrics = metrics_dict([run], setup)
        scores = metrics["results"][run.name]
        info = self.maps[state.key]
        map_s = info[1] if info is not None else math.nan
        timing = {k: scores[k] for k in ("detect_ms", "match_ms", "estimate_ms", "fps")}
        predict_s = state.predict_s + others_s
        timing |= {"map_s": map_s, "predict_s": predict_s, "cell_s": map_s + predict_s}
        row = self.row(cell, {k: scores[k] for k in EVAL_COLUMNS} | timing)
        folder = self.out / CELLS_DIR / cell.id
        save_rows(folder / "predictions.csv", run.prediction_rows(), details=True)
        self.store(cell, row, {"cell": cell.id, "row": row, **metrics})

    def finish_track(self, cell: Cell, value: Any) -> None:
        rows, bad, elapsed, seconds = value
        for problem in bad:
            self.warn(f"cell {cell.id}: frame {problem}; it was given no increment and confidence 0")
        q = self.spec.sequences[cell.source]
        track_csv = self.out / CELLS_DIR / cell.id / "track.csv"
        save_track(track_csv, rows)
        metrics = track_metrics(compare(read_yaw_csv(track_csv, "prediction"), read_yaw_csv(q.truth, "truth"))).as_dict()
        fps = len(rows) / max(elapsed, 1e-9)
        row = self.row(cell, {k: metrics[k] for k in TRACK_COLUMNS} | {"fps": fps, "cell_s": seconds})
        self.store(cell, row, {"cell": cell.id, "row": row, "prediction": str(track_csv), "truth": str(q.truth), **metrics})

    def row(self, cell: Cell, values: dict[str, Any]) -> dict[str, Any]:
        return {"cell": cell.id, "kind": cell.kind, "source": cell.source, **cell.settings, **values, "status": "ok"}

    def store(self, cell: Cell, row: dict[str, Any], payload: dict[str, Any]) -> None:
        _write_json(self.out / CELLS_DIR / cell.id / "metrics.json", payload)
        self.done[cell.id] = _json(row)
        self.result.computed.append(cell.id)
        write_results_csv(self.out / RESULTS_CSV, self.ordered_rows())

    def ordered_rows(self) -> list[dict[str, Any]]:
        out = []
        for cell in self.spec.cells:
            if cell.id in self.done:
                out.append(self.done[cell.id])
            elif cell.id in self.result.failed:
                out.append({"cell": cell.id, "kind": cell.kind, "source": cell.source, **cell.settings, "status": "failed"})
        return out


def _key(task: Any) -> Any:
    """A Dask future's key (several futures may share one), else the object itself."""
    return getattr(task, "key", None) or id(task)


def _map_info(built: tuple[Any, list[tuple[str, str]], float]) -> tuple[list[tuple[str, str]], float]:
    """The skipped map images and the build time of a built map (without sending the map back)."""
    return built[1], built[2]


def _cell_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_results_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """One row per cell, the columns of :data:`COLUMNS` (empty where a column does not apply)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow([_cell_text(row.get(c)) for c in COLUMNS])
    write_bytes_atomic(path, buffer.getvalue().encode("utf-8"))


def write_results_parquet(path: Path, rows: list[dict[str, Any]]) -> bool:
    """The results table as Parquet when pyarrow is installed; returns whether it was written."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    table = pa.Table.from_pylist([{c: row.get(c) for c in COLUMNS} for row in rows])
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    write_bytes_atomic(path, sink.getvalue().to_pybytes())
    return True


def run_sweep(
    spec_path: Path,
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    warn: Callable[[str], object] | None = None,
    report: bool = True,
) -> SweepRun:
    """Run the sweep of ``spec_path`` into ``out``: the cells not computed before, on a local Dask
    cluster of ``workers`` processes (default: the cores; ``0``: in this process) or on the cluster
    at ``scheduler``. Writes ``results.csv`` (``results.parquet``), ``cells/<id>/`` and ``report.html``."""
    spec = identify_cells(read_spec(spec_path))
    warn = warn or (lambda _m: None)
    done: dict[str, dict[str, Any]] = {}
    for cell in spec.cells:
        row = finished_row(out, cell)
        if row is not None:
            done[cell.id] = row
    result = SweepRun(rows=[], reused=[c.id for c in spec.cells if c.id in done])
    sweep = _Sweep(spec, out, result, done, warn)
    for cell in spec.cells:
        if cell.id in spec.problems:
            sweep.fail(cell, spec.problems[cell.id])
    pending = [c for c in spec.cells if c.id not in done and c.id not in spec.problems]
    out.mkdir(parents=True, exist_ok=True)
    if pending:
        with open_executor(workers, scheduler) as executor:
            sweep.submit_eval(executor, [c for c in pending if c.kind == "eval"], spec.chunk_frames)
            sweep.submit_track(executor, [c for c in pending if c.kind == "track"])
            sweep.run(executor, progress or no_progress)
    result.rows = sweep.ordered_rows()
    write_results_csv(out / RESULTS_CSV, result.rows)
    result.files[RESULTS_CSV] = out / RESULTS_CSV
    if write_results_parquet(out / RESULTS_PARQUET, result.rows):
        result.files[RESULTS_PARQUET] = out / RESULTS_PARQUET
    if report:
        result.files["report.html"] = write_sweep_report(out / "report.html", result.rows)
    return result
