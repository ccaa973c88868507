"""The compass's CPU per 640x480 frame by stage, against a baseline tree in the same run.

``AbsoluteCompass.predict`` on the courtyard frames of the ROS benchmarks (``common.courtyard``:
a 16-view compacted ORB map, game-like views), as ``detect`` (ORB, the rays) and
``predict_features``, the latter split into the descriptor search (faiss) and the rest (ratio
test, votes, estimator). Each tree (this one and ``--baseline-src``, e.g. the base commit
checked out elsewhere) runs in its own process on the same map file and frames, alternating
``--repeats`` times. Reported per tree: the per-frame CPU time (``time.thread_time``, median
over frames, then the median and the least over repeats, ms) of detection, search, the rest
and in all; and the largest difference between the two trees' headings, confidences and
heading stds frame by frame (0 when a change is a pure speed-up). ``thread_time`` is the
calling thread's: work a tree hands to other threads (ORB's levels, split searches) is not in it.

    python benchmarks/compass_cpu.py --baseline-src ../base/src [--frames 60] [--repeats 3] [-o results/compass_cpu.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import courtyard, report_json  # noqa: E402
from viscompass.absolute import save_map  # noqa: E402


def run_tree(map_path: str, frames_path: str, passes: int = 2) -> dict[str, object]:
    """Time the installed ``viscompass``'s compass on the frames: per-frame CPU (ms) of each
    stage (the median over ``passes``), and the answers (heading, confidence, heading std)."""
    from viscompass.absolute import AbsoluteCompass, load_map
    from viscompass.matching import Neighbours

    compass = AbsoluteCompass(load_map(map_path))
    images = list(np.load(frames_path))
    searched = [0.0]  # CPU in the descriptor search (faiss), inside predict_features
    knn = compass.index.knn

    def timed_knn(query: np.ndarray, *, k: int = 2) -> Neighbours:
        c0 = time.thread_time()
        try:
            return knn(query, k=k)
        finally:
            searched[0] += time.thread_time() - c0

    compass.index.knn = timed_knn  # type: ignore[method-assign]
    for image in images[:5]:  # warm-up: caches, the index's first searches
        compass.predict(image)
    detect: list[list[float]] = []
    search: list[list[float]] = []
    rest: list[list[float]] = []
    answers: list[list[float]] = []
    for _ in range(passes):
        d, s, r = [], [], []
        answers = []
        for image in images:
            c0 = time.thread_time()
            found = compass.detect(image)
            c1 = time.thread_time()
            searched[0] = 0.0
            p = compass.predict_features(found)
            c2 = time.thread_time()
            d.append(c1 - c0)
            s.append(searched[0])
            r.append(c2 - c1 - searched[0])
            e = p.estimate
            answers.append([math.nan if e.heading is None else e.heading, e.confidence, e.heading_std])
        detect.append(d)
        search.append(s)
        rest.append(r)
    d_ms, s_ms, r_ms = (np.median(x, axis=0) * 1e3 for x in (detect, search, rest))
    return {
        "detect_ms_median": round(float(np.median(d_ms)), 3),
        "search_ms_median": round(float(np.median(s_ms)), 3),
        "rest_ms_median": round(float(np.median(r_ms)), 3),
        "total_ms_median": round(float(np.median(d_ms + s_ms + r_ms)), 3),
        "answers": answers,  # compared between the trees, then dropped
    }


def _child(src: Path, map_path: Path, frames_path: Path) -> dict[str, object]:
    env = {**os.environ, "PYTHONPATH": f"{src}{os.pathsep}{REPO}"}
    call = f"run_tree({str(map_path)!r}, {str(frames_path)!r})"
    code = f"import json; from benchmarks.compass_cpu import run_tree; print(json.dumps({call}))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, cwd=REPO)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _difference(a: np.ndarray, b: np.ndarray) -> float:
    """The largest absolute difference of two answer columns (inf where only one is NaN or inf)."""
    finite = np.isfinite(a)
    if not np.array_equal(finite, np.isfinite(b)) or not np.array_equal(a[~finite], b[~finite], equal_nan=True):
        return math.inf
    return float(np.max(np.abs(a[finite] - b[finite]), initial=0.0))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-src", type=Path, required=True, help="src folder of the baseline tree")
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    trees = {"this": REPO / "src", "baseline": args.baseline_src.resolve()}
    _, fmap, images, _ = courtyard(args.frames)
    result: dict[str, object] = {"frames": args.frames, "load_average_1_5_15": [round(v, 2) for v in os.getloadavg()]}
    with tempfile.TemporaryDirectory() as tmp:
        map_path, frames_path = Path(tmp) / "courtyard.vcmap", Path(tmp) / "frames.npy"
        save_map(fmap, map_path)
        np.save(frames_path, np.stack(images))
        runs: dict[str, list[dict[str, object]]] = {name: [] for name in trees}
        for _ in range(args.repeats):
            for name, src in trees.items():
                runs[name].append(_child(src, map_path, frames_path))
    answers = {name: np.asarray(items[0]["answers"], dtype=np.float64) for name, items in runs.items()}
    for name, items in runs.items():  # the median over the repeats, and their least (the least disturbed by other load)
        stats: dict[str, float] = {}
        for key in ("detect_ms_median", "search_ms_median", "rest_ms_median", "total_ms_median"):
            values = [float(r[key]) for r in items]  # type: ignore[arg-type]
            stats[key] = round(float(np.median(values)), 3)
            stats[key.replace("median", "least_repeat")] = round(min(values), 3)
        result[name] = stats
    this, base = result["this"], result["baseline"]
    assert isinstance(this, dict) and isinstance(base, dict)
    for key in ("rest_ms_median", "total_ms_median", "rest_ms_least_repeat", "total_ms_least_repeat"):
        result[f"{key}_this_over_baseline"] = round(this[key] / base[key], 3)
    a, b = answers["this"], answers["baseline"]
    heading = _difference(np.angle(np.exp(1j * a[:, 0])), np.angle(np.exp(1j * b[:, 0])))
    result["max_diff"] = {
        "heading_rad": heading,
        "confidence": _difference(a[:, 1], b[:, 1]),
        "heading_std_rad": _difference(a[:, 2], b[:, 2]),
    }
    result["load_average_after"] = [round(v, 2) for v in os.getloadavg()]
    report_json(result, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
