import math

import numpy as np
import pytest

from tests.support.maps import make_map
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


def test_a_views_attitude_replaces_the_mount_pitch_and_roll(panorama, small_camera):
    from viscompass.absolute import MapView, build_feature_map
    from viscompass.camera import CameraMount
    from viscompass.features import create_detector
    from viscompass.synthetic.panorama import render_view

    image = render_view(panorama, small_camera, 0.0)
    mounted = small_camera.with_mount(CameraMount(yaw=0.25, pitch=0.1, roll=0.05))
    views = [MapView("a", 0.0, lambda: image), MapView("b", 0.0, lambda: image, attitude=(0.2, -0.1))]
    fmap = build_feature_map(views, create_detector("orb", 300), mounted)
    a, b = fmap.image_ids == 0, fmap.image_ids == 1
    tilted = mounted.with_mount(CameraMount(yaw=0.25, pitch=0.2, roll=-0.1))  # the mount's yaw stays
    bearing, elevation = tilted.bearings(fmap.points[b])
    np.testing.assert_allclose(fmap.elevations[b], elevation, atol=1e-6)
    np.testing.assert_allclose(fmap.image_bearings[b], bearing, atol=1e-6)
    assert not np.allclose(fmap.elevations[a], elevation, atol=1e-3)
    assert fmap.images[1].attitude == (0.2, -0.1) and fmap.images[0].attitude is None
    assert fmap.cameras == [mounted]  # the attitude is the image's, not a camera of its own
