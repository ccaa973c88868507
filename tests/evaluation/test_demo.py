"""``viscompass.evaluation.demo``: the rendered hall evaluated end to end, without the CLI (reduced grid)."""

from __future__ import annotations

import json

import pytest

from viscompass.errors import ViscompassError
from viscompass.evaluation import run_demo
from viscompass.evaluation.demo import DEMO_DETECTORS, DEMO_GRID, DEMO_HEADINGS, clean_report, demo_megabytes, demo_views

OPTIONS = dict(grid=(2, 2), headings=4, size=(240, 180))


def test_run_demo_renders_evaluates_and_then_reuses_kept_images(tmp_path):
    out = tmp_path / "demo"
    infos: list[str] = []
    demo = run_demo(out, **OPTIONS, detectors=["orb", "orb"], keep_images=True, info=infos.append)
    assert not demo.reused and demo.report == out / "report"
    assert infos == [f"rendering 20 views into {out / 'data'} (about 1 MB, kept for a rerun)"]
    assert sorted((run.detector, run.estimator) for run in demo.runs) == [("orb", "default"), ("orb", "seed")]
    metrics = json.loads((out / "report" / "metrics.json").read_text())
    assert metrics["results"]["orb_default"]["n"] == 16
    assert json.loads((out / "data" / "demo.json").read_text())["grid"] == [2, 2]
    infos.clear()
    again = run_demo(out, **OPTIONS, detectors=["orb"], keep_images=True, info=infos.append)
    assert again.reused and infos[0] == f"reusing the rendered hall in {out / 'data'}"
    assert infos[1] == f"removed the previous run's files from {out / 'report'}"


def test_run_demo_removes_its_images_and_a_previous_runs_report(tmp_path):
    out = tmp_path / "demo"
    report = out / "report"
    report.mkdir(parents=True)
    stale = [report / "predictions_sift_default.csv", report / "arrows_sift_seed.png", report / "map_sift.vcmap"]
    for path in stale:
        path.write_text("old")
    (report / "notes.txt").write_text("mine")
    demo = run_demo(out, **OPTIONS)
    assert not (out / "data").exists()  # the images are gone by default
    assert not any(path.exists() for path in stale) and (report / "notes.txt").read_text() == "mine"
    assert {run.detector for run in demo.runs} == {"orb"} and (report / "arrows_orb_default.png").is_file()


def test_clean_report_of_a_missing_folder_removes_nothing(tmp_path):
    assert clean_report(tmp_path / "none") == 0


def test_the_default_demo_is_small():
    # the budget: under 100 MB written; the view count is what sets the run time
    assert DEMO_DETECTORS == ("orb",)
    assert demo_views(DEMO_GRID, DEMO_HEADINGS) == 168
    assert demo_megabytes(DEMO_GRID, DEMO_HEADINGS, (640, 480)) < 100


def test_run_demo_needs_two_headings(tmp_path):
    with pytest.raises(ViscompassError, match="at least 2 headings"):
        run_demo(tmp_path, headings=1)
    assert not (tmp_path / "data").exists()
