import pytest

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
