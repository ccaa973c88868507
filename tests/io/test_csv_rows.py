"""The shared CSV reader: regular files only, CSV errors as DatasetError with the line."""

from __future__ import annotations

import os

import pytest

from viscompass.errors import DatasetError
from viscompass.io.csv_rows import read_csv_rows

HINT = "give frame,t,yaw_deg"


def test_rows_keep_their_line_numbers(tmp_path):
    path = tmp_path / "yaw.csv"
    path.write_text("\ufeffframe,t\n0,0.0\n1,0.5\n")
    fields, rows = read_csv_rows(path, "yaw CSV", ("frame", "t"), HINT)
    assert fields == ["frame", "t"]
    assert rows == [(2, {"frame": "0", "t": "0.0"}), (3, {"frame": "1", "t": "0.5"})]


def test_a_field_over_the_csv_limit_names_its_line(tmp_path):
    path = tmp_path / "yaw.csv"
    path.write_text("frame,t\n0,0.0\n1," + "9" * 200_000 + "\n")
    with pytest.raises(DatasetError, match=r"yaw CSV .*yaw.csv line 3: field larger than field limit"):
        read_csv_rows(path, "yaw CSV", ("frame", "t"), HINT)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_a_fifo_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "yaw.csv")
    with pytest.raises(DatasetError, match="is a FIFO"):
        read_csv_rows(tmp_path / "yaw.csv", "yaw CSV", ("frame",), HINT)


def test_bytes_that_are_not_utf8_name_their_line(tmp_path):
    path = tmp_path / "yaw.csv"
    path.write_bytes(b"frame,t\n0,0\n1,\xff\n")
    with pytest.raises(DatasetError, match="line 3 is not UTF-8"):
        read_csv_rows(path, "yaw CSV", ("frame",), HINT)


def test_a_missing_file_says_the_layout(tmp_path):
    with pytest.raises(DatasetError, match="does not exist; give a CSV with columns frame,t"):
        read_csv_rows(tmp_path / "none.csv", "yaw CSV", ("frame", "t"), HINT)
