"""``viscompass.evaluation.demo``: the rendered hall evaluated end to end, without the CLI (reduced grid)."""

from __future__ import annotations

import json

import pytest

from viscompass.errors import ViscompassError
from viscompass.evaluation import run_demo


def test_run_demo_renders_evaluates_and_then_reuses_the_hall(tmp_path):
    out = tmp_path / "demo"
    infos: list[str] = []
    options = dict(grid=(2, 2), headings=4, size=(240, 180), detectors=["orb", "orb"], info=infos.append)
    demo = run_demo(out, **options)
    assert not demo.reused and demo.report == out / "report" and infos == []
    assert sorted((run.detector, run.estimator) for run in demo.runs) == [("orb", "default"), ("orb", "seed")]
    metrics = json.loads((out / "report" / "metrics.json").read_text())
    assert metrics["results"]["orb_default"]["n"] == 16
    assert json.loads((out / "data" / "demo.json").read_text())["grid"] == [2, 2]
    again = run_demo(out, **options)
    assert again.reused and infos == [f"reusing the rendered hall in {out / 'data'}"]


def test_run_demo_needs_two_headings(tmp_path):
    with pytest.raises(ViscompassError, match="at least 2 headings"):
        run_demo(tmp_path, headings=1)
    assert not (tmp_path / "data").exists()
