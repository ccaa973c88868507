from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from viscompass.errors import DatasetError, ViscompassError
from viscompass.io.predictions import PredictionRow, format_rows, read_rows, save_rows


def test_csv_layout_is_the_design_one():
    rows = [PredictionRow("a.png", 12.3456789, 0.87654, 42), PredictionRow.failed("b.png")]
    text = format_rows(rows)
    assert text.splitlines() == ["file,heading_deg,confidence,matches", "a.png,12.3457,0.8765,42", "b.png,,0.0000,0"]


def test_details_round_trip(tmp_path):
    rows = [PredictionRow("a.png", 350.0, 0.5, 3, 1.25, 0.9, "default")]
    save_rows(tmp_path / "p.csv", rows, details=True)
    assert read_rows(tmp_path / "p.csv") == rows
    assert [p.name for p in tmp_path.iterdir()] == ["p.csv"]


def test_heading_never_prints_as_360():
    from viscompass.io.predictions import PredictionRow, format_rows, heading_cell

    assert heading_cell(359.99999) == "0.0000" and heading_cell(359.5, 0) == "0"
    assert format_rows([PredictionRow("a", 359.999999, 0.5, 3)]).splitlines()[1] == "a,0.0000,0.5000,3"


# ----------------------------------------------------------------- hostile input: fuzzing
_CELLS = st.one_of(
    st.sampled_from(["0", "1.5", "-3", "", "nan", "inf", "1e400", "9" * 5000, "x", '"', "a.png"]), st.text(max_size=8)
)


def _read_or_refuse(path):
    try:
        rows = read_rows(path)
    except ViscompassError as exc:
        assert "\n" not in str(exc)
        return
    assert all(math.isfinite(r.confidence) for r in rows)


@settings(max_examples=80, deadline=None)
@given(raw=st.binary(max_size=512))
def test_fuzz_random_bytes(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp("pred") / "p.csv"
    path.write_bytes(raw)
    _read_or_refuse(path)


@settings(max_examples=80, deadline=None)
@given(rows=st.lists(st.lists(_CELLS, max_size=12), max_size=6))
def test_fuzz_structured_rows(tmp_path_factory, rows):
    path = tmp_path_factory.mktemp("pred") / "p.csv"
    header = "file,heading_deg,confidence,matches,heading_std_deg,p_opponent_half,estimator,x,y,pos_sigma\n"
    path.write_text(header + "\n".join(",".join(r) for r in rows), encoding="utf-8")
    _read_or_refuse(path)


def test_field_over_the_csv_limit_is_refused(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("file,heading_deg,confidence,matches\na," + "1" * 200_000 + ",0.5,3\n")
    with pytest.raises(DatasetError, match="cannot read predictions file"):
        read_rows(path)
