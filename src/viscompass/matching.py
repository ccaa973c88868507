"""k-nearest-neighbour descriptor matching with Lowe's ratio test.

The functional core (:func:`ratio_test`, :func:`consistent_ratio_test`) works on plain arrays;
:class:`DescriptorIndex` wraps the nearest-neighbour search over a fixed set of map descriptors.
Empty inputs give typed empty results, never an exception. The seed compass matches this way
(Baumann et al., section 3.2: kNN matching with Lowe's nearest/second-nearest comparison
instead of a global distance threshold).

References
----------
D. G. Lowe, "Distinctive image features from scale-invariant keypoints", IJCV 60(2), 2004,
section 7.1 (ratio of the nearest to the second-nearest neighbour distance).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from functools import partial
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .features import NORM_HAMMING, NORM_L2
from .geometry import angle_diff
from .parallel import run_all, thread_count

DEFAULT_RATIO = 0.8
#: The map search splits its queries over threads only into chunks of at least this many.
SPLIT_MIN_QUERIES = 256
MATCHER_METHODS = ("auto", "approx", "exact", "opencv")


@dataclass(frozen=True)
class Neighbours:
    """k nearest map descriptors of each query descriptor.

    indices : (N, k) int64 map indices, -1 where fewer than k neighbours exist.
    distances : (N, k) float32 distances (Hamming bit count or L2), ``inf`` where missing.
    """

    indices: NDArray[np.int64]
    distances: NDArray[np.float32]


def ratio_test(distances: NDArray[np.floating], *, ratio: float = DEFAULT_RATIO) -> NDArray[np.bool_]:
    """Lowe's test ``d1 < ratio * d2`` (Lowe 2004, section 7.1; Baumann et al., section 3.2).

    Parameters
    ----------
    distances : ndarray of float
        Nearest and second-nearest neighbour distances, reshaped to (N, 2) (Hamming bit counts
        or L2 distances; ``inf`` where a neighbour is missing).
    ratio : float, optional
        The ratio threshold (0.8 by default, Lowe's value).

    Returns
    -------
    ndarray of bool
        Shape (N,): the queries that pass. A query whose second neighbour is missing (a map
        of one descriptor, or fewer than k found) fails: without a runner-up the match's
        distinctiveness is unknown, and letting it pass turns a tiny map into confident votes.

    Examples
    --------
    >>> ratio_test(np.array([[10.0, 20.0], [18.0, 20.0], [5.0, np.inf]])).tolist()
    [True, False, False]
    """
    d = np.asarray(distances, dtype=np.float64).reshape(-1, 2)
    return np.isfinite(d[:, 0]) & np.isfinite(d[:, 1]) & (d[:, 0] < ratio * d[:, 1])


def consistent_ratio_test(
    neighbours: Neighbours,
    map_bearings: NDArray[np.floating],
    *,
    ratio: float = DEFAULT_RATIO,
    same_direction: float = np.radians(2.0),
) -> NDArray[np.bool_]:
    """Lowe's test against the nearest neighbour that points in a *different* direction.

    A map recorded with overlapping views may hold one landmark once per view; then the first
    and second neighbour are one physical point and Lowe's test would reject a good match. Here
    the reference distance is that of the first of the k neighbours whose world bearing differs
    from the best one's by at least ``same_direction`` (rad); when all k point the same way,
    the k-th distance is used (the test then is at least as strict as Lowe's with that
    neighbour). Give k >= 3 neighbours for the test to see past one duplicate. When the
    reference neighbour is missing (the map has too few descriptors), the query fails, as in
    :func:`ratio_test`; an empty map gives no matches.

    Parameters
    ----------
    neighbours : Neighbours
        The k nearest map descriptors of N queries (indices and distances of shape (N, k)).
    map_bearings : ndarray of float
        World bearing (rad) of every map descriptor, shape (M,), indexed by
        ``neighbours.indices``.
    ratio : float, optional
        The ratio threshold.
    same_direction : float, optional
        Bearings closer than this (rad) count as one direction (copies of one landmark).

    Returns
    -------
    ndarray of bool
        Shape (N,): the queries that pass.

    Examples
    --------
    The runner-up (11) is a copy of the best match (bearing 10.5 vs 10 deg), so the reference
    is the next direction (20): ``10 < 0.8 * 20`` passes, where Lowe's test would reject.

    >>> nb = Neighbours(np.array([[0, 1, 2]]), np.array([[10.0, 11.0, 20.0]], np.float32))
    >>> consistent_ratio_test(nb, np.radians([10.0, 10.5, 200.0])).tolist()
    [True]
    >>> ratio_test(nb.distances[:, :2]).tolist()
    [False]
    """
    idx = neighbours.indices
    dist = neighbours.distances.astype(np.float64)
    n, k = idx.shape
    bearings = np.asarray(map_bearings, dtype=np.float64).ravel()
    if n == 0 or k < 2 or bearings.size == 0:  # no runner-up to compare with: nothing passes
        return np.zeros(n, dtype=bool)
    first = np.where(idx[:, 0] >= 0, idx[:, 0], 0)
    others = np.where(idx[:, 1:] >= 0, idx[:, 1:], 0)
    differs = np.abs(angle_diff(bearings[others], bearings[first][:, None])) >= same_direction
    differs |= idx[:, 1:] < 0  # a missing neighbour is the reference: the query then fails
    differs[:, -1] = True  # fall back on the k-th neighbour
    column = 1 + np.argmax(differs, axis=1)
    reference = dist[np.arange(n), column]
    present = (idx[:, 0] >= 0) & (idx[np.arange(n), column] >= 0) & np.isfinite(reference)
    return present & (dist[:, 0] < ratio * reference)


class DescriptorIndex:
    """Nearest-neighbour search over a fixed set of (map) descriptors.

    ``method``:

    * ``exact``: faiss brute force (``IndexBinaryFlat`` for Hamming, ``IndexFlatL2``);
    * ``approx``: faiss inverted lists for binary descriptors (``IndexBinaryIVF``, ``2 sqrt(N)``
      lists, 5 probed) and HNSW for float ones (``IndexHNSWFlat``, M=16, efSearch=32). On
      compacted 16-image ORB maps (~10,000 descriptors, 1000 queries, three panoramas) the IVF
      search takes ~1.6 ms against ~40 ms for OpenCV's brute force and keeps 95-96% of the
      matches that pass the ratio test with exact search (6 probes: 1.9 ms, 96-97%; 8: 2.3 ms,
      97-98%); HNSW keeps >99% for SIFT at 6-7x brute-force speed;
    * ``opencv``: OpenCV's ``BFMatcher`` (the seed's matcher, kept as a reference);
    * ``auto``: ``approx`` for maps of 2,000 descriptors or more, else ``exact``.

    faiss' own OpenMP threads are off here: on a small robot computer they mostly add latency
    jitter (OpenMP keeps that setting per calling thread, so it is made in every thread that
    searches). Instead, a search of many queries is split into chunks searched side by side on
    :func:`viscompass.parallel.thread_count` threads, with the same result as one search.

    Parameters
    ----------
    descriptors : ndarray
        Map descriptors, shape (M, D): uint8 for ``norm="hamming"`` (D bytes), float32 for
        ``norm="l2"``.
    norm : str
        ``"hamming"`` or ``"l2"``.
    method : str, optional
        One of ``auto``, ``approx``, ``exact``, ``opencv``.

    Raises
    ------
    ValueError
        For an unknown ``method`` or ``norm``.

    Examples
    --------
    >>> index = DescriptorIndex(np.array([[0.0, 0.0], [3.0, 4.0]], np.float32), "l2", method="exact")
    >>> nb = index.knn(np.array([[0.0, 0.0]], np.float32), k=2)
    >>> nb.indices.tolist(), nb.distances.tolist()
    ([[0, 1]], [[0.0, 5.0]])
    """

    APPROX_MIN_SIZE = 2000

    def __init__(self, descriptors: NDArray, norm: str, method: str = "auto"):
        if method not in MATCHER_METHODS:
            raise ValueError(f"unknown matcher {method!r}; choose one of {', '.join(MATCHER_METHODS)}")
        if norm not in (NORM_HAMMING, NORM_L2):
            raise ValueError(f"unknown norm {norm!r}")
        self.norm = norm
        self.descriptors: NDArray[np.uint8] | NDArray[np.float32] = (
            np.ascontiguousarray(descriptors, dtype=np.uint8)
            if norm == NORM_HAMMING
            else np.ascontiguousarray(descriptors, dtype=np.float32)
        )
        self.size = int(self.descriptors.shape[0])
        if method == "auto":
            method = "approx" if self.size >= self.APPROX_MIN_SIZE else "exact"
        self.method = method
        self._index = self._build() if self.size else None

    def _build(self) -> Any:  # a faiss index (with faiss' Python search(x, k)) or a cv2.BFMatcher
        if self.method == "opencv":
            matcher = cv2.BFMatcher(cv2.NORM_HAMMING if self.norm == NORM_HAMMING else cv2.NORM_L2)
            matcher.add([self.descriptors])
            matcher.train()
            return matcher
        faiss = _faiss()
        dim = self.descriptors.shape[1]
        if self.norm == NORM_HAMMING:
            bits = dim * 8
            if self.method == "exact":
                index = faiss.IndexBinaryFlat(bits)
            else:
                # faiss k-means wants >= 39 training points per list
                nlist = int(np.clip(min(2.0 * np.sqrt(self.size), self.size // 39), 8, 4096))
                self._quantizer = faiss.IndexBinaryFlat(bits)  # the IVF index borrows it: keep it alive
                index = faiss.IndexBinaryIVF(self._quantizer, bits, nlist)
                index.train(self.descriptors)
                index.nprobe = 5
        elif self.method == "exact":
            index = faiss.IndexFlatL2(dim)
        else:
            index = faiss.IndexHNSWFlat(dim, 16)
            index.hnsw.efConstruction = 40
            index.hnsw.efSearch = 32
        index.add(self.descriptors)
        return index

    def knn(self, query: NDArray, *, k: int = 2) -> Neighbours:
        """The ``k`` nearest map descriptors of each row of ``query``.

        Parameters
        ----------
        query : ndarray
            Query descriptors, shape (N, D), same dtype family and D as the map.
        k : int, optional
            Number of neighbours.

        Returns
        -------
        Neighbours
            Indices (N, k) int64 (-1 where missing) and distances (N, k) float32 (Hamming bit
            counts or L2, not squared; ``inf`` where missing). An empty query or map gives
            those placeholders, not an exception.

        Raises
        ------
        ValueError
            When ``query`` is not 2-D with the map's number of columns.
        """
        n = 0 if query is None else int(query.shape[0])
        if n == 0 or self._index is None:
            return Neighbours(np.full((n, k), -1, np.int64), np.full((n, k), np.inf, np.float32))
        q = np.ascontiguousarray(query, dtype=self.descriptors.dtype)
        if q.ndim != 2 or q.shape[1] != self.descriptors.shape[1]:
            raise ValueError(f"query descriptors have shape {q.shape}, the map has {self.descriptors.shape[1]} columns")
        if self.method == "opencv":
            return self._knn_opencv(self._index, q, k)
        distances, indices = self._search(q, k)
        indices = indices.astype(np.int64)
        distances = distances.astype(np.float32)
        if self.norm == NORM_L2:
            distances = np.sqrt(np.maximum(distances, 0.0))  # faiss returns squared L2
        distances[indices < 0] = np.inf
        return Neighbours(indices, distances)

    def _search(self, q: NDArray, k: int) -> tuple[NDArray, NDArray]:
        """faiss' search, the queries split into chunks searched side by side (:mod:`viscompass.parallel`).

        Each query's search is independent of the others', so the chunks give the same
        neighbours and distances as one search. Not so ``IndexFlatL2``'s, whose distances come
        from one matrix product over all queries (BLAS rounds them differently for other
        chunks), so exact L2 search is never split.
        """
        splits = not (self.norm == NORM_L2 and self.method == "exact")
        chunks = min(thread_count(), len(q) // SPLIT_MIN_QUERIES) if splits else 1
        if chunks <= 1:
            return self._search_chunk(q, k)
        bounds = np.linspace(0, len(q), chunks + 1).astype(int)
        found = run_all([partial(self._search_chunk, q[lo:hi], k) for lo, hi in zip(bounds[:-1], bounds[1:])])
        return np.concatenate([d for d, _ in found]), np.concatenate([i for _, i in found])

    def _search_chunk(self, q: NDArray, k: int) -> tuple[NDArray, NDArray]:
        """One faiss search on one OpenMP thread."""
        _single_threaded_here()
        assert self._index is not None  # knn answers an empty map itself
        distances, indices = self._index.search(q, k)
        return distances, indices

    @staticmethod
    def _knn_opencv(matcher: cv2.BFMatcher, q: NDArray, k: int) -> Neighbours:
        rows = matcher.knnMatch(q, k=k)
        indices = np.full((len(q), k), -1, np.int64)
        distances = np.full((len(q), k), np.inf, np.float32)
        for i, row in enumerate(rows):
            for j, m in enumerate(row[:k]):
                indices[i, j] = m.trainIdx
                distances[i, j] = m.distance
        return Neighbours(indices, distances)


_FAISS = None
_THREAD = threading.local()


def _single_threaded_here() -> None:
    """faiss on one OpenMP thread in the calling thread (OpenMP's setting is per thread)."""
    if not getattr(_THREAD, "single", False):
        _faiss().omp_set_num_threads(1)
        _THREAD.single = True


def _faiss() -> Any:
    """Import faiss once and make it single-threaded (see :class:`DescriptorIndex`)."""
    global _FAISS
    if _FAISS is None:
        import faiss

        faiss.omp_set_num_threads(1)
        # IndexFlatL2 leaves its BLAS path below 20 queries by default (5x slower at 730).
        faiss.cvar.distance_compute_blas_threshold = 20
        _FAISS = faiss
    return _FAISS
