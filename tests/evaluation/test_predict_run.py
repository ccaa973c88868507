"""``viscompass.evaluation.predict_run``: images and dataset folders against a map, without the CLI."""

from __future__ import annotations

import math

import cv2
import pytest

from tests.support.datasets import write_dataset
from tests.support.maps import make_map
from viscompass.absolute import AbsoluteCompass
from viscompass.errors import ViscompassError
from viscompass.evaluation.predict_run import PredictInput, PredictInterrupted, collect_inputs, predict_inputs
from viscompass.synthetic.panorama import render_view

HEADINGS = [40.0, 160.0, 280.0]


@pytest.fixture(scope="module")
def compass(panorama, small_camera):
    return AbsoluteCompass(make_map(panorama, small_camera, [22.5 * i for i in range(16)]), camera=small_camera)


@pytest.fixture(scope="module")
def folder(tmp_path_factory, panorama, small_camera):
    images = [render_view(panorama, small_camera, math.radians(h)) for h in HEADINGS]
    return write_dataset(tmp_path_factory.mktemp("test"), images, HEADINGS)


def test_collect_inputs_expands_folders_and_prefixes_them_among_several(folder, tmp_path):
    assert [i.label for i in collect_inputs([str(folder)])] == ["0000.png", "0001.png", "0002.png"]
    image = str(folder / "0001.png")
    labels = [i.label for i in collect_inputs([str(folder) + "/", image])]
    assert labels == [f"{folder}/0000.png", f"{folder}/0001.png", f"{folder}/0002.png", image]
    missing = collect_inputs([str(tmp_path / "missing.png")])
    assert missing == [PredictInput(str(tmp_path / "missing.png"), tmp_path / "missing.png")]
    with pytest.raises(ViscompassError, match="folder without index.csv"):
        collect_inputs([str(tmp_path)])


def test_predict_inputs_gives_a_row_per_input_and_counts_the_failures(compass, folder, tmp_path):
    warnings: list[str] = []
    inputs = [*collect_inputs([str(folder)]), PredictInput("missing.png", tmp_path / "missing.png")]
    run = predict_inputs(compass, inputs, warn=warnings.append)
    assert [r.file for r in run.rows] == ["0000.png", "0001.png", "0002.png", "missing.png"]
    for row, truth in zip(run.rows, HEADINGS):
        assert row.heading_deg is not None and abs((row.heading_deg - truth + 180) % 360 - 180) < 10
        assert row.matches > 0 and row.estimator
    assert run.rows[-1].heading_deg is None and run.failed == 1 and run.debug_failed == 0
    assert len(warnings) == 1 and warnings[0].startswith("missing.png: ")


def test_debug_images_get_unique_names(compass, folder, tmp_path):
    image = folder / "0000.png"
    inputs = [PredictInput("a/x.png", image), PredictInput("b/x.png", image)]
    seen: list[tuple[str, int]] = []

    def progress(items, desc, total):
        seen.append((desc, total))
        return iter(items)

    run = predict_inputs(compass, inputs, debug_dir=tmp_path / "debug", progress=progress)
    assert seen == [("predict", 2)] and run.failed == 0
    assert sorted(p.name for p in (tmp_path / "debug").iterdir()) == ["x.png", "x_2.png"]
    assert cv2.imread(str(tmp_path / "debug" / "x.png")) is not None


def interrupt_after(n):
    """A progress callback that lets ``n`` items through, then raises KeyboardInterrupt (Ctrl-C)."""

    def progress(items, desc, total):
        for k, item in enumerate(items):
            if k == n:
                raise KeyboardInterrupt
            yield item

    return progress


def test_an_interrupt_carries_the_finished_rows(compass, folder):
    inputs = collect_inputs([str(folder)])
    with pytest.raises(PredictInterrupted) as caught:
        predict_inputs(compass, inputs, progress=interrupt_after(2))
    assert isinstance(caught.value, KeyboardInterrupt)
    assert [r.file for r in caught.value.run.rows] == ["0000.png", "0001.png"]
    assert all(r.heading_deg is not None for r in caught.value.run.rows)
