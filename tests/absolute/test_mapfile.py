import json
import struct

import numpy as np
import pytest

from viscompass.absolute import mapfile
from viscompass.absolute.mapfile import load_map, map_from_bytes, map_to_bytes, save_map
from viscompass.errors import MapFormatError, MapMismatchError


def test_round_trip_is_exact(tmp_path, orb_map):
    path = tmp_path / "m.vcmap"
    save_map(orb_map, path)
    loaded = load_map(path)
    for name in ("descriptors", "world_bearings", "image_bearings", "elevations", "points", "image_ids"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(orb_map, name))
        assert getattr(loaded, name).dtype == getattr(orb_map, name).dtype
    assert loaded.images == orb_map.images
    assert loaded.cameras == orb_map.cameras
    assert loaded.detector == orb_map.detector
    assert [p["source"] for p in loaded.provenance] == ["test"]
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_file_holds_no_pickle_and_names_its_format(orb_map):
    data = map_to_bytes(orb_map)
    (length,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + length])
    assert header["__metadata__"]["format"] == "viscompass-map"
    assert header["__metadata__"]["format_version"] == "2"
    assert b"\x80\x04\x95" not in data[:64]  # no pickle protocol header


def test_truncated_file_is_refused(orb_map):
    data = map_to_bytes(orb_map)
    for cut in (4, 200, len(data) // 2, len(data) - 1):
        with pytest.raises(MapFormatError):
            map_from_bytes(data[:cut])


def test_flipped_byte_in_arrays_is_detected(orb_map):
    data = bytearray(map_to_bytes(orb_map))
    data[-100] ^= 0xFF
    with pytest.raises(MapFormatError, match="integrity"):
        map_from_bytes(bytes(data))


def test_edited_metadata_is_detected(orb_map):
    data = map_to_bytes(orb_map)
    tampered = data.replace(b'\\"heading_deg\\": 22.5', b'\\"heading_deg\\": 99.5', 1)
    assert tampered != data
    with pytest.raises(MapFormatError, match="integrity"):
        map_from_bytes(tampered)


def test_future_version_is_refused_with_upgrade_hint(orb_map, monkeypatch):
    monkeypatch.setattr(mapfile, "FORMAT_VERSION", 7)
    data = map_to_bytes(orb_map)
    monkeypatch.setattr(mapfile, "FORMAT_VERSION", 1)
    with pytest.raises(MapFormatError, match="newer than this viscompass reads.*upgrade"):
        map_from_bytes(data)


def test_not_a_map(tmp_path):
    with pytest.raises(MapFormatError, match="not a viscompass map|corrupt"):
        map_from_bytes(b"hello world, this is not a map at all" * 3)
    with pytest.raises(MapFormatError, match="does not exist"):
        load_map(tmp_path / "missing.vcmap")


def test_detector_mismatch(orb_map):
    with pytest.raises(MapMismatchError, match="built with orb, not sift"):
        map_from_bytes(map_to_bytes(orb_map), detector="sift")
    assert map_from_bytes(map_to_bytes(orb_map), detector="ORB").detector_name == "orb"


def _forge(fmap, meta_edit=None, **arrays):
    """A map file with edited content and a *valid* digest (a deliberate forgery)."""
    from safetensors.numpy import load, save

    data = map_to_bytes(fmap)
    (length,) = struct.unpack("<Q", data[:8])
    meta_block = json.loads(data[8 : 8 + length])["__metadata__"]
    meta = json.loads(meta_block["viscompass"])
    if meta_edit:
        meta_edit(meta)
    meta_json = json.dumps(meta)
    tensors = dict(load(data))
    tensors.update(arrays)
    header = dict(meta_block, viscompass=meta_json, sha256=mapfile._digest(meta_json, tensors))
    return save(tensors, metadata=header)


@pytest.mark.parametrize(
    "edit, arrays",
    [
        (None, {"descriptors": np.zeros((5, 16), np.uint8)}),  # wrong descriptor width, wrong count
        (None, {"world_bearings": np.zeros((3, 2))}),  # 2-D bearings
        ("nan", None),
        (lambda m: m.update(cameras=[[1, 2]]), None),
        (lambda m: m.update(cameras=[]), None),
        (lambda m: m["detector"].update(params=[1, 2]), None),
        (lambda m: m["detector"]["params"].update(n_levels=0), None),
        (lambda m: m.update(provenance=[3]), None),
        (lambda m: m["images"][0].update(heading_deg="north"), None),
        (lambda m: m.update(images="all of them"), None),
    ],
)
def test_forged_maps_with_valid_digest_are_refused(orb_map, edit, arrays):
    if edit == "nan":
        bearings = orb_map.world_bearings.copy()
        bearings[3] = np.nan
        edit, arrays = None, {"world_bearings": bearings}
    with pytest.raises(MapFormatError):
        map_from_bytes(_forge(orb_map, edit, **(arrays or {})))


def test_forged_version_field_types_are_refused(orb_map):
    data = map_to_bytes(orb_map)
    (length,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + length])
    header["__metadata__"]["format_version"] = "[1]"
    raw = json.dumps(header).encode()
    forged = struct.pack("<Q", len(raw)) + raw + data[8 + length :]
    with pytest.raises(MapFormatError, match="format version"):
        map_from_bytes(forged)


def test_forge_helper_makes_loadable_files(orb_map):
    assert len(map_from_bytes(_forge(orb_map))) == len(orb_map)  # so the refusals above are real


def test_version_1_maps_still_load(orb_map):
    """A map written before landmarks existed (format 1: no landmark arrays)."""
    from safetensors.numpy import load, save

    data = map_to_bytes(orb_map)
    (length,) = struct.unpack("<Q", data[:8])
    meta_block = json.loads(data[8 : 8 + length])["__metadata__"]
    tensors = {n: a for n, a in load(data).items() if n in mapfile._ARRAYS}
    header = dict(meta_block, format_version="1", sha256=mapfile._digest(meta_block["viscompass"], tensors))
    old = map_from_bytes(save(tensors, metadata=header))
    assert old.landmarks is None and len(old) == len(orb_map)


def test_landmarks_without_recording_positions_are_refused(orb_map):
    """A forged map: a landmark table although no image has a position (map info would crash)."""
    ids = np.full(len(orb_map), -1, np.int32)
    ids[0] = 0
    forged = _forge(
        orb_map,
        landmark_ids=ids,
        landmarks=np.zeros((1, 2)),
        landmark_cov=np.full((1, 3), 0.01),
        landmark_rays=np.full(1, 2, np.int32),
    )
    with pytest.raises(MapFormatError, match="fewer than two recording positions"):
        map_from_bytes(forged)
