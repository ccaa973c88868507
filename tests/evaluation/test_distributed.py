"""``viscompass.evaluation.distributed`` on a real Dask cluster: a ``dask scheduler`` and two
``dask worker`` processes started here on 127.0.0.1 (no dashboard, bounded, stopped at the end)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import viscompass
from tests.support.sweeps import results, write_spec, write_test_set
from viscompass.absolute import AbsoluteCompass
from viscompass.absolute.mapfile import load_map
from viscompass.errors import ViscompassError
from viscompass.evaluation.distributed import InProcess, chunks, open_executor
from viscompass.evaluation.predict_run import collect_inputs, predict_inputs
from viscompass.evaluation.protocol import EvalOptions, evaluate_folders
from viscompass.evaluation.sweep import run_sweep

pytest.importorskip("distributed")
START_TIMEOUT_S = 60


def _spawn(args: list[str], env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """(scheduler address, the worker processes)."""
    root = tmp_path_factory.mktemp("dask")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(Path(viscompass.__file__).parents[1]), env.get("PYTHONPATH", "")])
    info = root / "scheduler.json"
    procs = [
        _spawn(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(info), "--idle-timeout", "300"],
            env,
        )
    ]  # fmt: skip
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not info.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(
                _spawn(
                    [sys.executable, "-m", "distributed.cli.dask_worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                     "--no-nanny", "--no-dashboard", "--death-timeout", "30"],
                    env,
                )
            )  # fmt: skip
        from distributed import Client

        with Client(address, timeout=START_TIMEOUT_S) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        yield address, procs[1:]
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs:
            try:
                proc.wait(timeout=5)  # a scheduler with a worker lost may wait for it longer: then kill
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


@pytest.fixture(scope="module")
def sweep_inputs(tmp_path_factory, panorama, small_camera, small_map_dataset):
    root = tmp_path_factory.mktemp("inputs")
    spec = write_spec(root / "spec.yaml", small_map_dataset, write_test_set(root / "test", panorama, small_camera))
    serial = run_sweep(spec, root / "serial", workers=0, report=False)
    return spec, root / "serial", serial


def test_chunks_and_the_in_process_executor():
    assert [list(c) for c in chunks(list(range(7)), 3)] == [[0, 1, 2], [3, 4, 5], [6]]
    with open_executor(0) as executor:
        assert isinstance(executor, InProcess)
        calls: list[int] = []
        first = executor.submit(lambda: calls.append(1) or 20)
        second = executor.submit(lambda x: x + 1, first)
        assert calls == [] and second.result() == 21 and first.result() == 20 and calls == [1]


def test_a_sweep_on_a_scheduler_and_two_workers_gives_the_serial_results(tmp_path, cluster, sweep_inputs):
    address, _ = cluster
    spec, serial_out, _ = sweep_inputs
    run = run_sweep(spec, tmp_path / "out", scheduler=address, report=False)
    assert len(run.computed) == 4 and not run.failed
    assert results(tmp_path / "out" / "results.csv") == results(serial_out / "results.csv")
    for row in run.rows:
        assert (tmp_path / "out" / "cells" / row["cell"] / "predictions.csv").read_bytes() == (
            serial_out / "cells" / row["cell"] / "predictions.csv"
        ).read_bytes()


def test_eval_on_the_cluster_gives_the_in_process_metrics(tmp_path, cluster, small_map_dataset, sweep_inputs):
    address, _ = cluster
    test_set = sweep_inputs[0].parent / "test"
    options = EvalOptions(detectors=("orb",), estimators=("default", "seed"), features=200)
    here = evaluate_folders(small_map_dataset, test_set, tmp_path / "here", options=options)
    there = evaluate_folders(small_map_dataset, test_set, tmp_path / "there", options=options, scheduler=address)
    assert [r.scores for r in here.runs] == [r.scores for r in there.runs]
    for name in ("predictions_orb_default.csv", "predictions_orb_seed.csv"):
        assert (tmp_path / "here" / name).read_bytes() == (tmp_path / "there" / name).read_bytes()


def test_predict_on_the_cluster_gives_the_in_process_rows(cluster, orb_map_file, sweep_inputs):
    address, _ = cluster
    compass = AbsoluteCompass(load_map(orb_map_file))
    inputs = collect_inputs([str(sweep_inputs[0].parent / "test"), str(sweep_inputs[0].parent / "missing.png")])
    here_warnings: list[str] = []
    there_warnings: list[str] = []
    here = predict_inputs(compass, inputs, warn=here_warnings.append)
    there = predict_inputs(compass, inputs, warn=there_warnings.append, scheduler=address, chunk_frames=4)
    assert there.rows == here.rows and there.failed == here.failed == 1 and there_warnings == here_warnings
    with pytest.raises(ViscompassError, match="--debug-dir"):
        predict_inputs(compass, inputs, scheduler=address, debug_dir=Path("dbg"))


def test_a_worker_that_dies_has_its_tasks_rerun_on_the_other(tmp_path, cluster, sweep_inputs):
    address, workers = cluster
    spec, serial_out, _ = sweep_inputs
    killed: list[int] = []

    def progress(items, _desc, _total):
        for item in items:
            if not killed:  # the first task is back: the others are queued or running on both workers
                os.killpg(workers[0].pid, signal.SIGKILL)
                killed.append(workers[0].pid)
            yield item

    run = run_sweep(spec, tmp_path / "out", scheduler=address, progress=progress, report=False)
    assert killed and workers[0].wait(timeout=20) is not None
    assert len(run.computed) == 4 and not run.failed
    assert results(tmp_path / "out" / "results.csv") == results(serial_out / "results.csv")
