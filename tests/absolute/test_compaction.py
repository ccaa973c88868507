"""Map compaction: only same-direction copies of a feature from one position are removed."""

import math

import numpy as np

from tests.support.maps import make_map
from viscompass.absolute.compaction import compact_map, duplicate_mask
from viscompass.geometry import angle_diff


def test_compaction_removes_only_same_direction_copies(orb_map):
    dup = duplicate_mask(orb_map)
    assert 0.1 * len(orb_map) < dup.sum() < 0.6 * len(orb_map)
    compact = compact_map(orb_map)
    assert len(compact) == len(orb_map) - dup.sum()
    assert compact.build_options["duplicates_removed"] == int(dup.sum())
    # Every removed copy has a kept twin within a degree.
    kept = compact.world_bearings
    removed = orb_map.world_bearings[dup]
    nearest = np.min(np.abs(angle_diff(removed[:, None], kept[None, :])), axis=1)
    assert np.all(nearest < math.radians(1.0))


def test_compaction_never_joins_different_positions(panorama, small_camera):
    a = make_map(panorama, small_camera, [0.0], xy=(0.0, 0.0))
    b = make_map(panorama, small_camera, [0.0], xy=(3.0, 0.0))
    assert not duplicate_mask(a.merged(b)).any()
    same = make_map(panorama, small_camera, [0.0], xy=(3.0, 0.0))
    assert duplicate_mask(b.merged(same)).sum() > 0.8 * len(b)
