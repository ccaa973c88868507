import math

import numpy as np
import pytest

from tests.support.maps import make_map
from viscompass.absolute.compaction import compact_map, duplicate_mask
from viscompass.errors import MapMismatchError
from viscompass.geometry import angle_diff


def test_world_bearing_is_heading_plus_pixel_bearing(orb_map, small_camera):
    bearing, elevation = small_camera.bearings(orb_map.points)
    headings = np.array([orb_map.images[i].heading for i in orb_map.image_ids])
    np.testing.assert_allclose(angle_diff(orb_map.world_bearings, headings + bearing), 0.0, atol=1e-6)
    np.testing.assert_allclose(orb_map.elevations, elevation, atol=1e-6)
    assert orb_map.world_bearings.min() >= 0 and orb_map.world_bearings.max() < 2 * math.pi


def test_metadata_counts(orb_map):
    assert len(orb_map.images) == 16
    assert orb_map.mean_features_per_image == pytest.approx(len(orb_map) / 16)
    summary = orb_map.summary()
    assert summary["features"] == len(orb_map) and summary["detector"]["name"] == "orb"
    assert summary["heading_range_deg"] == [0.0, 337.5]


def test_merge_keeps_images_positions_and_offsets(panorama, small_camera, orb_map):
    other = make_map(panorama, small_camera, [11.25, 101.25], xy=(1.5, -2.0))
    merged = orb_map.merged(other)
    assert len(merged) == len(orb_map) + len(other)
    assert len(merged.images) == 18 and merged.positions == [(1.5, -2.0)]
    tail = merged.image_ids[len(orb_map) :]
    np.testing.assert_array_equal(tail, other.image_ids + 16)
    assert len(merged.cameras) == 1  # the same camera is stored once


def test_merge_refuses_other_detectors_and_parameters(panorama, small_camera, orb_map):
    akaze = make_map(panorama, small_camera, [0.0], detector="akaze")
    with pytest.raises(MapMismatchError, match="detector 'orb' vs 'akaze'"):
        orb_map.merged(akaze)
    odd = make_map(panorama, small_camera, [0.0], fast_threshold=5)
    with pytest.raises(MapMismatchError, match="fast_threshold"):
        orb_map.merged(odd)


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
