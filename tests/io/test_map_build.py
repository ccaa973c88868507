"""``viscompass.io.map_build``: map files from dataset folders and other maps, without the CLI."""

from __future__ import annotations

import dataclasses
import math

import pytest

from tests.support.datasets import write_dataset
from viscompass.absolute import ConfidenceCalibration, load_map, save_map
from viscompass.camera import CameraMount
from viscompass.errors import ViscompassError
from viscompass.features import create_detector
from viscompass.io.map_build import CALIBRATION_DROPPED, append_map, build_map, dataset_map, merge_maps
from viscompass.synthetic.panorama import render_view


@pytest.fixture(scope="module")
def built(tmp_path_factory, small_map_dataset):
    out = tmp_path_factory.mktemp("maps") / "orb.vcmap"
    steps: list[str] = []

    def progress(items, desc, total):
        steps.append(f"{desc} {total}")
        return iter(items)

    result = build_map(small_map_dataset, out, create_detector("orb", 300), progress=progress)
    return result, steps


def test_build_map_writes_a_compacted_map_with_the_folder_camera(built):
    result, steps = built
    assert steps == ["map images 16"] and result.skipped == []
    fmap = load_map(result.output)
    assert len(fmap) == len(result.fmap) and len(fmap.images) == result.added_images == 16
    assert fmap.cameras[0].source == "camera_info" and fmap.build_options["compacted"]


def test_keep_duplicates_and_a_field_of_view_with_a_mount(tmp_path, small_map_dataset):
    mount = CameraMount(pitch=math.radians(5.0))
    result = build_map(
        small_map_dataset, tmp_path / "m.vcmap", create_detector("orb", 200), hfov_deg=60.0, mount=mount, compact=False
    )
    camera = result.fmap.cameras[0]
    assert camera.source != "camera_info" and camera.width == 320 and camera.mount == mount
    assert not result.fmap.build_options.get("compacted")


def test_an_unreadable_image_is_skipped_and_warned(tmp_path, panorama, small_camera):
    images = [render_view(panorama, small_camera, math.radians(h)) for h in (0.0, 90.0)]
    root = write_dataset(tmp_path / "d", images, [0.0, 90.0])
    (root / "0001.png").write_bytes(b"not a png")
    warnings: list[str] = []
    fmap, skipped = dataset_map(root, create_detector("orb", 200), hfov_deg=70.0, warn=warnings.append)
    assert skipped == ["0001.png"] and len(fmap.images) == 1
    assert len(warnings) == 1 and warnings[0].startswith("skipping 0001.png: ")


def test_no_camera_model_is_refused(tmp_path, panorama, small_camera):
    root = write_dataset(tmp_path / "d", [render_view(panorama, small_camera, 0.0)], [0.0])
    with pytest.raises(ViscompassError, match="no camera model for"):
        build_map(root, tmp_path / "m.vcmap", create_detector("orb", 200))
    assert not (tmp_path / "m.vcmap").exists()


def test_append_uses_the_maps_detector_and_camera(built, tmp_path, panorama, small_camera):
    result, _ = built
    images = [render_view(panorama, small_camera, math.radians(h)) for h in (11.25, 191.25)]
    extra = write_dataset(tmp_path / "extra", images, [11.25, 191.25])  # no camera.yaml: the map's camera
    out = tmp_path / "appended.vcmap"
    appended = append_map(result.output, extra, output=out)
    assert appended.output == out and appended.added_images == 2
    fmap = load_map(out)
    assert len(fmap.images) == 18 and fmap.detector == result.fmap.detector
    assert load_map(result.output).images == result.fmap.images  # the base map is left alone


def test_merge_needs_two_maps_and_drops_the_calibration(built, tmp_path):
    result, _ = built
    with pytest.raises(ViscompassError, match="at least two maps"):
        merge_maps([result.output], tmp_path / "one.vcmap")
    calibrated = tmp_path / "calibrated.vcmap"
    calibration = {"default": ConfidenceCalibration((0.0, 1.0), (0.0, 1.0), 45.0, 10).to_dict()}
    save_map(dataclasses.replace(result.fmap, calibration=calibration), calibrated)
    warnings: list[str] = []
    merged = merge_maps([result.output, calibrated], tmp_path / "merged.vcmap", compact=False, warn=warnings.append)
    assert len(merged.fmap.images) == 32 and merged.added_images == 16
    assert load_map(tmp_path / "merged.vcmap").images == merged.fmap.images
    assert warnings == [CALIBRATION_DROPPED]
    assert not merged.fmap.calibration
