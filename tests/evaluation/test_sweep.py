"""``viscompass.evaluation.sweep``: cells computed as ``eval``/``eval-track`` do, resumed, the same on Dask."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

from tests.support.sweeps import results, write_sequence, write_spec, write_test_set
from viscompass.evaluation.protocol import EvalOptions, evaluate_folders
from viscompass.evaluation.sweep import COLUMNS, run_sweep


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, panorama, small_camera, small_map_dataset):
    root = tmp_path_factory.mktemp("sweep")
    test_set = write_test_set(root / "test", panorama, small_camera)
    sequence = write_sequence(root / "seq")
    return small_map_dataset, test_set, sequence


@pytest.fixture(scope="module")
def serial(tmp_path_factory, inputs):
    """The sweep run in process (the reference)."""
    root = tmp_path_factory.mktemp("serial")
    spec = write_spec(root / "spec.yaml", *inputs)
    return spec, root / "out", run_sweep(spec, root / "out", workers=0)


def test_a_cell_is_what_eval_computes_for_that_setting(tmp_path, inputs, serial):
    map_set, test_set, _ = inputs
    _, out, run = serial
    assert not run.failed and len(run.computed) == 6 and not run.reused
    row = next(r for r in run.rows if r["features"] == 400 and r["ratio"] == 0.8)
    alone = evaluate_folders(
        map_set, test_set, tmp_path / "eval", options=EvalOptions(detectors=("orb",), estimators=("default",), features=400)
    )
    expected = json.loads((tmp_path / "eval" / "metrics.json").read_text())["results"]["orb_default"]
    for key in ("n", "tp_share", "fp_share", "answered", "median_error_deg", "within_45"):
        assert row[key] == expected[key], key
    cell = json.loads((out / "cells" / row["cell"] / "metrics.json").read_text())
    assert cell["results"]["orb_default"]["tp_share"] == expected["tp_share"]
    assert (out / "cells" / row["cell"] / "predictions.csv").read_text() == (
        tmp_path / "eval" / "predictions_orb_default.csv"
    ).read_text()
    assert alone.runs[0].scores is not None


def test_results_table_report_and_track_cells(inputs, serial):
    _, out, run = serial
    rows = results(out / "results.csv")
    assert list(rows[0]) == [
        c for c in COLUMNS if c not in {"detect_ms", "match_ms", "estimate_ms", "fps", "map_s", "predict_s", "cell_s"}
    ]
    assert [(r["kind"], r["features"], r["ratio"], r["method"]) for r in rows] == [
        ("eval", "200", "0.7", ""), ("eval", "200", "0.8", ""), ("eval", "400", "0.7", ""), ("eval", "400", "0.8", ""),
        ("track", "", "", "pl"), ("track", "", "", "phase"),
    ]  # fmt: skip
    track = [r for r in run.rows if r["kind"] == "track"]
    assert all(r["frames"] == 10 and r["mean_abs_deg"] < 2.0 for r in track), track
    page = (out / "report.html").read_text()
    assert page.count("<img") == 4 and "TP / FP against the ratio threshold" in page and "Error against feature count" in page


def test_a_rerun_computes_only_the_missing_or_changed_cells(tmp_path, inputs, serial):
    spec, out, first = serial
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    again = run_sweep(spec, copy, workers=0)
    assert again.computed == [] and sorted(again.reused) == sorted(first.computed)
    assert results(copy / "results.csv") == results(out / "results.csv")
    gone = first.rows[2]["cell"]
    shutil.rmtree(copy / "cells" / gone)  # as if the sweep had been killed before this cell finished
    (copy / "cells" / first.rows[0]["cell"] / "metrics.json").write_text("{")  # a damaged file is not a result
    resumed = run_sweep(spec, copy, workers=0)
    assert sorted(resumed.computed) == sorted([gone, first.rows[0]["cell"]])
    assert results(copy / "results.csv") == results(out / "results.csv")


def test_changed_inputs_or_settings_change_the_cell(tmp_path, inputs, serial):
    map_set, test_set, sequence = inputs
    _, _, first = serial
    changed = tmp_path / "test"
    shutil.copytree(test_set, changed)
    image = cv2.imread(str(changed / "0000.png"))
    cv2.imwrite(str(changed / "0000.png"), np.ascontiguousarray(image[:, ::-1]))
    spec = write_spec(tmp_path / "spec.yaml", map_set, changed, sequence, extra="")
    out = tmp_path / "out"
    shutil.copytree(serial[1], out)
    run = run_sweep(spec, out, workers=0, report=False)
    assert len(run.computed) == 4 and len(run.reused) == 2  # the eval cells read the changed test set
    assert not set(run.computed) & {r["cell"] for r in first.rows}


def test_a_bad_cell_fails_alone(tmp_path, inputs):
    map_set, test_set, _ = inputs
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        f"datasets:\n  - {{name: good, map_set: {map_set}, test_set: {test_set}}}\n"
        f"  - {{name: bad, map_set: {map_set}, test_set: {tmp_path / 'missing'}}}\ngrid: {{features: 200}}\n"
    )
    warnings: list[str] = []
    run = run_sweep(spec, tmp_path / "out", workers=0, warn=warnings.append, report=False)
    assert [r["status"] for r in run.rows] == ["ok", "failed"]
    assert len(run.failed) == 1 and any("missing" in w and "failed" in w for w in warnings)


def test_two_local_workers_give_the_serial_results(tmp_path, serial):
    spec, out, _ = serial
    parallel = run_sweep(spec, tmp_path / "out", workers=2, report=False)
    assert len(parallel.computed) == 6 and not parallel.failed
    assert results(tmp_path / "out" / "results.csv") == results(out / "results.csv")
    for row in parallel.rows:
        name = "predictions.csv" if row["kind"] == "eval" else "track.csv"
        assert (tmp_path / "out" / "cells" / row["cell"] / name).read_bytes() == (out / "cells" / row["cell"] / name).read_bytes()
