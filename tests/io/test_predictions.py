from __future__ import annotations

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
