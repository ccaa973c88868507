"""``bag run`` over several bags and ``track`` over several sequences: one task per input, on Dask.

Each bag (each sequence) is one task run by :func:`~viscompass.ros.bag_run.run_bag`
(:func:`~viscompass.io.track_run.track_sequence`) on the executor of
:func:`~viscompass.evaluation.distributed.open_executor`: a local cluster, an existing
scheduler, or this process. A bag or a track cannot be split: each frame follows the previous
one (the tracker's keyframe, the fusion filter). The outputs are those of one run per input, byte
for byte; an input that fails is reported and the others go on.

Several inputs write to an output *template* holding ``{name}`` (the input's file stem or folder
name): ``-o runs/{name}.csv``. A bag's task writes its own output (on a cluster: on storage
the workers share); a track's rows come back and are written here.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..absolute.compass import AbsoluteCompass
from ..errors import ViscompassError
from ..io.sequences import FrameSequence
from ..io.track_run import TrackRun, track_sequence
from ..io.yaw_csv import save_track
from ..progress import Progress, no_progress
from ..relative.tracker import RelativeTracker, TrackerSettings
from ..ros import bags
from ..ros.bag_run import RunOptions, RunStats, check_options, check_output, run_bag
from ..ros.heading_sources import HeadingSource, MapHeadingSource, RelativeHeadingSource
from .distributed import completed, open_executor

#: The field of an output template replaced by each input's name.
NAME_FIELD = "{name}"


def input_name(path: Path) -> str:
    """An input's name in an output template: a file's stem (``run1.bag`` -> ``run1``), a folder's name."""
    path = Path(path)
    return path.name if path.is_dir() else path.stem


def outputs_for(inputs: Sequence[Path], template: Path, what: str) -> list[Path]:
    """One output path per input: ``template`` itself for one input without ``{name}``, else
    ``template`` with ``{name}`` replaced by each input's :func:`input_name` (all distinct)."""
    text = str(template)
    if NAME_FIELD not in text:
        if len(inputs) == 1:
            return [template]
        raise ViscompassError(
            f"{len(inputs)} {what}s write one output each: put {NAME_FIELD} in -o, e.g. -o out/{NAME_FIELD}{template.suffix}"
        )
    names = [input_name(p) for p in inputs]
    seen: dict[str, Path] = {}
    for name, path in zip(names, inputs):
        if name in seen:
            raise ViscompassError(f"{seen[name]} and {path} are both named {name!r}; give {what}s with distinct names")
        seen[name] = path
    return [Path(text.replace(NAME_FIELD, name)) for name in names]


# ------------------------------------------------------------------ heading sources that travel
@dataclass(frozen=True)
class SourceParts:
    """What a worker needs to make a fresh heading source: the tracker's settings, or the
    compass's parts (its descriptor index is rebuilt, not sent) and the position prior."""

    tracker: TrackerSettings | None = None
    compass: tuple[Any, ...] | None = None
    position_prior: tuple[float, float, float] | None = None


def source_parts(source: HeadingSource) -> SourceParts:
    """The parts of ``source`` (a :class:`MapHeadingSource` or a :class:`RelativeHeadingSource`)."""
    if isinstance(source, RelativeHeadingSource):
        return SourceParts(tracker=source.tracker.settings)
    if isinstance(source, MapHeadingSource):
        c = source.compass
        return SourceParts(compass=(c.map, c.settings, c.camera, c.mask), position_prior=source.position_prior)
    raise TypeError(f"no parts for a heading source of type {type(source).__name__}")


def new_source(parts: SourceParts) -> HeadingSource:
    """A fresh heading source (a new tracker: each bag starts at yaw 0) from its parts."""
    if parts.tracker is not None:
        return RelativeHeadingSource(RelativeTracker(parts.tracker))
    assert parts.compass is not None
    fmap, settings, camera, mask = parts.compass
    return MapHeadingSource(AbsoluteCompass(fmap, settings, camera=camera, mask=mask), parts.position_prior)


# ------------------------------------------------------------------ tasks (run on the workers)
def bag_task(bag: Path, output: Path, parts: SourceParts, options: RunOptions) -> tuple[RunStats, list[str], list[str]]:
    """Run one bag into ``output``: (its stats, its warnings, its info lines)."""
    warnings: list[str] = []
    infos: list[str] = []
    stats = run_bag(bag, output, new_source(parts), options=options, warn=warnings.append, info=infos.append)
    return stats, warnings, infos


def track_task(source: Path, options: dict[str, Any]) -> TrackRun:
    """Track one sequence with :func:`~viscompass.io.track_run.track_sequence` ``options``."""
    return track_sequence(source, **options)


# ------------------------------------------------------------------ the command's side
@dataclass
class BatchRun:
    """Per input (in input order) its output and result, or why it failed."""

    outputs: dict[Path, Path] = field(default_factory=dict)
    results: dict[Path, Any] = field(default_factory=dict)
    failed: dict[Path, str] = field(default_factory=dict)


def _gather(
    executor: Any,
    tasks: dict[Path, tuple[Any, int]],
    on_result: Callable[[Path, Any], None],
    batch: BatchRun,
    progress: Progress,
    desc: str,
) -> None:
    """Wait for ``tasks`` (input -> (task, frames)), counting frames as they finish; a failed task fails its input alone."""
    owner = {_key(task): (path, frames) for path, (task, frames) in tasks.items()}

    def frames() -> Iterator[None]:
        for task in completed(executor, [t for t, _ in tasks.values()]):
            path, count = owner[_key(task)]
            try:
                on_result(path, task.result())
            except Exception as exc:  # noqa: BLE001 - a bad input fails alone; the others go on
                batch.failed[path] = str(exc) or type(exc).__name__
            yield from (None for _ in range(count))

    for _ in progress(frames(), desc, sum(frames for _, frames in tasks.values())):
        pass


def _key(task: Any) -> Any:
    """A Dask future's key, else the in-process task itself."""
    return getattr(task, "key", None) or id(task)


def _ordered(batch: BatchRun, inputs: Sequence[Path]) -> BatchRun:
    batch.results = {p: batch.results[p] for p in inputs if p in batch.results}
    batch.failed = {p: batch.failed[p] for p in inputs if p in batch.failed}
    return batch


def run_bags(
    bag_paths: Sequence[Path],
    output: Path,
    source: HeadingSource,
    *,
    options: RunOptions,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    warn: Callable[[str], None] | None = None,
    info: Callable[[str], None] | None = None,
) -> BatchRun:
    """:func:`~viscompass.ros.bag_run.run_bag` on every bag, one task each, into ``output``
    (a template with ``{name}`` for several bags): on a local Dask cluster of ``workers``
    processes, the cluster at ``scheduler``, or (neither, or ``workers=0``) in this process.
    ``results`` holds each bag's :class:`~viscompass.ros.bag_run.RunStats`; each warning and
    info line is prefixed by its bag."""
    warn = warn or (lambda _m: None)
    info = info or (lambda _m: None)
    check_options(options, source.relative)
    batch = BatchRun(outputs=dict(zip(bag_paths, outputs_for(bag_paths, output, "bag"))))
    parts = source_parts(source)
    frames: dict[Path, int] = {}
    for bag, out in batch.outputs.items():
        try:
            check_output(out)
            out.parent.mkdir(parents=True, exist_ok=True)
            with bags.open_bag(bag) as reader:
                frames[bag] = int(bags.require_topic(reader, options.image_topic, bags.IMAGE_TYPES, "image").msgcount)
        except ViscompassError as exc:
            batch.failed[bag] = str(exc)

    def done(bag: Path, value: tuple[RunStats, list[str], list[str]]) -> None:
        stats, warnings, infos = value
        for line in infos:
            info(f"{bag}: {line}")
        for line in warnings:
            warn(f"{bag}: {line}")
        batch.results[bag] = stats

    with open_executor(workers or 0, scheduler) as executor:
        shared = executor.scatter(parts, broadcast=False) if parts.compass is not None else parts
        tasks = {
            bag: (executor.submit(bag_task, bag, batch.outputs[bag], shared, options, pure=False), frames[bag]) for bag in frames
        }
        _gather(executor, tasks, done, batch, progress or no_progress, "bag run")
    return _ordered(batch, bag_paths)


def track_sequences(
    sources: Sequence[Path],
    output: Path | None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    **options: Any,
) -> BatchRun:
    """:func:`~viscompass.io.track_run.track_sequence` (with ``options``) on every sequence, one
    task each, its rows written here to ``output`` (a template with ``{name}`` for several):
    on a local Dask cluster of ``workers`` processes, the cluster at ``scheduler``, or in this
    process. ``results`` holds each sequence's :class:`~viscompass.io.track_run.TrackRun`."""
    if options.get("debug_video") is not None and len(sources) > 1:
        raise ViscompassError("--debug-video draws one sequence; give one INPUT with it")
    if output is None:
        raise ViscompassError(f"the tracks go to files: give -o, e.g. -o tracks/{NAME_FIELD}.csv")
    batch = BatchRun(outputs=dict(zip(sources, outputs_for(sources, output, "sequence"))))
    frames: dict[Path, int] = {}
    for source in sources:
        try:
            with FrameSequence(source, options.get("fps")) as sequence:
                frames[source] = sequence.count or 0
        except ViscompassError as exc:
            batch.failed[source] = str(exc)

    def done(source: Path, run: TrackRun) -> None:
        save_track(batch.outputs[source], run.rows)
        batch.results[source] = run

    with open_executor(workers or 0, scheduler) as executor:
        tasks = {s: (executor.submit(track_task, s, options, pure=False), frames[s]) for s in frames}
        _gather(executor, tasks, done, batch, progress or no_progress, "track")
    return _ordered(batch, sources)
