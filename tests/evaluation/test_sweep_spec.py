"""``viscompass.evaluation.sweep_spec``: the SPEC.yaml format, its errors, and cell identity."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from viscompass.errors import ViscompassError
from viscompass.evaluation.sweep_spec import identify_cells, parse_spec, read_spec

BASE = {"datasets": [{"name": "d", "map_set": "m", "test_set": "t"}]}


def spec(**extra):
    return parse_spec({**BASE, **extra}, Path("/data"), "spec.yaml")


def test_a_grid_is_the_product_of_its_lists_and_cells_are_added():
    s = spec(
        grid={"detector": ["orb", "sift"], "ratio": [0.7, 0.8], "features": 500}, cells=[{"detector": "akaze"}, {"ratio": 0.7}]
    )
    got = [(c.settings["detector"], c.settings["ratio"], c.settings["features"]) for c in s.cells]
    assert got == [
        ("orb", 0.7, 500),
        ("orb", 0.8, 500),
        ("sift", 0.7, 500),
        ("sift", 0.8, 500),
        ("akaze", 0.8, 1000),
        ("orb", 0.7, 1000),
    ]
    assert s.datasets["d"].map_set == Path("/data/m")  # relative to the spec file
    assert len(spec().cells) == 1 and spec().cells[0].settings["estimator"] == "default"


def test_a_repeated_setting_is_one_cell():
    assert len(spec(grid={"ratio": [0.8]}, cells=[{"ratio": 0.8}]).cells) == 1


@pytest.mark.parametrize(
    ("data", "phrases"),
    [
        ({"grid": {"detector": ["surf"]}}, ["grid.detector", "'surf'", "orb, akaze, sift"]),
        ({"grid": {"ratio": [1.5]}}, ["grid.ratio", "1.5", "(0, 1]"]),
        ({"grid": {"features": [1.5]}}, ["grid.features", "an integer"]),
        ({"grid": {"colour": [1]}}, ["grid.colour", "not a known key", "detector"]),
        ({"grid": {"ratio": []}}, ["grid.ratio", "empty list"]),
        ({"cells": [{"calibrate": "yes"}]}, ["cells[0].calibrate", "true or false"]),
        ({"chunk_frames": 0}, ["chunk_frames", "[1,"]),
        ({"bogus": 1}, ["bogus", "allowed: datasets"]),
        ({"track": {"method": ["pl"]}}, ["track", "needs 'sequences'"]),
    ],
)
def test_a_bad_key_or_value_names_the_key_and_what_is_allowed(data, phrases):
    with pytest.raises(ViscompassError) as info:
        spec(**data)
    for phrase in phrases:
        assert phrase in str(info.value), str(info.value)


def test_bad_inputs_lists_are_refused(tmp_path):
    with pytest.raises(ViscompassError, match="datasets\\[0\\].test_set is missing"):
        parse_spec({"datasets": [{"map_set": "m"}]}, tmp_path, "s")
    with pytest.raises(ViscompassError, match="give 'datasets'"):
        parse_spec({"grid": {}}, tmp_path, "s")
    with pytest.raises(ViscompassError, match="'d' is used twice"):
        parse_spec({"datasets": BASE["datasets"] * 2}, tmp_path, "s")
    with pytest.raises(ViscompassError, match="sequences\\[0\\].truth is missing"):
        parse_spec({"sequences": [{"input": "v.mkv"}]}, tmp_path, "s")


def test_the_file_is_read_safely(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text("datasets: &a [1]\ngrid: *a\n")
    with pytest.raises(ViscompassError, match="alias"):
        read_spec(path)
    path.write_text("datasets: [")
    with pytest.raises(ViscompassError, match="not valid YAML"):
        read_spec(path)
    with pytest.raises(ViscompassError, match="does not exist"):
        read_spec(tmp_path / "nope.yaml")


def test_cell_ids_follow_settings_and_input_content(tmp_path, small_map_dataset):
    shutil.copytree(small_map_dataset, tmp_path / "m")
    shutil.copytree(small_map_dataset, tmp_path / "t")
    data = {"datasets": [{"map_set": "m", "test_set": "t"}], "grid": {"ratio": [0.7, 0.8]}}
    first = identify_cells(parse_spec(data, tmp_path, "s"))
    assert len({c.id for c in first.cells}) == 2 and not first.problems
    assert [c.id for c in identify_cells(parse_spec(data, tmp_path, "s")).cells] == [c.id for c in first.cells]
    (tmp_path / "t" / "0003.png").write_bytes((tmp_path / "t" / "0004.png").read_bytes())
    assert not {c.id for c in identify_cells(parse_spec(data, tmp_path, "s")).cells} & {c.id for c in first.cells}
    shutil.rmtree(tmp_path / "t")
    broken = identify_cells(parse_spec(data, tmp_path, "s"))
    assert set(broken.problems) == {c.id for c in broken.cells} and "does not exist" in next(iter(broken.problems.values()))
