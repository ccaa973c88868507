import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from viscompass.errors import DatasetError
from viscompass.io.yaw_csv import YawRow, format_track, read_yaw_csv, save_track


def test_round_trip_with_and_without_heading(tmp_path):
    rows = [YawRow(0, 0.0, 0.0, 1.0), YawRow(1, 0.0333333, 370.25, 0.75)]
    save_track(tmp_path / "a.csv", rows)
    text = (tmp_path / "a.csv").read_text()
    assert text.splitlines()[0] == "frame,t,yaw_deg,confidence"
    series = read_yaw_csv(tmp_path / "a.csv")
    assert list(series.frame) == [0, 1] and series.yaw_deg[1] == pytest.approx(370.25) and series.confidence[1] == 0.75
    with_heading = format_track([YawRow(0, 0.0, 0.0, 1.0, 90.0)])
    assert with_heading.splitlines()[0] == "frame,t,yaw_deg,confidence,heading_deg"


def test_truth_without_confidence(tmp_path):
    (tmp_path / "gt.csv").write_text("frame,t,yaw_deg\n0,0,0\n1,0.1,1.5\n")
    series = read_yaw_csv(tmp_path / "gt.csv", "truth")
    assert series.confidence is None and series.t[1] == 0.1


@pytest.mark.parametrize(
    "text, message",
    [
        ("frame,t,yaw_deg\n0,0,0\n1,0.2,1\n2,0.1,2\n", "line 4: t=0.1 does not increase"),
        ("frame,t,yaw_deg\n0,0,0\n1,0,1\n", "does not increase"),
        ("frame,time,yaw\n0,0,0\n", "lacks the column"),
        ("frame,t,yaw_deg\n0,zero,0\n", "line 2: frame, t and yaw_deg must be numbers"),
        ("frame,t,yaw_deg\n0,0,nan\n", "must be finite"),
        ("frame,t,yaw_deg\n", "has no rows"),
    ],
)
def test_malformed_files_name_the_line_and_the_fix(tmp_path, text, message):
    (tmp_path / "gt.csv").write_text(text)
    with pytest.raises(DatasetError, match=message):
        read_yaw_csv(tmp_path / "gt.csv", "truth")


def test_missing_file(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        read_yaw_csv(tmp_path / "nope.csv")


# ----------------------------------------------------------------- hostile input: fuzzing
_CELLS = st.one_of(
    st.sampled_from(["0", "1.5", "-3", "", "nan", "inf", "-inf", "1e400", "9" * 5000, "x", '"', "\x00", " 2 "]),
    st.text(max_size=8),
)


def _rows_text(draw_rows):
    return "\n".join(",".join(row) for row in draw_rows)


def _yaw_or_error(path):
    try:
        series = read_yaw_csv(path)
    except DatasetError as exc:
        assert "\n" not in str(exc)
        return
    assert np.all(np.isfinite(series.t)) and np.all(np.diff(series.t) > 0)


@settings(max_examples=80, deadline=None)
@given(raw=st.binary(max_size=512))
def test_fuzz_random_bytes(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp("yaw") / "y.csv"
    path.write_bytes(raw)
    _yaw_or_error(path)


@settings(max_examples=80, deadline=None)
@given(rows=st.lists(st.lists(_CELLS, min_size=0, max_size=5), max_size=6))
def test_fuzz_structured_rows(tmp_path_factory, rows):
    path = tmp_path_factory.mktemp("yaw") / "y.csv"
    path.write_text("frame,t,yaw_deg,confidence\n" + _rows_text(rows), encoding="utf-8")
    _yaw_or_error(path)
