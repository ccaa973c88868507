"""``viscompass sweep`` on Dask: speed-up of 2 local workers over 1, resume after a kill, overhead
against ``eval`` alone, all measured in one run.

The data: the hall rendered as ``viscompass dataset render-hall`` does (10 x 7 grid, 16 headings:
1120 test views, the seed paper's protocol with fixed test headings), at ``--size``. The spec: 8
cells, ORB with 300 or 600 features x ratio 0.7 or 0.8 x the default and the seed estimator, in
tasks of 200 images.

1. The sweep on 1 local worker, then on 2 (fresh output folders): wall times; same rows (timings aside).
2. The overhead, interleaved ``--repeats`` times (default 3) after a warm-up of each: (a) a one-cell
   sweep (ORB, 300 features, the default estimator, calibrated) on 1 warm local worker: the cell's ``cell_s`` (its map, test-set
   tasks and other-scene views, on the worker); (b) ``eval`` of that cell alone without its files
   (:func:`~viscompass.evaluation.protocol.evaluate_runs`: map, predictions, other scenes,
   scores, calibration) in this process, with OpenCV on one thread as on a worker: wall time.
   Reported: the ratio of the medians, (a) / (b).
3. Resume: the 2-worker sweep started as a command, killed (its process group) once half the cells
   are written, run again: how many cells the rerun computed.

    python benchmarks/sweep.py -o benchmarks/results/sweep.json     # the full hall (minutes)
    python benchmarks/sweep.py --quick                              # a tiny hall: does it run?
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

from viscompass.evaluation.distributed import open_executor, single_threaded
from viscompass.evaluation.protocol import EvalOptions, eval_cameras, evaluate_runs
from viscompass.evaluation.sweep import TIMING_COLUMNS, run_sweep
from viscompass.io.dataset import load_dataset
from viscompass.synthetic.hall import render_hall_sets

SPEC = """datasets:
  - name: hall
    map_set: {map}
    test_set: {test}
grid:
  detector: orb
  features: [300, 600]
  ratio: [0.7, 0.8]
  estimator: [default, seed]
chunk_frames: 200
"""
#: The overhead's cell, alone in its sweep.
CELL = """datasets:
  - {{name: hall, map_set: {map}, test_set: {test}}}
grid: {{detector: orb, features: 300, ratio: 0.8, estimator: default, calibrate: true}}
chunk_frames: 200
"""


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _rows(out: Path) -> list[dict[str, str]]:
    import csv

    with open(out / "results.csv", newline="") as handle:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(handle)]


def _timed_sweep(spec: Path, out: Path, workers: int) -> tuple[float, list[dict]]:
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    run = run_sweep(spec, out, workers=workers, report=False)
    assert not run.failed, run.failed
    return time.perf_counter() - t0, run.rows


def _resume(spec: Path, out: Path, cells: int) -> dict[str, int]:
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "viscompass.cli", "-q", "sweep", str(spec), "-o", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while proc.poll() is None and len(list(out.glob("cells/*/metrics.json"))) < cells // 2:
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the command and its cluster's worker processes
        proc.wait()
    before = len(list(out.glob("cells/*/metrics.json")))
    rerun = run_sweep(spec, out, workers=2, report=False)
    return {"finished_before_kill": before, "computed_by_rerun": len(rerun.computed), "reused_by_rerun": len(rerun.reused)}


def _eval_alone_s(hall: Path) -> float:
    """Wall time of what ``eval`` computes for the overhead's cell, without writing its files."""
    map_set, test_set = load_dataset(hall / "map"), load_dataset(hall / "test")
    map_camera, test_camera = eval_cameras(map_set, test_set, None, None, None)
    options = EvalOptions(detectors=("orb",), estimators=("default",), features=300, calibrate=True)
    t0 = time.perf_counter()
    evaluate_runs(map_set, test_set, map_camera, test_camera, options, lambda items, _d, _t: items, lambda _m: None)
    return time.perf_counter() - t0


def _overhead(hall: Path, work: Path, repeats: int) -> dict[str, object]:
    """(a) the cell's ``cell_s`` in a sweep on one local worker and (b) eval alone in this process,
    interleaved ``repeats`` times after one warm-up of each: both warm, as the cells after a
    sweep's first are (the worker has imported everything and rendered the other scenes once)
    and as repeated evals in one process are, so the ratio is the sweep machinery's own cost."""
    spec = work / "cell.yaml"
    spec.write_text(CELL.format(map=hall / "map", test=hall / "test"))
    single_threaded()  # eval alone on one OpenCV thread, as each worker runs
    cell_s: list[float] = []
    eval_s: list[float] = []
    with open_executor(workers=1) as client:
        address = client.scheduler.address
        for k in range(-1, repeats):
            shutil.rmtree(work / f"cell{k}", ignore_errors=True)
            run = run_sweep(spec, work / f"cell{k}", scheduler=address, report=False)
            assert not run.failed, run.failed
            alone = _eval_alone_s(hall)
            if k >= 0:
                cell_s.append(float(run.rows[0]["cell_s"]))
                eval_s.append(alone)
    ratio = statistics.median(cell_s) / statistics.median(eval_s)
    return {"cell_s_1_worker": cell_s, "eval_alone_s": eval_s, "median_cell_over_eval": ratio}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("/tmp/viscompass-bench-sweep"))
    parser.add_argument("--size", default="320x240", help="image size WxH (default 320x240)")
    parser.add_argument("--quick", action="store_true", help="a tiny hall (3 x 2 grid, 4 headings, 160x120): a smoke test")
    parser.add_argument("--repeats", type=int, default=3, help="repetitions of the overhead's pair (default 3)")
    parser.add_argument("-o", "--output", type=Path, help="JSON results (a .txt beside it)")
    args = parser.parse_args()
    size = "160x120" if args.quick else args.size
    grid, headings = ((3, 2), 4) if args.quick else ((10, 7), 16)
    width, height = (int(v) for v in size.split("x"))
    hall = args.work / f"hall_{grid[0]}x{grid[1]}x{headings}_{size}"
    if not (hall / "test" / "index.csv").is_file():
        render_hall_sets(hall, grid=grid, headings=headings, size=(width, height), test_headings="fixed")
    spec = args.work / "spec.yaml"
    spec.write_text(SPEC.format(map=hall / "map", test=hall / "test"))
    load = {"start": _load()}
    one_s, one_rows = _timed_sweep(spec, args.work / "w1", 1)
    load["after_1_worker"] = _load()
    two_s, _ = _timed_sweep(spec, args.work / "w2", 2)
    load["after_2_workers"] = _load()
    same = _rows(args.work / "w1") == _rows(args.work / "w2")
    overhead = _overhead(hall, args.work, args.repeats)
    load["after_overhead"] = _load()
    resume = _resume(spec, args.work / "resume", len(one_rows))
    load["end"] = _load()
    ratio = overhead["median_cell_over_eval"]
    result = {
        "size": size,
        "test_views": one_rows[0]["n"],
        "cells": len(one_rows),
        "sweep_1_worker_s": one_s,
        "sweep_2_workers_s": two_s,
        "speedup_2_vs_1": one_s / two_s,
        "identical_rows": same,
        "overhead": overhead,
        "resume": resume,
        "load_average_1_5_15": load,
        "cores": os.cpu_count(),
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.output is not None:
        args.output.write_text(text + "\n")
        args.output.with_suffix(".txt").write_text(
            f"sweep of {result['cells']} cells x {result['test_views']} views ({size}): 1 worker {one_s:.1f} s, "
            f"2 workers {two_s:.1f} s, speed-up {one_s / two_s:.2f}x, identical rows: {same}\n"
            f"overhead: median cell_s on 1 worker / median eval alone (compute only), {args.repeats} interleaved "
            f"repetitions: {ratio:.3f}\nresume: {resume}\nload average: {load}\n"
        )


if __name__ == "__main__":
    main()
