"""The compass on one thread against two, frame by frame in one process.

``AbsoluteCompass.predict`` on the courtyard frames of the ROS benchmarks (``common.courtyard``,
640x480), each frame twice in a row: with ``cv2.setNumThreads(1)`` (one ORB call, one faiss
search) and with ``--threads`` (ORB's pyramid levels and the search's query chunks side by side,
:mod:`viscompass.parallel`), the order alternating frame by frame so that a slower moment of the
machine hits both alike. Reported per thread count: the median wall time, the calling thread's
CPU and the process's CPU per frame (ms); the median of the per-frame wall ratios; and the
largest difference between the two answers (0: the thread count changes no answer). The same
for detection (``FeatureDetector.detect``) and the search (``DescriptorIndex.knn``) alone.

    python benchmarks/compass_threads.py [--frames 40] [--passes 4] [--threads 2] [-o results/compass_threads.json]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import courtyard, report_json  # noqa: E402
from viscompass.absolute import AbsoluteCompass  # noqa: E402
from viscompass.features import create_detector  # noqa: E402


def paired(run: Callable[[int], object], count: int, passes: int, threads: int) -> dict[str, object]:
    """``run(i)`` for each frame ``i`` on one thread and on ``threads``, alternating the order."""
    times: dict[int, list[tuple[float, float, float]]] = {1: [], threads: []}
    answers: dict[int, list[object]] = {1: [], threads: []}
    for p in range(passes):
        for i in range(count):
            for n in (1, threads) if (i + p) % 2 == 0 else (threads, 1):
                cv2.setNumThreads(n)
                wall, thread, process = time.perf_counter(), time.thread_time(), time.process_time()
                answer = run(i)
                times[n].append((time.perf_counter() - wall, time.thread_time() - thread, time.process_time() - process))
                if p == 0:
                    answers[n].append(answer)
    out: dict[str, object] = {}
    for n, rows in times.items():
        wall_ms, thread_ms, process_ms = np.median(np.asarray(rows) * 1e3, axis=0)
        out[f"threads_{n}"] = {
            "wall_ms": round(wall_ms, 2),
            "caller_cpu_ms": round(thread_ms, 2),
            "process_cpu_ms": round(process_ms, 2),
        }
    ratios = np.asarray([b[0] / a[0] for a, b in zip(times[1], times[threads])])
    out["median_wall_ratio"] = round(float(np.median(ratios)), 3)
    out["answers_equal"] = all(_equal(a, b) for a, b in zip(answers[1], answers[threads]))
    return out


def _equal(a: object, b: object) -> bool:
    if hasattr(a, "estimate"):  # a Prediction: the answer
        ea, eb = a.estimate, b.estimate  # type: ignore[attr-defined]
        return bool(ea.heading == eb.heading and ea.confidence == eb.confidence and ea.heading_std == eb.heading_std)
    if hasattr(a, "indices"):  # Neighbours
        return bool(np.array_equal(a.indices, b.indices) and np.array_equal(a.distances, b.distances))  # type: ignore[attr-defined]
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("points", "descriptors", "responses", "sizes"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--passes", type=int, default=4)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    _, fmap, images, _ = courtyard(args.frames)
    compass = AbsoluteCompass(fmap)
    detector = create_detector("orb", 1000)
    queries = [detector.detect(image).descriptors for image in images]
    before = cv2.getNumThreads()
    try:
        result: dict[str, object] = {
            "frames": args.frames,
            "passes": args.passes,
            "load_average_1_5_15_before": [round(v, 2) for v in os.getloadavg()],
            "predict": paired(lambda i: compass.predict(images[i]), len(images), args.passes, args.threads),
            "detect": paired(lambda i: detector.detect(images[i]), len(images), args.passes, args.threads),
            "knn": paired(lambda i: compass.index.knn(queries[i], k=3), len(images), args.passes, args.threads),
            "load_average_1_5_15_after": [round(v, 2) for v in os.getloadavg()],
        }
    finally:
        cv2.setNumThreads(before)
    report_json(result, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
