"""Map compaction: one entry per landmark seen in several overlapping map images.

Maps are recorded with overlapping views (16 headings with a 70-degree lens see every
direction about three times), so most landmarks are stored two or three times. The copies
cost matching time and, as each other's second neighbour, make Lowe's ratio test reject good
matches. Two features of images recorded at the same position are the same landmark when
they are mutual nearest neighbours, their descriptors are close, and their world bearings and
elevations agree within a tolerance; of such a pair the copy nearer its image centre (least
perspective distortion) is kept. Images from different positions are never compared: their
bearings differ by parallax (that is for the multi-position map).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..features import descriptor_norm
from ..geometry import angle_diff
from ..matching import DescriptorIndex
from .feature_map import FeatureMap

#: Largest descriptor distance of duplicates: Hamming bits (of 256 for ORB, 488 for AKAZE), L2 (SIFT).
_MAX_DISTANCE = {"orb": 40.0, "akaze": 70.0, "sift": 160.0}


def duplicate_mask(
    fmap: FeatureMap, *, bearing_tolerance: float = math.radians(1.0), max_distance: float | None = None
) -> np.ndarray:
    """Boolean mask over map features: ``True`` for copies that another copy makes redundant."""
    distance_limit = _MAX_DISTANCE.get(fmap.detector_name, 40.0) if max_distance is None else max_distance
    norm = descriptor_norm(fmap.descriptors)
    redundant = np.zeros(len(fmap), dtype=bool)
    rows_of = [np.flatnonzero(fmap.image_ids == i) for i in range(len(fmap.images))]
    centre_offset = np.abs(fmap.image_bearings.astype(np.float64))
    reach = [math.radians(c.hfov_deg) for c in fmap.cameras]
    for i, img_i in enumerate(fmap.images):
        for j in range(i + 1, len(fmap.images)):
            img_j = fmap.images[j]
            if (img_i.x, img_i.y) != (img_j.x, img_j.y):
                continue
            overlap = max(reach[img_i.camera], reach[img_j.camera])
            if abs(float(angle_diff(img_i.heading, img_j.heading))) >= overlap:
                continue
            a, b = rows_of[i], rows_of[j]
            if a.size == 0 or b.size == 0:
                continue
            ab = DescriptorIndex(fmap.descriptors[b], norm, "exact").knn(fmap.descriptors[a], k=1)
            ba = DescriptorIndex(fmap.descriptors[a], norm, "exact").knn(fmap.descriptors[b], k=1)
            nn_ab = ab.indices[:, 0]
            ok = nn_ab >= 0
            mutual = np.zeros(a.size, dtype=bool)
            mutual[ok] = ba.indices[nn_ab[ok], 0] == np.arange(a.size)[ok]
            mutual &= ab.distances[:, 0] <= distance_limit
            ia = np.flatnonzero(mutual)
            ga, gb = a[ia], b[nn_ab[ia]]
            same = (np.abs(angle_diff(fmap.world_bearings[ga], fmap.world_bearings[gb])) < bearing_tolerance) & (
                np.abs(fmap.elevations[ga] - fmap.elevations[gb]) < bearing_tolerance
            )
            ga, gb = ga[same], gb[same]
            drop_b = centre_offset[gb] >= centre_offset[ga]
            redundant[gb[drop_b]] = True
            redundant[ga[~drop_b]] = True
    return redundant


def compact_map(fmap: FeatureMap, *, bearing_tolerance: float = math.radians(1.0)) -> FeatureMap:
    """A copy of the map without redundant copies of landmarks (see the module docstring)."""
    keep = ~duplicate_mask(fmap, bearing_tolerance=bearing_tolerance)
    return replace(
        fmap,
        descriptors=fmap.descriptors[keep],
        world_bearings=fmap.world_bearings[keep],
        image_bearings=fmap.image_bearings[keep],
        elevations=fmap.elevations[keep],
        points=fmap.points[keep],
        image_ids=fmap.image_ids[keep],
        build_options={**fmap.build_options, "compacted": True, "duplicates_removed": int((~keep).sum())},
        landmarks=None,  # rows changed: landmarks are built after compaction
    )
