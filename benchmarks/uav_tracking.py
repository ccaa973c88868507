"""Relative compass accuracy and speed on rendered UAV flights: ``pl`` against its baselines.

Renders, in memory, the paper's four scenarios (ScSe, ScDe, RcSe, RcDe; Liu et al. 2022,
section 4.2) at three light levels from the shipped CC0 aerial photograph (or ``--photo``), and
tracks every sequence with each method on the same frames, one core (``cv2.setNumThreads(1)``):

* ``pl``, ``affine``, ``phase``: the three ``--method`` choices of ``viscompass track``, sharing
  the keyframe rule;
* ``opencv-naive``: the plain OpenCV tracker the issue measures (ORB + ratio test against a
  keyframe, ``estimateAffinePartial2D``, a new keyframe only when fewer than 100 RANSAC inliers remain, or
  after 90 degrees so the increment cannot wrap past 180).

Per sequence and method: mean absolute yaw error (deg), max error, drift (deg/min), keyframes and
frames per second of the tracker alone (decoding/rendering excluded). Speed is also given as a
ratio to ``affine`` measured in the same run, since absolute times on a shared machine are noisy.

    python benchmarks/uav_tracking.py -o benchmarks/results/uav_tracking.json          # 12 x 20 s
    python benchmarks/uav_tracking.py --seconds 5 --scenario RcDe --light dark           # quick look
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from viscompass.data import DEFAULT_AERIAL, DEFAULT_AERIAL_GSD, data_path
from viscompass.io.sequences import to_sequence_gray
from viscompass.relative import KeyframeRule, RelativeTracker, TrackerSettings
from viscompass.relative.affine import AffineMethod
from viscompass.synthetic.uav.flight import LIGHT_NAMES, SCENARIOS, UavSequenceSpec, render_uav_sequence

METHODS = ("pl", "affine", "phase", "opencv-naive")
NAIVE_RULE = KeyframeRule(
    max_rotation_deg=90.0,
    max_displacement=10.0,
    max_scale_change=10.0,
    min_tracked=100,
    min_tracked_ratio=0.0,
    min_inlier_ratio=0.0,
)


def make_tracker(method: str) -> RelativeTracker:
    if method == "opencv-naive":
        return RelativeTracker(TrackerSettings(method="affine", keyframes=NAIVE_RULE), method=AffineMethod())
    return RelativeTracker(TrackerSettings(method=method))


def run_method(method: str, frames: list[np.ndarray], truth_deg: np.ndarray, times: np.ndarray) -> dict:
    tracker = make_tracker(method)
    yaws = np.empty(len(frames))
    started = time.perf_counter()
    for i, frame in enumerate(frames):
        yaws[i] = tracker.update(frame).yaw
    elapsed = time.perf_counter() - started
    err = np.degrees(yaws) - truth_deg
    drift = float(np.polyfit(times, err, 1)[0] * 60.0) if times[-1] > 0 else 0.0
    return {
        "mean_abs_deg": float(np.abs(err).mean()),
        "mean_deg": float(err.mean()),
        "max_abs_deg": float(np.abs(err).max()),
        "drift_deg_per_min": drift,
        "keyframes": tracker.keyframe_count,
        "fps": len(frames) / elapsed,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photo", type=Path, help="aerial photograph (default: the shipped CC0 NEON photo)")
    parser.add_argument("--gsd", type=float, help="metres per photo pixel (default: the shipped photo's 0.10)")
    parser.add_argument("--scenario", choices=tuple(SCENARIOS), action="append", help="default: all four")
    parser.add_argument("--light", choices=LIGHT_NAMES, action="append", help="default: all three")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("-o", "--output", type=Path, help="write the results as JSON (and a .txt table beside it)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    photo = cv2.imread(str(args.photo or data_path(DEFAULT_AERIAL)))
    gsd = args.gsd or DEFAULT_AERIAL_GSD
    results = []
    header = (
        f"{'sequence':<16}"
        + "".join(f"{m + ' MAE':>18}" for m in args.methods)
        + "".join(f"{m + ' fps':>17}" for m in args.methods)
    )
    lines = [header]
    print(header, flush=True)
    for scenario in args.scenario or list(SCENARIOS):
        for light in args.light or list(LIGHT_NAMES):
            spec = UavSequenceSpec(scenario=scenario, light=light, seconds=args.seconds, fps=args.fps, seed=args.seed)
            rendered = list(render_uav_sequence(photo, spec, gsd))
            frames = [to_sequence_gray(f.image) for f in rendered]
            truth = np.degrees([f.yaw_rad for f in rendered])
            times = np.array([f.t for f in rendered])
            row = {"sequence": spec.name, "frames": len(frames), "turned_deg": float(np.ptp(truth))}
            for method in args.methods:
                row[method] = run_method(method, frames, truth, times)
            if "affine" in args.methods:
                for method in args.methods:
                    row[method]["fps_vs_affine"] = row[method]["fps"] / row["affine"]["fps"]
            results.append(row)
            line = f"{spec.name:<16}" + "".join(f"{row[m]['mean_abs_deg']:>18.3f}" for m in args.methods)
            line += "".join(f"{row[m]['fps']:>17.0f}" for m in args.methods)
            lines.append(line)
            print(line, flush=True)
    summary = {
        m: {
            "worst_mean_abs_deg": max(r[m]["mean_abs_deg"] for r in results),
            "median_fps": float(np.median([r[m]["fps"] for r in results])),
        }
        for m in args.methods
    }
    lines.append("")
    for m, s in summary.items():
        lines.append(f"{m:<14} worst MAE {s['worst_mean_abs_deg']:.3f} deg, median {s['median_fps']:.0f} frames/s")
    print("\n".join(lines[-len(summary) - 1 :]))
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        setup = {"seconds": args.seconds, "fps": args.fps, "photo": str(args.photo or DEFAULT_AERIAL), "gsd": gsd, "threads": 1}
        args.output.write_text(json.dumps({"setup": setup, "sequences": results, "summary": summary}, indent=2) + "\n")
        args.output.with_suffix(".txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
