"""The few threads one image's work is spread over: OpenCV's thread setting and one shared pool.

ORB's pyramid levels (:mod:`viscompass.orb_levels`) and the map search's queries
(:class:`viscompass.matching.DescriptorIndex`) are independent pieces, and OpenCV and faiss release
the GIL while they run, so Python threads run them side by side. How many follows OpenCV's own
setting, ``cv2.setNumThreads`` (``cv2.getNumThreads()``; by default the machine's cores). So
``cv2.setNumThreads(1)``, as the evaluation's worker processes do, keeps every image on one thread.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

import cv2

T = TypeVar("T")

_POOL: ThreadPoolExecutor | None = None
_POOL_SIZE = 0
_POOL_LOCK = threading.Lock()


def thread_count() -> int:
    """How many threads one image's work may use: OpenCV's setting, at least 1."""
    return max(1, int(cv2.getNumThreads()))


def run_all(tasks: Sequence[Callable[[], T]]) -> list[T]:
    """Run ``tasks`` side by side and return their results in order.

    The first runs in the calling thread, the others on a shared pool of ``thread_count() - 1``
    threads (all in the calling thread when that is 1). Every task has finished when this
    returns; the first task's exception (in order) is raised then.
    """
    if len(tasks) <= 1 or thread_count() == 1:
        return [task() for task in tasks]
    pool = _pool()
    futures: list[Future[T]] = [pool.submit(task) for task in tasks[1:]]
    try:
        first = tasks[0]()
    finally:
        for future in futures:  # wait for all, also when the first failed: none outlives the call
            future.exception()
    return [first] + [future.result() for future in futures]


def balanced_groups(costs: Sequence[float], count: int) -> list[list[int]]:
    """Split the indices of ``costs`` into at most ``count`` groups of about equal total cost.

    Longest processing time first (Graham 1969): each item, costliest first, goes to the group
    with the least cost so far. Items keep their order within a group; empty groups are dropped.
    """
    groups: list[list[int]] = [[] for _ in range(max(1, count))]
    totals = [0.0] * len(groups)
    for item in sorted(range(len(costs)), key=lambda i: -costs[i]):
        lightest = totals.index(min(totals))
        groups[lightest].append(item)
        totals[lightest] += costs[item]
    return [sorted(group) for group in groups if group]


def _pool() -> ThreadPoolExecutor:
    """The shared pool, sized for the current :func:`thread_count` (made again when it changes)."""
    global _POOL, _POOL_SIZE
    size = max(1, thread_count() - 1)
    with _POOL_LOCK:
        if _POOL is None or _POOL_SIZE != size:
            if _POOL is not None:
                _POOL.shutdown(wait=False)
            _POOL = ThreadPoolExecutor(max_workers=size, thread_name_prefix="viscompass")
            _POOL_SIZE = size
        return _POOL
