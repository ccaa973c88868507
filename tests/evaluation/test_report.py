"""``viscompass.evaluation.report``: the summary table, the headline and a report page that reads,
checked by rendering it in headless Chromium as well as by parsing."""

from __future__ import annotations

import math
import re
import struct
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from tests.support.browser import layout, screenshot
from viscompass.evaluation import EvalOptions, evaluate_folders
from viscompass.evaluation.report import LEGEND, PAPER_FP, PAPER_TP, columns, headline, summary_table
from viscompass.synthetic.panorama import random_jitter, render_view

PAGE_WIDTH = 1000  # px: the report's max-width plus its margins


@pytest.fixture(scope="module")
def report(tmp_path_factory, panorama, small_camera, small_map_dataset):
    """A calibrated evaluation of both estimators on 16 views labelled with 4 field positions."""
    root = tmp_path_factory.mktemp("reporttest")
    rng = np.random.default_rng(3)
    lines = ["file,heading_deg,x,y"]
    for i in range(16):
        heading = float(rng.uniform(0, 360))
        cv2.imwrite(
            str(root / f"t{i:02d}.png"), render_view(panorama, small_camera, math.radians(heading), random_jitter(rng), rng)
        )
        lines.append(f"t{i:02d}.png,{heading:.3f},{(i % 2) * 2.0 - 1.0},{(i // 2 % 2) * 2.0 - 1.0}")
    (root / "index.csv").write_text("\n".join(lines) + "\n")
    options = EvalOptions(detectors=("orb",), features=300, calibrate=True)
    result = evaluate_folders(small_map_dataset, root, root / "report", options=options)
    return result, root / "report" / "report.html"


def test_the_headline_names_the_best_run_beside_the_papers_figures(report):
    result, page = report
    text = headline(result.runs, {"window_deg": 45.0, "threshold": 0.5})
    assert text.startswith("Best run: orb_") and "of 16 test views correct (within ±45°)" in text
    assert (PAPER_TP, PAPER_FP) == (0.57, 0.008) and "the seed paper reports 57% TP and 0.8% FP with SIFT" in text
    assert '<p class="headline">Best run: orb_' in page.read_text()


def test_columns_that_do_not_apply_are_left_out(report):
    result, page = report
    table = summary_table(result.runs)
    assert "pose" not in table and "pos err" not in table  # a bearing-only map
    head = table.splitlines()[0].split()
    assert head[:4] == ["run", "n", "TP", "FP"] and head[-1] == "fps"
    with_pose = SimpleNamespace(records=[SimpleNamespace(position=(0.0, 1.0))])
    assert [c[0] for c in columns([with_pose])][-3:] == ["pose", "pos err", "fps"]
    html = page.read_text()
    assert "<th>pose</th>" not in html and "<th>pos err</th>" not in html


def test_the_page_explains_its_marks_and_lists_the_parameters_as_a_table(report):
    _, page = report
    html = page.read_text()
    assert f"<dt>(cal.)</dt><dd>{LEGEND['(cal.)']}</dd>" in html
    for note in (
        "the dashed diagonal is chance",
        "red dashed line",
        "perfect calibration",
        "red circles",
        "black bars",
        "grey x",
    ):
        assert note in html, note
    setup = re.search(r"<table class='setup'>(.*?)</table>", html, re.S)
    assert setup and "<th>detectors</th><td>orb</td>" in setup.group(1) and "[" not in setup.group(1)
    assert html.index("<h2>Summary</h2>") < html.index("<h2>Figures</h2>") < html.index("<h2>Parameters</h2>")


def _png_size(path):
    width, height = struct.unpack(">II", path.read_bytes()[16:24])
    return width, height


def test_the_report_renders_within_the_page_width_in_chromium(report, tmp_path):
    result, page = report
    shot = screenshot(page, tmp_path / "report.png", PAGE_WIDTH, 1400)
    assert _png_size(shot) == (PAGE_WIDTH, 1400)
    assert len(np.unique(cv2.imread(str(shot)).reshape(-1, 3), axis=0)) > 50  # the page was drawn, not blank
    box = layout(page, PAGE_WIDTH, tmp_path)
    assert box["scroll_width"] <= box["width"]  # nothing scrolls sideways
    assert len(box["images"]) == 5 + len(result.runs)  # ROC, confusion, error, reliability, rate, an arrow field per run
    for image in box["images"]:
        assert image["complete"] and image["natural"] > 0, image["alt"]
        assert image["left"] >= 0 and image["right"] <= box["width"], image  # no figure overflows the page
    assert 2000 < box["height"] < 6000, box["height"]
