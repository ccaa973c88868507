"""``viscompass.evaluation.distributed`` on a real Dask cluster: the session's ``dask scheduler``
and two ``dask worker`` processes on 127.0.0.1 (``tests/support/cluster.py``)."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from tests.support.cluster import spawn_worker, stop, wait_for_workers
from tests.support.sweeps import eval_alone, results
from viscompass.absolute import AbsoluteCompass
from viscompass.absolute.mapfile import load_map
from viscompass.errors import ViscompassError
from viscompass.evaluation.distributed import InProcess, chunks, open_executor, predict_chunk, worker_compasses
from viscompass.evaluation.predict_run import PredictInterrupted, collect_inputs, predict_inputs
from viscompass.evaluation.protocol import EvalOptions, evaluate_folders
from viscompass.evaluation.runner import run_detector
from viscompass.evaluation.sweep import run_sweep

pytest.importorskip("distributed")


def test_chunks_and_the_in_process_executor():
    assert [list(c) for c in chunks(list(range(7)), 3)] == [[0, 1, 2], [3, 4, 5], [6]]
    with open_executor(0) as executor:
        assert isinstance(executor, InProcess)
        calls: list[int] = []
        first = executor.submit(lambda: calls.append(1) or 20)
        second = executor.submit(lambda x: x + 1, first)
        assert calls == [] and second.result() == 21 and first.result() == 20 and calls == [1]


def test_a_workers_tasks_on_one_map_share_its_compasses_and_their_records(orb_map_file, sweep_inputs, small_camera):
    """A worker builds a map's compasses (training their search index) once, not once per task,
    and the records are those of one serial run; another map object gets compasses of its own."""
    from dataclasses import replace

    from viscompass.io.dataset import load_dataset

    fmap = load_map(orb_map_file)
    test = load_dataset(sweep_inputs[1])
    estimators = ("default", "seed")
    first = worker_compasses(fmap, estimators, small_camera, None)
    assert worker_compasses(fmap, estimators, small_camera, None) is first
    assert worker_compasses(load_map(orb_map_file), estimators, small_camera, None) is not first
    halves = [test.entries[:3], test.entries[3:]]
    parts = [predict_chunk(fmap, replace(test, entries=tuple(h)), estimators, small_camera, None)[0] for h in halves]
    serial = run_detector(fmap, test, estimators, small_camera)
    untimed = lambda records: [replace(r, detect_s=0.0, match_s=0.0, estimate_s=0.0) for r in records]  # noqa: E731
    for i, run in enumerate(serial):
        assert untimed(parts[0][i] + parts[1][i]) == untimed(run.records)


def test_eval_on_the_cluster_gives_the_in_process_records(dask_cluster, sweep_inputs):
    address, _ = dask_cluster
    map_set, test_set, _ = sweep_inputs
    options = EvalOptions(detectors=("orb",), estimators=("default", "seed"), features=200, other_scenes=False)
    here = eval_alone(map_set, test_set, options)
    with open_executor(scheduler=address) as executor:
        there = eval_alone(map_set, test_set, options, executor)
    assert [r.scores for r in here.runs] == [r.scores for r in there.runs]
    assert [r.prediction_rows() for r in here.runs] == [r.prediction_rows() for r in there.runs]


def test_ctrl_c_during_eval_on_the_cluster_stops_it_without_a_report(tmp_path, dask_cluster, sweep_inputs):
    address, _ = dask_cluster
    map_set, test_set, _ = sweep_inputs

    def interrupt_at_the_first_image(items, _desc, _total):
        for _ in items:
            raise KeyboardInterrupt  # main() turns it into "viscompass: interrupted", exit 130
        yield from ()

    options = EvalOptions(detectors=("orb",), estimators=("default",), features=200, other_scenes=False)
    with pytest.raises(KeyboardInterrupt):
        evaluate_folders(
            map_set, test_set, tmp_path / "report", options=options, scheduler=address, progress=interrupt_at_the_first_image
        )
    assert not (tmp_path / "report" / "report.html").exists()


def test_predict_on_the_cluster_gives_the_in_process_rows(dask_cluster, orb_map_file, sweep_inputs):
    address, _ = dask_cluster
    compass = AbsoluteCompass(load_map(orb_map_file))
    test_set = sweep_inputs[1]
    inputs = collect_inputs([str(test_set), str(test_set.parent / "missing.png")])
    here_warnings: list[str] = []
    there_warnings: list[str] = []
    here = predict_inputs(compass, inputs, warn=here_warnings.append)
    there = predict_inputs(compass, inputs, warn=there_warnings.append, scheduler=address, chunk_frames=4)
    assert there.rows == here.rows and there.failed == here.failed == 1 and there_warnings == here_warnings
    with pytest.raises(ViscompassError, match="--debug-dir"):
        predict_inputs(compass, inputs, scheduler=address, debug_dir=Path("dbg"))

    def interrupt_after_the_first_task(items, _desc, _total):
        for k, item in enumerate(items):
            if k == 2:  # the first task's 2 rows are back
                raise KeyboardInterrupt
            yield item

    with pytest.raises(PredictInterrupted) as stop_info:
        predict_inputs(compass, inputs, scheduler=address, chunk_frames=2, progress=interrupt_after_the_first_task)
    kept = stop_info.value.run.rows  # the rows of the one or two tasks finished, in input order
    tasks = [here.rows[i : i + 2] for i in range(0, len(here.rows), 2)]
    assert 2 <= len(kept) <= 4 and kept == [row for part in tasks if part[0] in kept for row in part]


def test_a_worker_that_dies_has_its_tasks_rerun_on_the_others(tmp_path, dask_cluster, sweep_serial):
    address, _ = dask_cluster
    spec, serial_out, _ = sweep_serial
    doomed = spawn_worker(address)  # a third worker, killed in the middle of the sweep
    try:
        wait_for_workers(address, 3)
        killed: list[int] = []

        def progress(items, _desc, _total):
            for item in items:
                if not killed:  # the first task is back: the others are queued or running on the three workers
                    os.killpg(doomed.pid, signal.SIGKILL)
                    killed.append(doomed.pid)
                yield item

        run = run_sweep(spec, tmp_path / "out", scheduler=address, progress=progress, report=False)
        assert killed and doomed.wait(timeout=20) is not None
    finally:
        stop([doomed])
    assert len(run.computed) == 7 and not run.failed
    assert results(tmp_path / "out" / "results.csv") == results(serial_out / "results.csv")
