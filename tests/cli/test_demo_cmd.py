"""`viscompass demo` end to end on a reduced grid (the default one takes a minute or two)."""

import json

from viscompass.cli import main


def test_demo_on_a_reduced_grid(tmp_path, capsys):
    out = tmp_path / "demo"
    args = ["demo", "-o", str(out), "--grid", "2x2", "--headings", "4", "--size", "320x240", "-q"]
    assert main([*args, "--keep-images"]) == 0
    table = capsys.readouterr().out
    assert "orb_default (cal.)" in table and "orb_seed (cal.)" in table and "sift" not in table
    metrics = json.loads((out / "report" / "metrics.json").read_text())
    assert metrics["results"]["orb_default"]["n"] == 16
    assert (out / "report" / "report.html").is_file() and (out / "report" / "arrows_orb_default.png").is_file()
    assert (out / "data" / "map" / "index.csv").is_file()
    # a second run reuses the kept images, then removes them
    assert main(args) == 0
    assert not (out / "data").exists()


def test_demo_help_explains_every_option(capsys):
    try:
        main(["demo", "--help"])
    except SystemExit:
        pass
    text = capsys.readouterr().out
    for option in ("--detector", "--seed", "--keep-images"):
        line = next(line for line in text.splitlines() if line.strip().startswith(option))
        assert len(line.split()) > 2 or option == "--keep-images", line
    assert "keep the rendered images" in text and "seed of the rendered scene" in text and "default orb" in text
