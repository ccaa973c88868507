"""``viscompass.evaluation.sweep``: cells computed as ``eval``/``eval-track`` do, resumed, the same on Dask.

The inputs and the serial reference run are the session's (``tests/evaluation/conftest.py``).
"""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

from tests.support.sweeps import eval_alone, results, write_spec
from viscompass.evaluation.protocol import EvalOptions
from viscompass.evaluation.report import metrics_dict
from viscompass.evaluation.sweep import COLUMNS, run_sweep
from viscompass.io.predictions import save_rows

#: Measured per run, not computed.
TIMING_KEYS = {"detect_ms", "match_ms", "estimate_ms", "fps"}


def _results(metrics: dict) -> dict:
    """The one run of a metrics.json (eval's or a cell's) without its timings, NaN as None."""
    (scores,) = metrics["results"].values()
    return json.loads(json.dumps({k: v for k, v in scores.items() if k not in TIMING_KEYS}).replace("NaN", "null"))


def test_a_cell_is_what_eval_computes_for_those_settings_calibrated_or_not(tmp_path, sweep_inputs, sweep_serial):
    map_set, test_set, _ = sweep_inputs
    _, out, run = sweep_serial
    assert not run.failed and len(run.computed) == 7 and not run.reused
    options = EvalOptions(detectors=("orb",), estimators=("default",), features=200, calibrate=True)
    (alone,) = eval_alone(map_set, test_set, options).runs
    assert alone.calibration is not None and len(alone.other_scenes) > 0  # calibrated with other scenes' views
    calibrated = next(r for r in run.rows if r["calibrate"])
    plain = next(r for r in run.rows if r["features"] == 200 and r["ratio"] == 0.8 and not r["calibrate"])
    cell = json.loads((out / "cells" / calibrated["cell"] / "metrics.json").read_text())
    expected = metrics_dict([alone], {"window_deg": 45.0})  # as eval writes it
    assert _results(cell) == _results(expected)
    assert cell["setup"]["other_scene_views"] == len(alone.other_scenes)
    for key in ("n", "tp_share", "fp_share", "answered", "median_error_deg", "within_45"):
        assert calibrated[key] == expected["results"]["orb_default"][key], key
        assert plain[key] == expected["results"]["orb_default"]["raw_confidence_scores"][key], key
    save_rows(tmp_path / "eval.csv", alone.prediction_rows(), details=True)
    assert (out / "cells" / calibrated["cell"] / "predictions.csv").read_bytes() == (tmp_path / "eval.csv").read_bytes()


def test_results_table_report_and_track_cells(sweep_serial):
    _, out, run = sweep_serial
    rows = results(out / "results.csv")
    assert list(rows[0]) == [
        c for c in COLUMNS if c not in {"detect_ms", "match_ms", "estimate_ms", "fps", "map_s", "predict_s", "cell_s"}
    ]
    assert [(r["kind"], r["features"], r["ratio"], r["calibrate"], r["method"]) for r in rows] == [
        ("eval", "200", "0.7", "False", ""), ("eval", "200", "0.8", "False", ""), ("eval", "400", "0.7", "False", ""),
        ("eval", "400", "0.8", "False", ""), ("eval", "200", "0.8", "True", ""),
        ("track", "", "", "", "pl"), ("track", "", "", "", "phase"),
    ]  # fmt: skip
    track = [r for r in run.rows if r["kind"] == "track"]
    assert all(r["frames"] == 10 and r["mean_abs_deg"] < 2.0 for r in track), track
    page = (out / "report.html").read_text()
    assert page.count("<img") == 4 and "TP / FP against the ratio threshold" in page and "Error against feature count" in page


def test_results_parquet_holds_the_rows_of_results_csv(sweep_serial):
    pq = pytest.importorskip("pyarrow.parquet")
    _, out, run = sweep_serial
    assert run.files["results.parquet"] == out / "results.parquet"
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert list(table[0]) == list(COLUMNS)
    text = results(out / "results.csv", timing=True)
    assert len(table) == len(text) == 7
    for parquet_row, csv_row in zip(table, text):
        assert {k: "" if v is None else repr(v) if isinstance(v, float) else str(v) for k, v in parquet_row.items()} == csv_row


def test_a_rerun_computes_only_the_missing_or_changed_cells(tmp_path, sweep_serial):
    spec, out, first = sweep_serial
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    gone = first.rows[2]["cell"]
    shutil.rmtree(copy / "cells" / gone)  # as if the sweep had been killed before this cell finished
    (copy / "cells" / first.rows[0]["cell"] / "metrics.json").write_text("{")  # a damaged file is not a result
    resumed = run_sweep(spec, copy, workers=0, report=False)
    assert sorted(resumed.computed) == sorted([gone, first.rows[0]["cell"]]) and len(resumed.reused) == 5
    assert results(copy / "results.csv") == results(out / "results.csv")
    again = run_sweep(spec, copy, workers=0, report=False)
    assert again.computed == [] and sorted(again.reused) == sorted(first.computed)


def test_changed_inputs_or_settings_change_the_cell(tmp_path, sweep_inputs, sweep_serial):
    map_set, test_set, sequence = sweep_inputs
    _, out, first = sweep_serial
    changed = tmp_path / "test"
    shutil.copytree(test_set, changed)
    image = cv2.imread(str(changed / "0000.png"))
    cv2.imwrite(str(changed / "0000.png"), np.ascontiguousarray(image[:, ::-1]))
    grid = "  detector: orb\n  features: 200\n  ratio: [0.7, 0.75]\n"  # 0.7: the test set changed; 0.75: a new setting
    spec = write_spec(tmp_path / "spec.yaml", map_set, changed, sequence, grid=grid)
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    run = run_sweep(spec, copy, workers=0, report=False)
    assert len(run.computed) == 2 and len(run.reused) == 2  # the eval cells read the changed test set
    assert not set(run.computed) & {r["cell"] for r in first.rows}


def test_a_bad_cell_fails_alone(tmp_path, sweep_inputs):
    map_set, test_set, _ = sweep_inputs
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        f"datasets:\n  - {{name: good, map_set: {map_set}, test_set: {test_set}}}\n"
        f"  - {{name: bad, map_set: {map_set}, test_set: {tmp_path / 'missing'}}}\ngrid: {{features: 200}}\n"
    )
    warnings: list[str] = []
    run = run_sweep(spec, tmp_path / "out", workers=0, warn=warnings.append, report=False)
    assert [r["status"] for r in run.rows] == ["ok", "failed"]
    assert len(run.failed) == 1 and any("missing" in w and "failed" in w for w in warnings)


def test_a_cluster_gives_the_serial_results_byte_for_byte(tmp_path, dask_cluster, sweep_serial):
    address, _ = dask_cluster
    spec, out, _ = sweep_serial
    parallel = run_sweep(spec, tmp_path / "out", scheduler=address, report=False)
    assert len(parallel.computed) == 7 and not parallel.failed
    assert results(tmp_path / "out" / "results.csv") == results(out / "results.csv")
    for row in parallel.rows:
        name = "predictions.csv" if row["kind"] == "eval" else "track.csv"
        here, there = out / "cells" / row["cell"], tmp_path / "out" / "cells" / row["cell"]
        assert (there / name).read_bytes() == (here / name).read_bytes()
        if row["kind"] == "eval":
            assert _results(json.loads((there / "metrics.json").read_text())) == _results(
                json.loads((here / "metrics.json").read_text())
            )
