"""Landmarks of a multi-position map: the same physical point seen from several recording
positions, associated across images and triangulated into a 2-D point of the field.

Baumann et al., section 3.1: recording at several field positions "should also reduce the effect
of the robot's translation"; section 4.2 traces the worst errors to near landmarks stored only
as a bearing. Here, for every pair of recording positions, features are matched (mutual nearest
neighbours passing Lowe's test) and kept when their rays are consistent:

* the two world-frame rays intersect in front of both positions (:func:`planar.triangulate`),
* the heights they imply agree (``range_a * tan(elev_a) ~ range_b * tan(elev_b)``; both
  cameras at the same height above the field), a 3-D check a 2-D intersection cannot make.

Matches are joined into tracks (union-find), and each track is triangulated from all its
rays. Features seen from one position only keep their bearing (landmark id -1).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..features import descriptor_norm
from ..matching import DescriptorIndex, ratio_test
from .compaction import compact_map
from .feature_map import FeatureMap, LandmarkTable
from .planar import DegenerateGeometry, triangulate


def _positions(fmap: FeatureMap) -> dict[tuple[float, float], NDArray[np.intp]]:
    """Feature rows per distinct recording position (images without a position are skipped)."""
    by_pos: dict[tuple[float, float], list[int]] = {}
    for i, img in enumerate(fmap.images):
        if img.x is not None and img.y is not None:
            by_pos.setdefault((img.x, img.y), []).append(i)
    return {pos: np.flatnonzero(np.isin(fmap.image_ids, ids)) for pos, ids in by_pos.items()}


class _UnionFind:
    def __init__(self, n: int):
        self.parent = np.arange(n)

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return int(i)

    def union(self, a: int, b: int) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)


def associate(
    fmap: FeatureMap, *, ratio: float = 0.8, height_tolerance: float = 0.25, min_range: float = 0.3
) -> list[tuple[int, int]]:
    """Pairs of feature rows that are the same physical point seen from two positions.

    For every pair of recording positions: mutual nearest neighbours passing Lowe's test,
    kept when their world-frame rays intersect in front of both positions, at least
    ``min_range`` from each, and imply the same height (``range * tan(elevation)``).

    Parameters
    ----------
    fmap : FeatureMap
        The map (world bearings in rad, elevations in rad, positions in metres).
    ratio : float, optional
        Lowe's ratio threshold.
    height_tolerance : float, optional
        Allowed height difference (metres), plus 5% of the larger height.
    min_range : float, optional
        Nearest accepted distance of the point from either position (metres).

    Returns
    -------
    list of (int, int)
        Feature row pairs; empty for a map recorded at one position.
    """
    positions = _positions(fmap)
    keys = list(positions)
    norm = descriptor_norm(fmap.descriptors)
    pairs: list[tuple[int, int]] = []
    indexes: dict[tuple[float, float], DescriptorIndex] = {}  # one per position, not one per pair

    def index(pos: tuple[float, float]) -> DescriptorIndex:
        if pos not in indexes:
            indexes[pos] = DescriptorIndex(fmap.descriptors[positions[pos]], norm, "auto")
        return indexes[pos]

    for i, pa in enumerate(keys):
        for pb in keys[i + 1 :]:
            a, b = positions[pa], positions[pb]
            if a.size < 2 or b.size < 2:
                continue
            ab = index(pb).knn(fmap.descriptors[a], k=2)
            ba = index(pa).knn(fmap.descriptors[b], k=1)
            good = ratio_test(ab.distances, ratio=ratio)
            ia = np.flatnonzero(good)
            ib = ab.indices[ia, 0]
            mutual = ba.indices[ib, 0] == ia
            for ra, rb in zip(a[ia[mutual]], b[ib[mutual]]):
                if _consistent(fmap, pa, pb, int(ra), int(rb), height_tolerance, min_range):
                    pairs.append((int(ra), int(rb)))
    return pairs


def _consistent(
    fmap: FeatureMap,
    pa: tuple[float, float],
    pb: tuple[float, float],
    ra: int,
    rb: int,
    height_tolerance: float,
    min_range: float,
) -> bool:
    try:
        lm = triangulate([pa, pb], [fmap.world_bearings[ra], fmap.world_bearings[rb]])
    except DegenerateGeometry:
        return False
    range_a = math.dist(lm.xy, pa)
    range_b = math.dist(lm.xy, pb)
    if min(range_a, range_b) < min_range:
        return False
    za = fmap.images[int(fmap.image_ids[ra])].z or 0.0  # camera heights (0 when not recorded)
    zb = fmap.images[int(fmap.image_ids[rb])].z or 0.0
    height_a = za + range_a * math.tan(float(fmap.elevations[ra]))
    height_b = zb + range_b * math.tan(float(fmap.elevations[rb]))
    return abs(height_a - height_b) <= height_tolerance + 0.05 * max(abs(height_a), abs(height_b))


def build_landmarks(fmap: FeatureMap, **kwargs: float) -> LandmarkTable:
    """Associate features across positions, join them into tracks and triangulate each track.

    Parameters
    ----------
    fmap : FeatureMap
        The map; images without a position are left out.
    **kwargs : float
        ``ratio``, ``height_tolerance``, ``min_range`` of :func:`associate`.

    Returns
    -------
    LandmarkTable
        Landmark id per feature (-1: bearing only), positions (L, 2) in metres, covariances
        ``(var_x, cov_xy, var_y)`` in m^2 and rays per landmark; an empty table when nothing
        is seen from two positions or every track is degenerate.
    """
    pairs = associate(fmap, **kwargs)
    if not pairs:
        return LandmarkTable.empty(len(fmap))
    uf = _UnionFind(len(fmap))
    for a, b in pairs:
        uf.union(a, b)
    members: dict[int, list[int]] = {}
    for row in {r for pair in pairs for r in pair}:
        members.setdefault(uf.find(row), []).append(row)
    origins = np.array([[np.nan if img.x is None else img.x, np.nan if img.y is None else img.y] for img in fmap.images])
    ids = np.full(len(fmap), -1, np.int32)
    xy: list[NDArray[np.float64]] = []
    cov: list[list[float]] = []
    rays: list[int] = []
    for rows in members.values():
        rows_arr = np.array(sorted(rows))
        try:
            lm = triangulate(origins[fmap.image_ids[rows_arr]], fmap.world_bearings[rows_arr])
        except DegenerateGeometry:
            continue
        ids[rows_arr] = len(xy)
        xy.append(lm.xy)
        cov.append([lm.cov[0, 0], lm.cov[0, 1], lm.cov[1, 1]])
        rays.append(lm.rays)
    if not xy:
        return LandmarkTable.empty(len(fmap))
    return LandmarkTable(ids, np.array(xy), np.array(cov), np.array(rays, np.int32))


def with_landmarks(fmap: FeatureMap, **kwargs: float) -> FeatureMap:
    """The map with its landmark table built (maps from one position get an empty one)."""
    return replace(fmap, landmarks=build_landmarks(fmap, **kwargs))


def finished_map(fmap: FeatureMap, compact: bool = True) -> FeatureMap:
    """A freshly built map made ready to use: the copies of a point seen in overlapping views
    merged (:func:`compaction.compact_map`, unless ``compact`` is false), then, for a map
    recorded at two or more positions, its landmarks triangulated."""
    fmap = compact_map(fmap) if compact else fmap
    return with_landmarks(fmap) if len(fmap.positions) >= 2 else fmap
