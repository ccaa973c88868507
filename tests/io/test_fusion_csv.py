"""The fusion CSV readers."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from viscompass.errors import DatasetError, ViscompassError
from viscompass.io import read_relative
from viscompass.io.fusion_csv import read_fixes, read_gyro


def test_wrapped_odometry_yaw_is_unwrapped_across_gaps(tmp_path):
    path = tmp_path / "odom.csv"
    path.write_text("t,yaw_deg\n0.0,170\n0.1,179\n0.2,-172\n0.3,\n0.4,-150\n0.5,175\n")
    yaw = [math.degrees(s.yaw) for s in read_relative(path)]
    assert yaw[:3] == pytest.approx([170.0, 179.0, 188.0]) and math.isnan(yaw[3])
    assert yaw[4:] == pytest.approx([210.0, 175.0])  # the way back is the shorter way too


# ----------------------------------------------------------------- hostile input: fuzzing
_CELLS = st.one_of(st.sampled_from(["0", "0.5", "-3", "", "nan", "inf", "1e400", "9" * 5000, "x", '"']), st.text(max_size=6))
_READERS = {
    "absolute": (read_fixes, "t,heading_deg,confidence,heading_std_deg"),
    "relative": (read_relative, "t,yaw_deg,confidence"),
    "gyro": (read_gyro, "t,wz_deg_s"),
}


def _read_or_refuse(reader, path):
    try:
        samples = reader(path)
    except ViscompassError as exc:
        assert "\n" not in str(exc)
        return
    assert all(math.isfinite(s.t) for s in samples)


@settings(max_examples=60, deadline=None)
@given(kind=st.sampled_from(sorted(_READERS)), raw=st.binary(max_size=400))
def test_fuzz_random_bytes(tmp_path_factory, kind, raw):
    path = tmp_path_factory.mktemp("fusion") / "f.csv"
    path.write_bytes(_READERS[kind][1].encode() + b"\n" + raw)
    _read_or_refuse(_READERS[kind][0], path)


@settings(max_examples=80, deadline=None)
@given(kind=st.sampled_from(sorted(_READERS)), rows=st.lists(st.lists(_CELLS, max_size=5), max_size=6))
def test_fuzz_structured_rows(tmp_path_factory, kind, rows):
    path = tmp_path_factory.mktemp("fusion") / "f.csv"
    path.write_text(_READERS[kind][1] + "\n" + "\n".join(",".join(r) for r in rows), encoding="utf-8")
    _read_or_refuse(_READERS[kind][0], path)


def test_field_over_the_csv_limit_is_refused(tmp_path):
    path = tmp_path / "f.csv"
    path.write_text("t,yaw_deg\n0," + "1" * 200_000 + "\n")
    with pytest.raises(DatasetError):
        read_relative(path)
