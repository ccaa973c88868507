import json
import math
import os
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from viscompass.absolute import mapfile
from viscompass.absolute.feature_map import FeatureMap
from viscompass.absolute.mapfile import load_map, map_from_bytes, map_to_bytes, save_map
from viscompass.errors import MapFormatError, MapMismatchError, ViscompassError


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


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "m.vcmap"
    os.mkfifo(fifo)
    with pytest.raises(MapFormatError, match="FIFO.*not a regular file"):
        load_map(fifo)


def test_a_map_over_the_size_cap_is_refused_before_it_is_read(tmp_path, orb_map, monkeypatch):
    path = tmp_path / "m.vcmap"
    save_map(orb_map, path)
    monkeypatch.setattr(mapfile, "MAX_MAP_BYTES", path.stat().st_size - 1)
    with pytest.raises(MapFormatError, match=r"MB, more than the .* MB a map may have.*MAX_MAP_BYTES"):
        load_map(path)
    monkeypatch.setattr(mapfile, "MAX_MAP_BYTES", path.stat().st_size)
    assert load_map(path).descriptors.shape == orb_map.descriptors.shape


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


# ----------------------------------------------------------------- hostile input: regression corpus
INF = float("inf")


def _calibration(**edit):
    return {"default": {"raw": [0.0, 1.0], "calibrated": [0.1, 0.9], "window_deg": 5.0, "n_samples": 10, **edit}}


@pytest.mark.parametrize(
    "edit, reason",
    [  # the reviewer's forged maps: each escaped as a traceback before
        (lambda m: m["cameras"][0].update(width=INF), "camera width is not a finite number"),
        (lambda m: m["cameras"][0].update(width=1e400), "camera width is not a finite number"),
        (lambda m: m["cameras"][0].update(height=2.5), "camera height"),
        (lambda m: m["cameras"][0]["camera_matrix"].__setitem__(0, INF), "camera_matrix is not a finite"),
        (lambda m: m["cameras"][0].update(mount_rpy_deg=[0, INF, 0]), "mount_rpy_deg is not a finite"),
        (lambda m: m["cameras"][0].update(mount_rpy_deg=[0, 1e308, 0]), "mount_rpy_deg=1e\\+308 is out of range"),
        (lambda m: m["images"][0].update(camera=INF), "image camera is not a finite"),
        (lambda m: m["images"][0].update(camera=3), "image camera=3 must be a whole number from 0 to 0"),
        (lambda m: m["images"][0].update(n_features=INF), "n_features is not a finite"),
        (lambda m: m["images"][0].update(n_features=-5), "n_features=-5"),
        (lambda m: m["images"][0].update(heading_deg=INF), "heading_deg is not a finite"),
        (lambda m: m["images"][0].update(heading_deg=1e308), "heading_deg=1e\\+308 is out of range"),
        (lambda m: m["images"][0].update(x=INF, y=0.0), "x is not a finite"),
        (lambda m: m["images"][0].update(x=1e308, y=0.0), "x=1e\\+308 is out of range"),
        (lambda m: m["images"][0].update(file=7), "image file must be text"),
        (lambda m: m["detector"]["params"].update(max_features=INF), "max_features is not a finite"),
        (lambda m: m["detector"]["params"].update(max_features=2.5), "max_features"),
        (lambda m: m.update(calibration=_calibration(n_samples=INF)), "n_samples is not a finite"),
        (lambda m: m.update(calibration=_calibration(raw=[0.0, float("nan")])), "calibration raw is not a finite"),
        (lambda m: m.update(calibration=_calibration(window_deg=float("nan"))), "window_deg is not a finite"),
        (lambda m: m.update(calibration=_calibration(raw=[1.0, 0.0])), "increasing knots"),
        (lambda m: m.update(calibration=_calibration(calibrated=[0.9, 0.1])), "non-decreasing"),
        (lambda m: m.update(calibration={"default": [1]}), "calibration default must be a mapping"),
        (lambda m: m.update(build_options=[1, 2]), "build_options must be a mapping"),
        (lambda m: m.update(created=["x"]), "created must be text"),
        (lambda m: m.clear(), "detector must be a mapping"),
    ],
)
def test_forged_numbers_are_refused_with_the_reason(orb_map, edit, reason):
    with pytest.raises(MapFormatError, match=f"^map has inconsistent content \\(.*{reason}"):
        map_from_bytes(_forge(orb_map, edit))


def _header_parts(data):
    (length,) = struct.unpack("<Q", data[:8])
    return json.loads(data[8 : 8 + length]), data[8 + length :]


def _with_header(header, body):
    raw = json.dumps(header).encode()
    return struct.pack("<Q", len(raw)) + raw + body


@pytest.mark.parametrize("dtype", ["BF16", "F8_E4M3", "F8_E5M2", "F16", "BOOL", "I8", "C64", "XX"])
def test_unsupported_dtypes_are_refused(orb_map, dtype):
    """safetensors' numpy loader raised KeyError for BF16 and the 8-bit floats."""
    header, body = _header_parts(map_to_bytes(orb_map))
    entry = header["elevations"]
    entry["dtype"] = dtype
    entry["shape"] = [(entry["data_offsets"][1] - entry["data_offsets"][0]) // 2]  # sized for 2-byte items
    with pytest.raises(MapFormatError, match=f"unsupported dtype '{dtype}'"):
        map_from_bytes(_with_header(header, body))


@pytest.mark.parametrize(
    "edit",
    [
        lambda h: h["elevations"].update(shape=[2**40]),
        lambda h: h["descriptors"].update(shape=[2**31, 2**31]),
        lambda h: h["points"].update(data_offsets=[0, 2**62]),
        lambda h: h["points"].update(data_offsets=[-8, 0]),
        lambda h: h["points"].update(shape=[-1, 2]),
        lambda h: h["points"].update(shape="big"),
        lambda h: h.update(extra={"dtype": "U8", "shape": [0], "data_offsets": [0, 0]}),
    ],
)
def test_huge_or_malformed_array_declarations_are_refused(orb_map, edit):
    header, body = _header_parts(map_to_bytes(orb_map))
    edit(header)
    with pytest.raises(MapFormatError, match="^map is corrupt or truncated \\(.*array"):
        map_from_bytes(_with_header(header, body))


def test_huge_header_is_refused_with_a_short_message(orb_map):
    header, body = _header_parts(map_to_bytes(orb_map))
    header["elevations"]["shape"] = ["x" * 20_000_000]  # safetensors quoted all of it
    with pytest.raises(MapFormatError, match="declares a header of") as info:
        map_from_bytes(_with_header(header, body))
    assert len(str(info.value)) < 300
    header, body = _header_parts(map_to_bytes(orb_map))
    header["elevations"]["shape"] = ["x" * 100_000]  # under the cap: the quoted reason is cut
    with pytest.raises(MapFormatError) as info:
        map_from_bytes(_with_header(header, body))
    assert len(str(info.value)) < 400


def test_declared_header_length_beyond_the_cap(orb_map):
    for length in (mapfile.MAX_HEADER_BYTES + 1, 2**63, 2**64 - 1):
        with pytest.raises(MapFormatError, match="declares a header"):
            map_from_bytes(struct.pack("<Q", length) + b"{}")


def test_huge_integers_in_metadata_are_refused(orb_map):
    """A 5000-digit number: json.loads raises ValueError (Python's digit limit)."""
    data = _forge(orb_map, lambda m: m["images"][0].update(n_features=1))
    forged = data.replace(b'\\"n_features\\": 1,', b'\\"n_features\\": ' + b"9" * 5000 + b",", 1)
    assert forged != data
    with pytest.raises(MapFormatError):
        map_from_bytes(forged)


# ----------------------------------------------------------------- hostile input: fuzzing

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def tiny_map_bytes(panorama, small_camera):
    """A small map (4 views, 40 features each) with a calibration: quick to parse many times."""
    from tests.support.maps import make_map

    fmap = make_map(panorama, small_camera, [0.0, 90.0, 180.0, 270.0], features=40)
    fmap.calibration = _calibration()
    return map_to_bytes(fmap)


def _load_or_refuse(data):
    """The loader's contract: a valid map (arrays no bigger than the file) or a ViscompassError."""
    try:
        fmap = map_from_bytes(data)
    except ViscompassError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 600
        return None
    assert isinstance(fmap, FeatureMap)
    nbytes = sum(getattr(fmap, n).nbytes for n in mapfile._ARRAYS)
    assert nbytes <= len(data)
    return fmap


@FUZZ
@given(flips=st.lists(st.tuples(st.integers(0, 2**31), st.integers(0, 7)), min_size=1, max_size=8), in_header=st.booleans())
def test_fuzz_bit_flips(tiny_map_bytes, flips, in_header):
    data = bytearray(tiny_map_bytes)
    (length,) = struct.unpack("<Q", data[:8])
    span = 8 + length if in_header else len(data)
    for pos, bit in flips:
        data[pos % span] ^= 1 << bit
    _load_or_refuse(bytes(data))


@FUZZ
@given(cut=st.integers(0, 10**9), tail=st.binary(max_size=64))
def test_fuzz_truncations(tiny_map_bytes, cut, tail):
    _load_or_refuse(tiny_map_bytes[: cut % len(tiny_map_bytes)] + tail)


_JSON_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 1e400, 2**63, 2**64, -1, 0, 0.5]),
    st.text(max_size=20),
    st.lists(st.floats(), max_size=12),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
)


def _paths(value, prefix=()):
    """Every path into a JSON document (dict keys and list indices)."""
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for i, item in enumerate(value[:3]):
            yield from _paths(item, (*prefix, i))


def _meta_of(data):
    header, _ = _header_parts(data)
    return json.loads(header["__metadata__"]["viscompass"])


@FUZZ
@given(data=st.data())
def test_fuzz_forged_metadata_with_a_valid_digest(tiny_map_bytes, data):
    """Replace any one value of the metadata (or delete it), recompute the digest, load."""
    from safetensors.numpy import load, save

    meta = _meta_of(tiny_map_bytes)
    paths = [p for p in _paths(meta) if p]
    path = data.draw(st.sampled_from(paths))
    target = meta
    for key in path[:-1]:
        target = target[key]
    if data.draw(st.booleans(), "delete") and isinstance(target, dict):
        del target[path[-1]]
    else:
        target[path[-1]] = data.draw(_JSON_VALUES, "value")
    header, _ = _header_parts(tiny_map_bytes)
    meta_json = json.dumps(meta)
    tensors = dict(load(tiny_map_bytes))
    block = dict(header["__metadata__"], viscompass=meta_json, sha256=mapfile._digest(meta_json, tensors))
    fmap = _load_or_refuse(save(tensors, metadata=block))
    if fmap is not None:  # what loads is sane
        assert all(math.isfinite(i.heading) and abs(i.heading) < 100 for i in fmap.images)
        assert all(0 <= i.camera < len(fmap.cameras) for i in fmap.images)


@FUZZ
@given(
    name=st.sampled_from(["descriptors", "world_bearings", "image_ids", "points", "landmarks"]),
    dtype=st.sampled_from(["U8", "I32", "F32", "F64", "BF16", "F8_E4M3", "I64", "ZZ"]),
    shape=st.lists(st.integers(-2, 2**62), max_size=3),
    offsets=st.lists(st.integers(-2, 2**62), min_size=0, max_size=3),
)
def test_fuzz_array_declarations(tiny_map_bytes, name, dtype, shape, offsets):
    header, body = _header_parts(tiny_map_bytes)
    entry = header[name]
    entry.update(dtype=dtype, shape=shape)
    if len(offsets) == 2:
        entry["data_offsets"] = offsets
    _load_or_refuse(_with_header(header, body))


@settings(max_examples=40, deadline=None)
@given(raw=st.binary(max_size=2048))
def test_fuzz_random_bytes(raw):
    _load_or_refuse(raw)
    _load_or_refuse(struct.pack("<Q", len(raw)) + raw)


_MEMORY_PROBE = r"""
import json, resource, struct, sys
from viscompass.absolute.mapfile import map_from_bytes
from viscompass.errors import ViscompassError

data = open(sys.argv[1], "rb").read()
with open("/proc/self/status") as status:
    vm = next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmSize:"))
resource.setrlimit(resource.RLIMIT_AS, (vm + 256 * 2**20, resource.RLIM_INFINITY))
(length,) = struct.unpack("<Q", data[:8])
body = data[8 + length:]
refused = 0
for name, shape, offsets in [
    ("elevations", [2**40], None),
    ("descriptors", [2**28, 32], [0, 2**33]),
    ("points", [2**30, 2], [0, 2**33]),
    ("world_bearings", [2**27], [0, 2**30]),
]:
    header = json.loads(data[8 : 8 + length])
    header[name]["shape"] = shape
    if offsets:
        header[name]["data_offsets"] = offsets
    raw = json.dumps(header).encode()
    try:
        map_from_bytes(struct.pack("<Q", len(raw)) + raw + body)
    except ViscompassError:
        refused += 1
for length in (2**40, 2**63):
    try:
        map_from_bytes(struct.pack("<Q", length) + b"{}")
    except ViscompassError:
        refused += 1
print(refused)
"""


def test_huge_declared_sizes_stay_within_a_memory_limit(tmp_path, tiny_map_bytes):
    """Declared sizes of gigabytes are refused without allocating them (under RLIMIT_AS)."""
    import subprocess
    import sys

    path = tmp_path / "m.vcmap"
    path.write_bytes(tiny_map_bytes)
    out = subprocess.run([sys.executable, "-c", _MEMORY_PROBE, str(path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "6"


def test_image_attitude_and_height_round_trip_and_old_maps_have_none(orb_map):
    from dataclasses import replace

    images = [replace(img, attitude=(math.radians(-3.5), math.radians(1.25)), z=0.5) for img in orb_map.images]
    loaded = map_from_bytes(map_to_bytes(replace(orb_map, images=images)))
    np.testing.assert_allclose([i.attitude for i in loaded.images], [i.attitude for i in images], rtol=0, atol=1e-15)
    assert {i.z for i in loaded.images} == {0.5}
    assert all(i.attitude is None and i.z is None for i in map_from_bytes(map_to_bytes(orb_map)).images)


@pytest.mark.parametrize(
    "edit",
    [
        lambda m: m["images"][0].update(pitch_deg=95.0, roll_deg=0.0),
        lambda m: m["images"][0].update(pitch_deg="down", roll_deg=0.0),
        lambda m: m["images"][0].update(roll_deg=3.0),  # a roll without its pitch
        lambda m: m["images"][0].update(z=float("inf")),
    ],
)
def test_forged_attitudes_are_refused(orb_map, edit):
    with pytest.raises(MapFormatError):
        map_from_bytes(_forge(orb_map, edit))
