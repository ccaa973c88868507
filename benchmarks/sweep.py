"""``viscompass sweep`` on Dask: speed-up of 2 local workers over 1, resume after a kill, overhead
against ``eval`` alone, all measured in one run.

The data: the hall rendered as ``viscompass dataset render-hall`` does (10 x 7 grid, 16 headings:
1120 test views, the seed paper's protocol with fixed test headings), at ``--size``. The spec: 8
cells, ORB with 300 or 600 features x ratio 0.7 or 0.8 x the default and the seed estimator, in
tasks of 200 images.

1. ``eval`` alone for one cell (``evaluate_folders``, ORB, 300 features, default estimator): wall time.
2. The sweep on 1 local worker, then on 2 (fresh output folders): wall times; same rows (timings aside).
3. The overhead: that cell's ``cell_s`` (map + its tasks, on the worker) in the 1-worker sweep against 1.
4. Resume: the 2-worker sweep started as a command, killed (its process group) once half the cells
   are written, run again: how many cells the rerun computed.

    python benchmarks/sweep.py -o benchmarks/results/sweep.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from viscompass.evaluation.protocol import EvalOptions, evaluate_folders
from viscompass.evaluation.sweep import TIMING_COLUMNS, run_sweep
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("/tmp/viscompass-bench-sweep"))
    parser.add_argument("--size", default="320x240", help="image size WxH (default 320x240)")
    parser.add_argument("-o", "--output", type=Path, help="JSON results (a .txt beside it)")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    hall = args.work / f"hall_{args.size}"
    if not (hall / "test" / "index.csv").is_file():
        render_hall_sets(hall, grid=(10, 7), headings=16, size=(width, height), test_headings="fixed")
    spec = args.work / "spec.yaml"
    spec.write_text(SPEC.format(map=hall / "map", test=hall / "test"))
    load = {"start": _load()}
    t0 = time.perf_counter()
    evaluate_folders(
        hall / "map",
        hall / "test",
        args.work / "eval",
        options=EvalOptions(detectors=("orb",), estimators=("default",), features=300),
    )
    eval_s = time.perf_counter() - t0
    one_s, one_rows = _timed_sweep(spec, args.work / "w1", 1)
    load["after_1_worker"] = _load()
    two_s, _ = _timed_sweep(spec, args.work / "w2", 2)
    load["after_2_workers"] = _load()
    same = _rows(args.work / "w1") == _rows(args.work / "w2")
    cell = next(r for r in one_rows if r["features"] == 300 and r["ratio"] == 0.8 and r["estimator"] == "default")
    resume = _resume(spec, args.work / "resume", len(one_rows))
    load["end"] = _load()
    result = {
        "size": args.size,
        "test_views": cell["n"],
        "cells": len(one_rows),
        "sweep_1_worker_s": one_s,
        "sweep_2_workers_s": two_s,
        "speedup_2_vs_1": one_s / two_s,
        "identical_rows": same,
        "eval_alone_s": eval_s,
        "cell_s_in_1_worker_sweep": cell["cell_s"],
        "cell_over_eval": cell["cell_s"] / eval_s,
        "resume": resume,
        "load_average_1_5_15": load,
        "cores": os.cpu_count(),
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.output is not None:
        args.output.write_text(text + "\n")
        args.output.with_suffix(".txt").write_text(
            f"sweep of {result['cells']} cells x {result['test_views']} views ({args.size}): 1 worker {one_s:.1f} s, "
            f"2 workers {two_s:.1f} s, speed-up {one_s / two_s:.2f}x, identical rows: {same}\n"
            f"eval alone (1 cell) {eval_s:.1f} s; that cell in the 1-worker sweep {cell['cell_s']:.1f} s "
            f"({cell['cell_s'] / eval_s:.2f}x)\nresume: {resume}\nload average: {load}\n"
        )


if __name__ == "__main__":
    main()
