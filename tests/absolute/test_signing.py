import stat

import pytest

from viscompass.absolute.mapfile import load_map, map_from_bytes, map_to_bytes, save_map, sign_map
from viscompass.absolute.signing import MAP_KEY_ENV, key_id, read_key, write_new_key
from viscompass.errors import MapFormatError


@pytest.fixture
def team_key(tmp_path):
    path = tmp_path / "team.key"
    write_new_key(path)
    return path


def test_a_new_key_is_secret_random_and_never_overwritten(tmp_path, team_key):
    assert stat.S_IMODE(team_key.stat().st_mode) == 0o600
    other = tmp_path / "other.key"
    write_new_key(other)
    assert len(read_key(team_key)) == 32 and read_key(team_key) != read_key(other)
    with pytest.raises(MapFormatError, match="exists already; a key is never overwritten"):
        write_new_key(team_key)


def test_a_signed_map_loads_only_under_its_key(orb_map, team_key, tmp_path):
    key = read_key(team_key)
    signed = map_to_bytes(orb_map, key)
    assert map_from_bytes(signed, key=key).images == orb_map.images
    assert map_from_bytes(signed).images == orb_map.images  # no key asked: the signature is not needed
    with pytest.raises(MapFormatError, match="m is not signed, and VISCOMPASS_MAP_KEY asks for signed maps"):
        map_from_bytes(map_to_bytes(orb_map), origin="m", key=key)
    stranger = bytes(32)
    with pytest.raises(MapFormatError, match=f"signed by key {key_id(key)}, not by your key {key_id(stranger)}"):
        map_from_bytes(signed, key=stranger)


def test_an_edit_after_signing_is_caught_even_with_a_recomputed_digest(orb_map, team_key):
    """The digest catches damage; a forger recomputing it still cannot make the signature."""
    import json
    import struct

    from safetensors.numpy import load, save

    from viscompass.absolute import mapfile

    key = read_key(team_key)
    signed = map_to_bytes(orb_map, key)
    (length,) = struct.unpack("<Q", signed[:8])
    block = json.loads(signed[8 : 8 + length])["__metadata__"]
    meta = json.loads(block["viscompass"])
    meta["images"][0]["heading_deg"] += 90.0  # turn one recorded view around
    meta_json = json.dumps(meta, sort_keys=True)
    tensors = dict(load(signed))
    forged = save(tensors, metadata=dict(block, viscompass=meta_json, sha256=mapfile._digest(meta_json, tensors)))
    assert map_from_bytes(forged).images[0].heading != orb_map.images[0].heading  # the digest alone accepts it
    with pytest.raises(MapFormatError, match="or was edited after signing"):
        map_from_bytes(forged, key=key)


def test_the_environment_key_signs_on_save_and_is_asked_for_on_load(orb_map, team_key, tmp_path, monkeypatch):
    unsigned = tmp_path / "unsigned.vcmap"
    save_map(orb_map, unsigned)
    monkeypatch.setenv(MAP_KEY_ENV, str(team_key))
    with pytest.raises(MapFormatError, match="is not signed.*viscompass map sign"):
        load_map(unsigned)
    mine = tmp_path / "mine.vcmap"
    save_map(orb_map, mine)
    assert load_map(mine).images == orb_map.images
    sign_map(unsigned, read_key(team_key))
    assert load_map(unsigned).images == orb_map.images


@pytest.mark.parametrize(
    ("content", "reason"),
    [(b"not hex at all", "does not hold hexadecimal digits"), (b"abcd", "holds 2 bytes, fewer than 16")],
)
def test_bad_key_files(tmp_path, content, reason):
    path = tmp_path / "k"
    path.write_bytes(content)
    with pytest.raises(MapFormatError, match=reason):
        read_key(path)
    with pytest.raises(MapFormatError, match="does not exist"):
        read_key(tmp_path / "none")
