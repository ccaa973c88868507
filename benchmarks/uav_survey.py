"""Relative compass on real survey photographs: consecutive-pair yaw changes against baselines.

A survey folder holds nadir photographs seconds apart and ``truth.csv`` (``frame,t,yaw_deg``, the
yaw from the autopilot, counter-clockwise, unwrapped), e.g. ``../shared/data/aerial/seneca``.
Every method runs on the same decoded grey frames, one core (``cv2.setNumThreads(1)``):

* ``sparse``: ``track --sparse on`` (descriptor matching only);
* ``auto``: ``track`` as it runs by default (``pl``, descriptor matching where the flow fails);
* ``pl``, ``affine``, ``phase``: ``track --method M --sparse off`` (``phase`` is the log-polar
  phase-correlation baseline);
* ``opencv-alone``: ORB (3000) between consecutive frames, Lowe's ratio 0.8,
  ``cv2.estimateAffinePartial2D`` (RANSAC); an answer when at least 15 inliers remain.

Per consecutive pair (i, i+1): *answered* when the method measured the yaw change (frame i+1 has
confidence > 0, and frame i was measured or is the keyframe); the error is the answered change
minus the truth's, wrapped to [-180, 180); *confident wrong* is an answered pair more than 20
degrees off. Given for all pairs and for the first and second half of the flight (a check that
nothing is fitted to one part). The autopilot heading is itself noisy (see docs/survey-flights.md):
``disputed`` lists the pairs more than 20 degrees from the truth where ``sparse`` agrees within
3 degrees with an independent image measurement: ``opencv-alone``, or SIFT (Lowe 2004; another
detector and a float descriptor) + ratio 0.75 + ``estimateAffinePartial2D`` with at least
:data:`SIFT_MIN_INLIERS` inliers, computed only for those pairs.

Speed: frames per second of each tracker alone on decoded frames, and the wall time of whole
``viscompass track`` processes (start-up and decoding included, OpenCV's default threads)
against a whole-process OpenCV-alone loop (the same decoding), all as ratios to ``opencv-alone`` measured in the same run.

    python benchmarks/uav_survey.py ../shared/data/aerial/seneca -o benchmarks/results/uav_survey.json
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from viscompass.io.sequences import FrameSequence, to_sequence_gray
from viscompass.relative import RelativeTracker, TrackerSettings

METHODS = ("sparse", "auto", "pl", "affine", "phase", "opencv-alone")
WRONG_DEG = 20.0
OPENCV_MIN_INLIERS = 15
SIFT_MIN_INLIERS = 40  # the independent check must be well supported to dispute the autopilot


def load(folder: Path) -> tuple[list[np.ndarray], np.ndarray]:
    with (folder / "truth.csv").open() as handle:
        truth = np.array([float(r["yaw_deg"]) for r in csv.DictReader(handle)])
    with FrameSequence(folder / "frames") as sequence:
        frames = [to_sequence_gray(f.image) for f in sequence]  # type: ignore[union-attr]
    return frames, truth


def track_pairs(method: str, frames: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, float, list[str]]:
    """Yaw change (deg) and confidence of each pair (NaN when not answered), tracker seconds, statuses."""
    if method == "opencv-alone":
        return opencv_alone(frames)
    settings = {
        "sparse": TrackerSettings(sparse="on"),
        "auto": TrackerSettings(),
    }.get(method, TrackerSettings(method=method, sparse="off"))
    tracker = RelativeTracker(settings)
    started = time.perf_counter()
    estimates = [tracker.update(f) for f in frames]
    elapsed = time.perf_counter() - started
    change = np.full(len(frames) - 1, np.nan)
    conf = np.zeros(len(frames) - 1)
    for i, (a, b) in enumerate(zip(estimates[:-1], estimates[1:])):
        if b.confidence > 0 and (a.confidence > 0 or a.keyframe):
            change[i] = math.degrees(b.yaw - a.yaw)
            conf[i] = b.confidence
    return change, conf, elapsed, [e.status for e in estimates]


def opencv_alone(frames: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, float, list[str]]:
    orb = cv2.ORB.create(nfeatures=3000)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    change = np.full(len(frames) - 1, np.nan)
    started = time.perf_counter()
    previous = orb.detectAndCompute(frames[0], None)
    for i in range(len(frames) - 1):
        current = orb.detectAndCompute(frames[i + 1], None)
        change[i] = opencv_pair(previous, current, matcher)
        previous = current
    elapsed = time.perf_counter() - started
    return change, np.where(np.isfinite(change), 1.0, 0.0), elapsed, []


def opencv_pair(previous: tuple, current: tuple, matcher: cv2.BFMatcher) -> float:
    (k1, d1), (k2, d2) = previous, current
    if d1 is None or d2 is None or len(k1) < 2 or len(k2) < 2:
        return math.nan
    good = [p[0] for p in matcher.knnMatch(d1, d2, k=2) if len(p) == 2 and p[0].distance < 0.8 * p[1].distance]
    if len(good) < 3:
        return math.nan
    a = np.float32([k1[m.queryIdx].pt for m in good])
    b = np.float32([k2[m.trainIdx].pt for m in good])
    matrix, mask = cv2.estimateAffinePartial2D(a, b, method=cv2.RANSAC)
    if matrix is None or int(mask.sum()) < OPENCV_MIN_INLIERS:
        return math.nan
    return math.degrees(math.atan2(matrix[1, 0], matrix[0, 0]))


def sift_pair(a: np.ndarray, b: np.ndarray) -> tuple[float, int]:
    """Yaw change (deg, as :func:`opencv_pair`) by SIFT + ratio 0.75 + a RANSAC similarity, and its inliers."""
    sift = cv2.SIFT.create(nfeatures=4000)
    (k1, d1), (k2, d2) = sift.detectAndCompute(a, None), sift.detectAndCompute(b, None)
    if d1 is None or d2 is None or len(k1) < 2 or len(k2) < 2:
        return math.nan, 0
    good = [
        p[0] for p in cv2.BFMatcher(cv2.NORM_L2).knnMatch(d1, d2, k=2) if len(p) == 2 and p[0].distance < 0.75 * p[1].distance
    ]
    if len(good) < 3:
        return math.nan, 0
    src = np.float32([k1[m.queryIdx].pt for m in good])
    dst = np.float32([k2[m.trainIdx].pt for m in good])
    matrix, mask = cv2.estimateAffinePartial2D(src, dst, method=cv2.RANSAC, ransacReprojThreshold=3.0)
    if matrix is None:
        return math.nan, 0
    return math.degrees(math.atan2(matrix[1, 0], matrix[0, 0])), int(mask.sum())


def pair_stats(change: np.ndarray, conf: np.ndarray, truth_change: np.ndarray, pairs: slice) -> dict:
    err = (change[pairs] - truth_change[pairs] + 180.0) % 360.0 - 180.0
    answered = np.isfinite(err)
    e = np.abs(err[answered])
    wrong = np.flatnonzero(answered & (np.abs(np.nan_to_num(err)) > WRONG_DEG)) + (pairs.start or 0)
    return {
        "pairs": int(err.size),
        "answered": int(answered.sum()),
        "median_abs_deg": float(np.median(e)) if e.size else math.nan,
        "p90_abs_deg": float(np.percentile(e, 90)) if e.size else math.nan,
        "confident_wrong": int(wrong.size),
        "confident_wrong_conf_0.5": int((conf[wrong] >= 0.5).sum()),
        "wrong_pairs": wrong.tolist(),
    }


def whole_process(args: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run([sys.executable, *args], check=True, capture_output=True)
    return time.perf_counter() - started


def process_times(folder: Path) -> dict:
    """Wall times of whole processes: ``viscompass track`` (two modes) and the OpenCV-alone loop."""
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "track.csv")
        frames = str(folder / "frames")
        times = {
            "opencv-alone": whole_process([__file__, str(folder), "--opencv-alone-process"]),
            "sparse": whole_process(["-m", "viscompass.cli", "track", frames, "--sparse", "on", "-o", out]),
            "auto": whole_process(["-m", "viscompass.cli", "track", frames, "-o", out]),
        }
    return {m: {"seconds": t, "vs_opencv_alone": t / times["opencv-alone"]} for m, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="survey folder: frames/ and truth.csv (frame,t,yaw_deg)")
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    parser.add_argument("--no-process", action="store_true", help="skip the whole-process timings")
    parser.add_argument("--opencv-alone-process", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("-o", "--output", type=Path, help="write the results as JSON (and a .txt table beside it)")
    args = parser.parse_args()
    frames, truth = load(args.folder)
    if args.opencv_alone_process:  # whole-process baseline: OpenCV's default threads, like viscompass track
        opencv_alone(frames)
        return
    cv2.setNumThreads(1)
    truth_change = np.diff(truth)
    half = len(truth_change) // 2
    parts = {"all": slice(0, None), "first half": slice(0, half), "second half": slice(half, None)}
    results, changes = {}, {}
    for method in args.methods:
        change, conf, elapsed, statuses = track_pairs(method, frames)
        changes[method] = change
        results[method] = {name: pair_stats(change, conf, truth_change, part) for name, part in parts.items()}
        results[method]["fps"] = len(frames) / elapsed
        results[method]["no_overlap_frames"] = statuses.count("no-overlap")
    if "opencv-alone" in results:
        for method in args.methods:
            results[method]["fps_vs_opencv_alone"] = results[method]["fps"] / results["opencv-alone"]["fps"]
    disputed = []
    if "sparse" in changes:
        a = changes["sparse"]
        b = changes.get("opencv-alone", np.full_like(a, np.nan))
        for i in range(len(truth_change)):
            off = (a[i] - truth_change[i] + 180.0) % 360.0 - 180.0
            if not abs(off) > WRONG_DEG:
                continue
            sift, sift_inliers = sift_pair(frames[i], frames[i + 1])
            sift = sift if sift_inliers >= SIFT_MIN_INLIERS else math.nan
            agrees = [abs((a[i] - x + 180.0) % 360.0 - 180.0) < 3.0 for x in (b[i], sift)]
            if any(agrees):
                disputed.append(
                    {
                        "pair": i,
                        "sparse_deg": a[i],
                        "opencv_deg": b[i],
                        "sift_deg": sift,
                        "sift_inliers": sift_inliers,
                        "truth_deg": float(truth_change[i]),
                    }
                )
    for method in args.methods:
        wrong = set(results[method]["all"]["wrong_pairs"]) - {d["pair"] for d in disputed}
        results[method]["all"]["confident_wrong_undisputed"] = len(wrong)
    lines = [f"{len(frames)} frames, {len(truth_change)} consecutive pairs; one core"]
    lines.append(
        f"{'method':<14}{'part':<13}{'answered':>9}{'median':>8}{'p90':>7}{'wrong>20':>9}{'undisputed':>11}"
        f"{'  fps':>7}{' vs opencv':>10}"
    )
    for method, r in results.items():
        for name in parts:
            s = r[name]
            speed = (
                f"{s['confident_wrong_undisputed']:>11}{r['fps']:>7.2f}{r.get('fps_vs_opencv_alone', math.nan):>10.2f}"
                if name == "all"
                else ""
            )
            lines.append(
                f"{method:<14}{name:<13}{s['answered']:>5}/{s['pairs']:<3}{s['median_abs_deg']:>8.1f}"
                f"{s['p90_abs_deg']:>7.1f}{s['confident_wrong']:>9}{speed}"
            )
    lines.append(
        "disputed truth (sparse / opencv-alone / SIFT (inliers) agree within 3 deg, truth > 20 deg off): "
        + (
            ", ".join(
                f"pair {d['pair']}: {d['sparse_deg']:.1f} / {d['opencv_deg']:.1f} / {d['sift_deg']:.1f} ({d['sift_inliers']})"
                f" vs {d['truth_deg']:.1f}"
                for d in disputed
            )
            or "none"
        )
    )
    print("\n".join(lines), flush=True)
    process = {} if args.no_process else process_times(args.folder)
    for method, p in process.items():
        lines.append(f"whole process {method:<13} {p['seconds']:.1f} s  ({p['vs_opencv_alone']:.2f} x opencv-alone)")
        print(lines[-1])
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        payload = {"folder": str(args.folder), "methods": results, "disputed": disputed, "process": process}
        args.output.write_text(json.dumps(payload, indent=2) + "\n")
        args.output.with_suffix(".txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
