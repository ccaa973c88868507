import math
import os

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support.datasets import shared
from viscompass.camera import CameraModel
from viscompass.errors import CameraModelError, DatasetError, InvalidImageError, ViscompassError
from viscompass.images import read_image
from viscompass.io import DatasetEntry, load_dataset, write_index


def test_reads_the_shared_fountain_layout_with_any_column_order():
    ds = load_dataset(shared("fountain-P11", "map"))
    assert [e.file for e in ds.entries] == ["0000.png", "0003.png", "0006.png", "0009.png"]
    assert ds.entries[0].heading_deg == pytest.approx(153.156)
    assert (ds.entries[0].x, ds.entries[0].y) == pytest.approx((-7.281, 7.577))
    assert ds.camera_file is not None


def test_headings_optional_for_prediction(tmp_path):
    (tmp_path / "a.png").write_bytes(b"x")
    (tmp_path / "index.csv").write_text("file\na.png\n")
    assert load_dataset(tmp_path, require_heading=False).entries[0].heading_deg is None
    with pytest.raises(DatasetError, match="missing column heading_deg"):
        load_dataset(tmp_path)


def test_write_index_round_trip(tmp_path):
    for name in ("a.png", "b.png"):
        (tmp_path / name).write_bytes(b"x")
    write_index(
        tmp_path, [DatasetEntry("a.png", tmp_path / "a.png", 10.0, 1.0, 2.0), DatasetEntry("b.png", tmp_path / "b.png", 355.5)]
    )
    ds = load_dataset(tmp_path)
    assert [(e.file, e.heading_deg, e.x, e.y) for e in ds.entries] == [("a.png", 10.0, 1.0, 2.0), ("b.png", 355.5, None, None)]
    raw = (tmp_path / "index.csv").read_bytes()
    assert b"\r" not in raw and raw.count(b"\n") == 3  # LF line ends, as the predictions CSVs


def test_write_index_keeps_other_columns_and_writes_headings_in_0_360(tmp_path):
    (tmp_path / "index.csv").write_text("file,heading_deg,x,y,light\na.png,0,1,2,bright\n")
    entries = list(load_dataset(tmp_path).entries)
    entries.append(DatasetEntry("b.png", tmp_path / "b.png", 359.9999999999, None, None))
    entries.append(DatasetEntry("c.png", tmp_path / "c.png", 123.4567891, -2.0, 1.5))
    write_index(tmp_path, entries)
    lines = (tmp_path / "index.csv").read_text().splitlines()
    assert lines == ["file,heading_deg,x,y,light", "a.png,0,1,2,bright", "b.png,0,,,", "c.png,123.4567891,-2,1.5,"]


def test_a_file_name_over_the_csv_field_limit_is_refused_with_its_line(tmp_path):
    (tmp_path / "index.csv").write_text("file,heading_deg\na.png,0\n" + "x" * 200_000 + ".png,1\n")
    with pytest.raises(DatasetError, match=r"index.csv line 3: field larger than field limit"):
        load_dataset(tmp_path)


def test_a_nul_byte_in_a_file_name_is_refused_with_its_line(tmp_path):
    (tmp_path / "index.csv").write_text("file,heading_deg\na.png,0\nb\x00.png,1\n")
    with pytest.raises(DatasetError, match=r"line 3: the file name 'b\\x00.png' contains a NUL byte"):
        load_dataset(tmp_path)


def test_a_symlink_loop_is_a_bad_image_not_a_bad_folder(tmp_path):
    (tmp_path / "loop.png").symlink_to(tmp_path / "loop2.png")
    (tmp_path / "loop2.png").symlink_to(tmp_path / "loop.png")
    (tmp_path / "index.csv").write_text("file,heading_deg\nloop.png,0\n")
    entry = load_dataset(tmp_path).entries[0]  # the folder loads; reading the image is what fails
    assert entry.path == tmp_path / "loop.png"
    with pytest.raises(InvalidImageError, match="symbolic link loop"):
        read_image(entry.path)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_a_fifo_index_or_camera_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "index.csv")
    with pytest.raises(DatasetError, match="index .*index.csv is a FIFO"):
        load_dataset(tmp_path)
    (tmp_path / "index.csv").unlink()
    (tmp_path / "index.csv").write_text("file,heading_deg\na.png,0\n")
    os.mkfifo(tmp_path / "camera.yaml")
    camera = load_dataset(tmp_path).camera_file
    assert camera == tmp_path / "camera.yaml"  # reported when read, not ignored
    with pytest.raises(CameraModelError, match="is a FIFO"):
        CameraModel.from_camera_info(camera)


# ----------------------------------------------------------------- hostile input: fuzzing
_CELLS = st.one_of(
    st.sampled_from(["a.png", "0", "90.5", "", "nan", "inf", "1e400", "9" * 5000, "x", '"', "../a.png", "/etc/passwd"]),
    st.text(max_size=8),
)


def _load_or_refuse(root):
    try:
        dataset = load_dataset(root, require_heading=False)
    except ViscompassError as exc:
        assert "\n" not in str(exc)
        return
    assert all(e.heading_deg is None or math.isfinite(e.heading_deg) for e in dataset.entries)


@settings(max_examples=60, deadline=None)
@given(raw=st.binary(max_size=400))
def test_fuzz_index_random_bytes(tmp_path_factory, raw):
    root = tmp_path_factory.mktemp("ds")
    (root / "index.csv").write_bytes(raw)
    _load_or_refuse(root)


@settings(max_examples=60, deadline=None)
@given(rows=st.lists(st.lists(_CELLS, max_size=5), max_size=6))
def test_fuzz_index_structured_rows(tmp_path_factory, rows):
    root = tmp_path_factory.mktemp("ds")
    (root / "index.csv").write_text("file,heading_deg,x,y\n" + "\n".join(",".join(r) for r in rows), encoding="utf-8")
    _load_or_refuse(root)


def test_index_field_over_the_csv_limit_is_refused(tmp_path):
    (tmp_path / "index.csv").write_text("file,heading_deg\na.png," + "1" * 200_000 + "\n")
    with pytest.raises(DatasetError):
        load_dataset(tmp_path)


def test_reads_the_strecha_attitude_columns():
    ds = load_dataset(shared("strecha", "Herz-Jesus-P8", "map"))
    e = ds.entries[0]
    assert (e.pitch_deg, e.roll_deg, e.z) == (1.31, -4.49, -0.065)
    assert e.attitude == (math.radians(1.31), math.radians(-4.49))
    assert "pitch_deg" not in e.extra and "z" not in e.extra


def test_attitude_columns_are_optional_per_row_and_round_trip(tmp_path):
    (tmp_path / "index.csv").write_text("file,heading_deg,pitch_deg,roll_deg,z\na.png,10,5,-2,1.5\nb.png,20,,,\nc.png,30,4,,\n")
    a, b, c = load_dataset(tmp_path).entries
    assert a.attitude == (math.radians(5), math.radians(-2)) and a.z == 1.5
    assert b.attitude is None and b.z is None
    assert c.attitude == (math.radians(4), 0.0)  # a missing roll is level
    write_index(tmp_path, [a, b, c])
    assert load_dataset(tmp_path).entries == (a, b, c)


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("a.png,1,91,0", "pitch_deg 91.0 is out of range"),
        ("a.png,1,,3", "roll_deg without pitch_deg"),
        ("a.png,1,0,181", "roll_deg"),
    ],
)
def test_an_impossible_attitude_is_refused_with_its_line(tmp_path, row, message):
    (tmp_path / "index.csv").write_text(f"file,heading_deg,pitch_deg,roll_deg\n{row}\n")
    with pytest.raises(DatasetError, match=f"line 2: {message}"):
        load_dataset(tmp_path)
