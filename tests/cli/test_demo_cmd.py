"""`viscompass demo` end to end on a reduced grid (the full one takes a few minutes)."""

import json

from viscompass.cli import main


def test_demo_on_a_reduced_grid(tmp_path, capsys):
    out = tmp_path / "demo"
    args = ["demo", "-o", str(out), "--grid", "2x2", "--headings", "4", "--size", "240x180", "--detector", "orb", "-q"]
    assert main(args) == 0
    table = capsys.readouterr().out
    assert "orb_default (cal.)" in table and "orb_seed (cal.)" in table
    metrics = json.loads((out / "report" / "metrics.json").read_text())
    assert metrics["results"]["orb_default"]["n"] == 16
    assert (out / "report" / "report.html").is_file() and (out / "report" / "arrows_orb_default.png").is_file()
    assert (out / "data" / "map" / "index.csv").is_file()
    # a second run reuses the rendered hall
    assert main(args) == 0
