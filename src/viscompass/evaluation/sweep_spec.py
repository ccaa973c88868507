"""The ``SPEC.yaml`` of ``viscompass sweep``: inputs, a grid (or list) of settings, and cell identity.

A *cell* is one setting of the absolute compass on one dataset pair (what ``viscompass eval``
computes for one detector and estimator), or one tracker method on one UAV sequence (``track``
then ``eval-track``). Its id is a digest of its kind, its settings and the content of its inputs
(every image, ``index.csv``, ``camera.yaml``, the truth file), so a result is reused only for the
same settings on the same data. See ``docs/sweeps.md`` for the format.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..absolute.compass import ESTIMATORS
from ..errors import ViscompassError
from ..features import DEFAULT_MAX_FEATURES, DETECTOR_NAMES
from ..inputs import load_yaml, read_regular_file
from ..io.dataset import load_dataset
from ..matching import DEFAULT_RATIO, MATCHER_METHODS
from ..relative.tracker import METHODS
from .distributed import DEFAULT_CHUNK_FRAMES

#: The largest SPEC.yaml read (a spec is a few lines; this refuses a wrong file early).
MAX_SPEC_BYTES = 1_000_000
#: Bumped when a cell's results change meaning: older cells are then recomputed.
CELL_FORMAT = 2  # 2: eval cells predict the other scenes (reliability, calibration negatives)


def _choice(allowed: tuple[str, ...]) -> Callable[[Any], Any]:
    def check(value: Any) -> Any:
        if value not in allowed:
            raise ValueError(f"one of {', '.join(allowed)}")
        return value

    return check


def _number(low: float, high: float, integer: bool = False, low_open: bool = False) -> Callable[[Any], Any]:
    def check(value: Any) -> Any:
        kind = int if integer else (int, float)
        if isinstance(value, bool) or not isinstance(value, kind) or not math.isfinite(value):
            raise ValueError("an integer" if integer else "a number")
        if value < low or value > high or (low_open and value == low):
            raise ValueError(f"{'an integer' if integer else 'a number'} in {'(' if low_open else '['}{low:g}, {high:g}]")
        return value

    return check


def _horizon(value: Any) -> Any:
    return None if value is None else _number(-90.0, 90.0)(value)


def _flag(value: Any) -> Any:
    if not isinstance(value, bool):
        raise ValueError("true or false")
    return value


#: Settings of an absolute (``eval``) cell: name -> (default, check).
EVAL_SETTINGS: dict[str, tuple[Any, Callable[[Any], Any]]] = {
    "detector": ("orb", _choice(DETECTOR_NAMES)),
    "features": (DEFAULT_MAX_FEATURES, _number(1, 1_000_000, integer=True)),
    "estimator": ("default", _choice(ESTIMATORS)),
    "ratio": (DEFAULT_RATIO, _number(0.0, 1.0, low_open=True)),
    "horizon": (None, _horizon),
    "matcher": ("auto", _choice(MATCHER_METHODS)),
    "threshold": (0.5, _number(0.0, 1.0)),
    "window": (45.0, _number(0.0, 180.0, low_open=True)),
    "calibrate": (False, _flag),
}
#: Settings of a relative (``track``) cell.
TRACK_SETTINGS: dict[str, tuple[Any, Callable[[Any], Any]]] = {"method": ("pl", _choice(METHODS))}
TOP_KEYS = ("datasets", "sequences", "grid", "cells", "track", "chunk_frames")
DATASET_KEYS = ("name", "map_set", "test_set", "camera", "hfov")
SEQUENCE_KEYS = ("name", "input", "truth", "fps")


@dataclass(frozen=True)
class DatasetPair:
    """A map set and a test set (absolute paths), with the camera options of ``viscompass eval``."""

    name: str
    map_set: Path
    test_set: Path
    camera: Path | None = None
    hfov: float | None = None


@dataclass(frozen=True)
class SequenceInput:
    """A UAV sequence (video or folder of frames) and its ground-truth yaw CSV."""

    name: str
    input: Path
    truth: Path
    fps: float | None = None


@dataclass(frozen=True)
class Cell:
    """One unit of results: ``kind`` ``eval`` or ``track``, on input ``source``, with ``settings``."""

    kind: str
    source: str
    settings: Mapping[str, Any]
    id: str = ""

    def label(self) -> str:
        return f"{self.source}: " + ", ".join(f"{k}={v}" for k, v in self.settings.items())


@dataclass(frozen=True)
class SweepSpec:
    datasets: dict[str, DatasetPair]
    sequences: dict[str, SequenceInput]
    cells: list[Cell]
    chunk_frames: int = DEFAULT_CHUNK_FRAMES
    digests: dict[str, str] = field(default_factory=dict)
    #: Cells whose inputs cannot be read (id -> reason): they fail, the others run.
    problems: dict[str, str] = field(default_factory=dict)


def _fail(origin: str, key: str, problem: str) -> ViscompassError:
    return ViscompassError(f"{origin}: {key} {problem}")


def _mapping(value: Any, origin: str, key: str, allowed: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _fail(origin, key, "must be a mapping of keys to values")
    for k in value:
        if k not in allowed:
            raise _fail(origin, f"{key}.{k}", f"is not a known key; allowed: {', '.join(allowed)}")
    return value


def _path(value: Any, base: Path, origin: str, key: str) -> Path:
    if not isinstance(value, str) or not value:
        raise _fail(origin, key, "must be a path (a string), relative to the spec file or absolute")
    return (base / value).resolve()


def _checked(
    settings: dict[str, Any], table: dict[str, tuple[Any, Callable[[Any], Any]]], origin: str, key: str
) -> dict[str, Any]:
    out = {}
    for name, (default, check) in table.items():
        value = settings.get(name, default)
        try:
            out[name] = check(value)
        except ValueError as exc:
            raise _fail(origin, f"{key}.{name}", f"is {value!r}; give {exc}") from None
    return out


def _expand(
    grid: Any, cells: Any, table: dict[str, tuple[Any, Callable[[Any], Any]]], origin: str, key: str
) -> list[dict[str, Any]]:
    """The settings of the grid's product and of the listed cells, in spec order, without repeats."""
    out: list[dict[str, Any]] = []
    if grid is not None:
        grid = _mapping(grid, origin, key, tuple(table))
        axes = [(k, v if isinstance(v, list) else [v]) for k, v in grid.items()]
        for k, values in axes:
            if not values:
                raise _fail(origin, f"{key}.{k}", "is an empty list; give at least one value")
        for combo in itertools.product(*(values for _, values in axes)):
            out.append(_checked(dict(zip((k for k, _ in axes), combo)), table, origin, key))
    if cells is not None:
        if not isinstance(cells, list):
            raise _fail(origin, "cells", "must be a list of mappings")
        for i, item in enumerate(cells):
            out.append(_checked(_mapping(item, origin, f"cells[{i}]", tuple(table)), table, origin, f"cells[{i}]"))
    if grid is None and cells is None:
        out.append(_checked({}, table, origin, key))
    unique = {json.dumps(s, sort_keys=True): s for s in out}
    return list(unique.values())


def _datasets(value: Any, base: Path, origin: str) -> dict[str, DatasetPair]:
    if not isinstance(value, list):
        raise _fail(origin, "datasets", "must be a list of {name, map_set, test_set[, camera, hfov]}")
    out: dict[str, DatasetPair] = {}
    for i, item in enumerate(value):
        key = f"datasets[{i}]"
        item = _mapping(item, origin, key, DATASET_KEYS)
        for need in ("map_set", "test_set"):
            if need not in item:
                raise _fail(origin, f"{key}.{need}", "is missing; give the dataset folder")
        hfov = item.get("hfov")
        if hfov is not None:
            hfov = _checked({"hfov": hfov}, {"hfov": (None, _number(1.0, 179.0))}, origin, key)["hfov"]
        name = str(item.get("name", f"dataset{i}"))
        if name in out:
            raise _fail(origin, f"{key}.name", f"{name!r} is used twice; give each dataset its own name")
        camera = _path(item["camera"], base, origin, f"{key}.camera") if item.get("camera") is not None else None
        map_set = _path(item["map_set"], base, origin, f"{key}.map_set")
        out[name] = DatasetPair(name, map_set, _path(item["test_set"], base, origin, f"{key}.test_set"), camera, hfov)
    return out


def _sequences(value: Any, base: Path, origin: str) -> dict[str, SequenceInput]:
    if not isinstance(value, list):
        raise _fail(origin, "sequences", "must be a list of {name, input, truth[, fps]}")
    out: dict[str, SequenceInput] = {}
    for i, item in enumerate(value):
        key = f"sequences[{i}]"
        item = _mapping(item, origin, key, SEQUENCE_KEYS)
        for need in ("input", "truth"):
            if need not in item:
                raise _fail(origin, f"{key}.{need}", "is missing; give the video or frames folder and its truth CSV")
        fps = item.get("fps")
        if fps is not None:
            fps = _checked({"fps": fps}, {"fps": (None, _number(0.0, 10_000.0, low_open=True))}, origin, key)["fps"]
        name = str(item.get("name", f"sequence{i}"))
        if name in out:
            raise _fail(origin, f"{key}.name", f"{name!r} is used twice; give each sequence its own name")
        out[name] = SequenceInput(
            name, _path(item["input"], base, origin, f"{key}.input"), _path(item["truth"], base, origin, f"{key}.truth"), fps
        )
    return out


def parse_spec(data: Any, base: Path, origin: str) -> SweepSpec:
    """A :class:`SweepSpec` from the YAML data of ``origin`` (paths relative to ``base``); the cells
    have no ids yet (:func:`identify_cells`)."""
    data = _mapping(data, origin, "the top level", TOP_KEYS)
    datasets = _datasets(data["datasets"], base, origin) if "datasets" in data else {}
    sequences = _sequences(data["sequences"], base, origin) if "sequences" in data else {}
    if not datasets and not sequences:
        raise ViscompassError(f"{origin}: give 'datasets' (map set + test set) or 'sequences' (UAV), or both")
    if not datasets and ("grid" in data or "cells" in data):
        raise _fail(origin, "grid", "needs 'datasets' to run on")
    if not sequences and "track" in data:
        raise _fail(origin, "track", "needs 'sequences' to run on")
    chunk = _checked(data, {"chunk_frames": (DEFAULT_CHUNK_FRAMES, _number(1, 1_000_000, integer=True))}, origin, "")
    cells = [
        Cell("eval", d, s) for d in datasets for s in _expand(data.get("grid"), data.get("cells"), EVAL_SETTINGS, origin, "grid")
    ]
    if sequences:
        cells += [
            Cell("track", q, s) for q in sequences for s in _expand(data.get("track"), None, TRACK_SETTINGS, origin, "track")
        ]
    return SweepSpec(datasets, sequences, cells, chunk["chunk_frames"])


def read_spec(path: Path) -> SweepSpec:
    """Read and check ``SPEC.yaml`` (a regular file, at most 1 MB, no YAML aliases)."""
    raw = read_regular_file(path, "sweep spec", ViscompassError, max_bytes=MAX_SPEC_BYTES)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ViscompassError(f"cannot read sweep spec {path}: {exc}") from None
    return parse_spec(load_yaml(text, f"sweep spec {path}"), path.resolve().parent, f"sweep spec {path}")


def _hash_file(h: Any, path: Path) -> None:
    h.update(str(path.name).encode() + b"\0")
    try:
        with path.open("rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                h.update(block)
    except OSError as exc:  # a missing or unreadable file is part of the input's state
        h.update(f"\0unreadable: {exc.strerror}".encode())
    h.update(b"\0")


def dataset_digest(root: Path) -> str:
    """A digest over a dataset folder's ``index.csv``, ``camera.yaml`` and every listed image."""
    h = hashlib.blake2b(digest_size=16)
    dataset = load_dataset(root)
    _hash_file(h, root / "index.csv")
    if dataset.camera_file is not None:
        _hash_file(h, dataset.camera_file)
    for entry in dataset.entries:
        _hash_file(h, entry.path)
    return h.hexdigest()


def path_digest(path: Path) -> str:
    """A digest over a file, or over a folder's files (sorted by name, not recursive)."""
    h = hashlib.blake2b(digest_size=16)
    if path.is_dir():
        for child in sorted(p for p in path.iterdir() if p.is_file()):
            _hash_file(h, child)
    elif path.exists():
        _hash_file(h, path)
    else:
        raise ViscompassError(f"{path} does not exist; check the path in the sweep spec")
    return h.hexdigest()


def _input_state(spec: SweepSpec, cell: Cell, digest: Callable[[str, Path], str]) -> dict[str, Any]:
    if cell.kind == "eval":
        d = spec.datasets[cell.source]
        camera = digest("camera", d.camera) if d.camera is not None else None
        return {
            "map_set": digest("dataset", d.map_set),
            "test_set": digest("dataset", d.test_set),
            "camera": camera,
            "hfov": d.hfov,
        }
    q = spec.sequences[cell.source]
    return {"input": digest("path", q.input), "truth": digest("path", q.truth), "fps": q.fps}


def identify_cells(spec: SweepSpec) -> SweepSpec:
    """The spec with each cell's id: a digest of its kind, settings and inputs' content (each input hashed once)."""
    digests: dict[str, str] = {}

    def digest(kind: str, path: Path) -> str:
        key = f"{kind}:{path}"
        if key not in digests:
            digests[key] = dataset_digest(path) if kind == "dataset" else path_digest(path)
        return digests[key]

    cells, problems = [], {}
    for cell in spec.cells:
        identity: dict[str, Any] = {
            "format": CELL_FORMAT,
            "version": __version__,
            "kind": cell.kind,
            "settings": dict(cell.settings),
        }
        problem = None
        try:
            identity["inputs"] = _input_state(spec, cell, digest)
        except ViscompassError as exc:
            identity["inputs"] = problem = str(exc)
        blob = json.dumps(identity, sort_keys=True).encode()
        cells.append(Cell(cell.kind, cell.source, cell.settings, hashlib.blake2b(blob, digest_size=8).hexdigest()))
        if problem is not None:
            problems[cells[-1].id] = problem
    return SweepSpec(spec.datasets, spec.sequences, cells, spec.chunk_frames, digests, problems)
