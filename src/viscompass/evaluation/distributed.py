"""Running evaluation work on Dask (``dask.distributed``): a local cluster or an existing scheduler.

:func:`open_executor` gives the object the batch jobs submit their tasks to: a
``distributed.Client`` (``workers`` local worker processes on 127.0.0.1, or the cluster at
``scheduler``), or, with ``workers=0`` and no scheduler, an in-process executor that runs the same
task functions one after the other when their results are asked for (the serial baseline). Both
offer ``submit(fn, *args)`` (arguments may be earlier results: Dask resolves them on the worker)
and :func:`completed` yields finished tasks.

Work is split with :func:`chunks` into tasks of a few hundred frames; the map a task needs is a
task result (or a scattered value) that Dask sends to each worker once and keeps there while it
is referenced. A worker that dies has its tasks rerun on the others by the scheduler
(``distributed.scheduler.allowed-failures``). Each worker runs one task at a time with OpenCV on
one thread (:func:`single_threaded`), so N workers on N cores do not oversubscribe.
"""

from __future__ import annotations

import os
import signal
import threading
import warnings
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from typing import Any, TypeVar

from ..absolute.compass import AbsoluteCompass, CompassSettings
from ..absolute.feature_map import FeatureMap
from ..camera import CameraModel
from ..errors import ViscompassError
from ..io.dataset import Dataset
from ..progress import Progress, no_progress
from .runner import Record, Run, estimator_compasses, run_detector

T = TypeVar("T")

#: Frames per task: large enough that scheduling costs little (a task takes seconds), small enough
#: to balance the load and to lose little when a worker dies.
DEFAULT_CHUNK_FRAMES = 200

#: How long connecting to a scheduler or starting a local cluster may take, seconds.
CONNECT_TIMEOUT_S = 60


class _Lazy:
    """A task of the in-process executor: computed when its result is first asked for."""

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...]):
        self._fn, self._args = fn, args
        self._done = False
        self._value: Any = None

    def result(self) -> Any:
        if not self._done:
            args = tuple(a.result() if isinstance(a, _Lazy) else a for a in self._args)
            self._value = self._fn(*args)
            self._done, self._fn, self._args = True, None, ()  # type: ignore[assignment]
        return self._value


class InProcess:
    """The serial executor: the same tasks, run in this process in submission order."""

    def submit(self, fn: Callable[..., Any], *args: Any, **_dask_options: Any) -> _Lazy:
        return _Lazy(fn, args)

    def scatter(self, value: Any, **_dask_options: Any) -> Any:
        return value


def default_workers() -> int:
    """The local cluster's default size: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def open_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """An executor for the batch jobs: the Dask cluster at ``scheduler`` (``tcp://host:port``), else
    a local cluster of ``workers`` processes (one thread each, on 127.0.0.1, no dashboard), else with
    ``workers=0`` the in-process :class:`InProcess`. The cluster is closed on leaving."""
    if scheduler is None and workers == 0:
        yield InProcess()
        return
    if workers is not None and workers < 0:
        raise ViscompassError(f"--workers {workers}: give 0 (in this process) or more")
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ViscompassError("parallel runs need Dask: pip install 'viscompass[sweep]' (or give --workers 0)") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except OSError as exc:
            raise ViscompassError(f"cannot reach the Dask scheduler at {scheduler} ({exc}); check the address and port") from None
        with _closed_after(client):
            client.run(single_threaded)
            yield client
        return
    with warnings.catch_warnings():  # its HTTP server (health checks; 127.0.0.1) takes another port when 8787 is taken
        warnings.filterwarnings("ignore", message="Port 8787 is already in use")
        cluster = _local_cluster(LocalCluster, workers or default_workers())
    with _closed_after(cluster), _closed_after(Client(cluster, set_as_default=False)) as client:
        client.run(single_threaded)
        yield client


@contextmanager
def _closed_after(obj: Any) -> Iterator[Any]:
    """``obj``, closed on leaving; when left by an exception (a Ctrl-C), an error while closing
    does not replace it (the cluster's processes may have got the Ctrl-C too)."""
    try:
        yield obj
    except BaseException:
        try:
            obj.close()
        except Exception:  # noqa: BLE001, S110 - the exception that left is the one to report
            pass
        raise
    obj.close()


def _local_cluster(factory: Any, workers: int) -> Any:
    """A local cluster of ``workers`` processes, one thread each, on 127.0.0.1, without dashboards.
    The worker processes start with SIGINT ignored (an ignored signal stays ignored in a child):
    a Ctrl-C in the terminal reaches the whole process group, and only this process should act on
    it, closing the cluster, rather than each worker printing its own KeyboardInterrupt."""
    if threading.current_thread() is not threading.main_thread():
        return _start_local_cluster(factory, workers)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return _start_local_cluster(factory, workers)
    finally:
        signal.signal(signal.SIGINT, previous)


def _start_local_cluster(factory: Any, workers: int) -> Any:
    return factory(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        worker_dashboard_address=None,
        env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"},
        silence_logs=50,  # logging.CRITICAL: the cluster's chatter (also while it closes after a Ctrl-C) stays off the terminal
    )


def single_threaded() -> None:
    """Make OpenCV use one thread in this (worker) process."""
    import cv2

    cv2.setNumThreads(1)


def completed(executor: Any, tasks: Sequence[Any]) -> Iterator[Any]:
    """The tasks as they finish (in submission order in process)."""
    if isinstance(executor, InProcess):
        yield from tasks
        return
    from distributed import as_completed

    yield from as_completed(list(tasks), loop=executor.loop)


def chunks(items: Sequence[T], size: int) -> list[Sequence[T]]:
    """``items`` in consecutive slices of at most ``size``.

    Examples
    --------
    >>> [list(c) for c in chunks([1, 2, 3, 4, 5], 2)]
    [[1, 2], [3, 4], [5]]
    """
    if size < 1:
        raise ViscompassError(f"chunk size {size} must be at least 1 frame")
    return [items[i : i + size] for i in range(0, len(items), size)]


def predict_chunk(
    fmap: FeatureMap, test: Dataset, estimators: Sequence[str], camera: CameraModel, settings: CompassSettings | None
) -> tuple[list[list[Record]], list[tuple[str, str]]]:
    """A task: :func:`~viscompass.evaluation.runner.run_detector` on a slice of the test set.
    Returns the records per estimator and the skipped images (file, reason)."""
    skipped: list[tuple[str, str]] = []
    compasses = worker_compasses(fmap, estimators, camera, settings)
    runs = run_detector(
        fmap, test, estimators, camera, on_skip=lambda f, r: skipped.append((f, r)), settings=settings, compasses=compasses
    )
    return [run.records for run in runs], skipped


#: the compasses of the maps this worker process holds: (map, compasses) by (map id, estimators, camera, settings)
_worker_compasses: OrderedDict[tuple[int, tuple[str, ...], str, str], tuple[FeatureMap, dict[str, AbsoluteCompass]]] = (
    OrderedDict()
)
WORKER_COMPASS_CACHE = 4  # maps whose compasses a worker keeps


def worker_compasses(
    fmap: FeatureMap, estimators: Sequence[str], camera: CameraModel, settings: CompassSettings | None
) -> dict[str, AbsoluteCompass]:
    """:func:`~viscompass.evaluation.runner.estimator_compasses`, built once per map and settings
    in this process: a scattered map is the same object in every task on a worker, and building a
    compass trains its search index, which would otherwise be paid once per task."""
    key = (id(fmap), tuple(estimators), repr(camera), repr(settings))
    hit = _worker_compasses.get(key)
    if hit is not None and hit[0] is fmap:  # the id of a map that is gone may be reused: check it is this one
        _worker_compasses.move_to_end(key)
        return hit[1]
    built = estimator_compasses(fmap, estimators, camera, settings)
    _worker_compasses[key] = (fmap, built)
    while len(_worker_compasses) > WORKER_COMPASS_CACHE:
        _worker_compasses.popitem(last=False)
    return built


def run_detector_on(
    executor: Any,
    fmap: FeatureMap,
    test: Dataset,
    estimators: Sequence[str],
    camera: CameraModel,
    *,
    progress: Progress = no_progress,
    on_skip: Callable[[str, str], object] = lambda file, reason: None,
    settings: CompassSettings | None = None,
    chunk_frames: int = DEFAULT_CHUNK_FRAMES,
) -> list[Run]:
    """:func:`~viscompass.evaluation.runner.run_detector` split into tasks of ``chunk_frames`` test
    images on ``executor``: the same records in the same order. The map is scattered once."""
    if isinstance(executor, InProcess):
        return run_detector(fmap, test, estimators, camera, progress, on_skip, settings)
    shared = executor.scatter(fmap, broadcast=False)
    parts = chunks(test.entries, chunk_frames)
    tasks = [
        executor.submit(predict_chunk, shared, replace(test, entries=tuple(p)), tuple(estimators), camera, settings)
        for p in parts
    ]
    index = {task.key: i for i, task in enumerate(tasks)}
    results: list[Any] = [None] * len(tasks)

    def frames() -> Iterator[None]:
        for task in completed(executor, tasks):
            i = index[task.key]
            results[i] = task.result()
            yield from (None for _ in parts[i])

    for _ in progress(frames(), f"eval {fmap.detector_name}", len(test.entries)):
        pass
    records: list[list[Record]] = [[] for _ in estimators]
    for per_estimator, skipped in results:
        for file, reason in skipped:
            on_skip(file, reason)
        for acc, part in zip(records, per_estimator):
            acc.extend(part)
    return [Run(fmap.detector_name, e, recs) for e, recs in zip(estimators, records)]
