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
frames per second of the tracker alone, on decoded grey frames (decoding/rendering excluded). Speed
is also given as a ratio to ``affine`` measured in the same run, since absolute times on a shared
machine are noisy. ``--process`` also times ``python -m viscompass.cli track`` as a whole process
(start-up, JPEG decoding, CSV writing) on the first flight, written as JPEG frames.

The flights vary: ``--photo`` may be given several times (each photo with its ``--gsd``, in the
same order), ``--motion`` and ``--sensor`` pick the renderer's profiles (``calm``/``agile``,
``clean``/``consumer``). ``--baseline-src DIR`` adds ``pl@base`` (and ``phase@base`` with
``--baseline-methods``): the same frames tracked by another source tree (e.g. an older commit's
``src``) in a subprocess, in the same run.

    python benchmarks/uav_tracking.py -o benchmarks/results/uav_tracking.json          # 12 x 20 s
    python benchmarks/uav_tracking.py --seconds 5 --scenario RcDe --light dark           # quick look
    python benchmarks/uav_tracking.py --motion agile --sensor consumer \
        --photo ../shared/data/aerial/odm-1JI_0064.jpg --gsd 0.16 --baseline-src /tmp/base/src
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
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
    # the baselines as they are, without the sparse fallback (tracker's default "auto") that rescues them
    return RelativeTracker(TrackerSettings(method=method, sparse="auto" if method == "pl" else "off"))


def track_frames(method: str, frames: list[np.ndarray] | np.ndarray) -> tuple[np.ndarray, float, int]:
    """Yaw (rad) of every frame, the tracker's time (s) and its keyframe count."""
    tracker = make_tracker(method)
    yaws = np.empty(len(frames))
    started = time.perf_counter()
    for i, frame in enumerate(frames):
        yaws[i] = tracker.update(frame).yaw
    return yaws, time.perf_counter() - started, tracker.keyframe_count


def track_elsewhere(src: Path, method: str, frames_file: Path) -> tuple[np.ndarray, float, int]:
    """:func:`track_frames` run by the viscompass of another source tree, in a subprocess."""
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run(
        [sys.executable, __file__, "--worker", str(frames_file), method], env=env, check=True, capture_output=True, text=True
    )
    answer = json.loads(out.stdout.strip().splitlines()[-1])
    return np.asarray(answer["yaws"]), float(answer["elapsed"]), int(answer["keyframes"])


def worker(frames_file: Path, method: str) -> None:
    cv2.setNumThreads(1)
    yaws, elapsed, keyframes = track_frames(method, np.load(frames_file))
    print(json.dumps({"yaws": yaws.tolist(), "elapsed": elapsed, "keyframes": keyframes}))


def score(yaws: np.ndarray, elapsed: float, keyframes: int, truth_deg: np.ndarray, times: np.ndarray) -> dict:
    err = np.degrees(yaws) - truth_deg
    drift = float(np.polyfit(times, err, 1)[0] * 60.0) if times[-1] > 0 else 0.0
    return {
        "mean_abs_deg": float(np.abs(err).mean()),
        "mean_deg": float(err.mean()),
        "max_abs_deg": float(np.abs(err).max()),
        "drift_deg_per_min": drift,
        "keyframes": keyframes,
        "fps": len(yaws) / elapsed,
    }


PIN = ["taskset", "-c", "0"] if shutil.which("taskset") else []  # one core for the whole process


def process_speed(method: str, frames: list[np.ndarray]) -> float:
    """Frames per second of ``python -m viscompass track`` as a whole process on JPEG frames of ``frames``."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "frames"
        folder.mkdir()
        for i, frame in enumerate(frames):
            cv2.imwrite(str(folder / f"{i:06d}.jpg"), frame, [cv2.IMWRITE_JPEG_QUALITY, 95])
        env = dict(os.environ, OMP_NUM_THREADS="1", OPENCV_FOR_THREADS_NUM="1")
        started = time.perf_counter()
        cmd = [
            *PIN,
            sys.executable,
            "-m",
            "viscompass.cli",
            "track",
            str(folder),
            "--method",
            method,
            "-o",
            str(Path(tmp) / "t.csv"),
        ]
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        return len(frames) / (time.perf_counter() - started)


def main() -> None:
    # the renderer's profiles are imported here: a --baseline-src worker may run an older viscompass without them
    from viscompass.synthetic.uav.motion import MOTIONS
    from viscompass.synthetic.uav.sensor import SENSORS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photo", type=Path, action="append", help="aerial photograph (default: the shipped CC0 NEON photo)")
    parser.add_argument("--gsd", type=float, action="append", help="metres per photo pixel, one per --photo (shipped: 0.10)")
    parser.add_argument("--scenario", choices=tuple(SCENARIOS), action="append", help="default: all four")
    parser.add_argument("--light", choices=LIGHT_NAMES, action="append", help="default: all three")
    parser.add_argument("--motion", choices=tuple(MOTIONS), default="calm", help="the renderer's motion profile")
    parser.add_argument("--sensor", choices=tuple(SENSORS), default="clean", help="the renderer's sensor profile")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    parser.add_argument("--baseline-src", type=Path, help="another viscompass source tree to track the same frames with")
    parser.add_argument("--baseline-methods", nargs="+", choices=METHODS, default=["pl"])
    parser.add_argument("--process", action="store_true", help="also time `viscompass track` as a whole process")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("-o", "--output", type=Path, help="write the results as JSON (and a .txt table beside it)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    photos = args.photo or [data_path(DEFAULT_AERIAL)]
    gsds = args.gsd or [DEFAULT_AERIAL_GSD] * len(photos)
    if len(gsds) != len(photos):
        parser.error("give one --gsd per --photo")
    methods = list(args.methods) + ([f"{m}@base" for m in args.baseline_methods] if args.baseline_src else [])
    results = []
    header = f"{'photo':<14}{'sequence':<28}" + "".join(f"{m + ' MAE':>18}" for m in methods)
    header += "".join(f"{m + ' fps':>17}" for m in methods)
    lines = [header]
    print(header, flush=True)
    for photo_path, gsd in zip(photos, gsds):
        photo = cv2.imread(str(photo_path))
        for scenario in args.scenario or list(SCENARIOS):
            for light in args.light or list(LIGHT_NAMES):
                spec = UavSequenceSpec(
                    scenario=scenario,
                    light=light,
                    seconds=args.seconds,
                    fps=args.fps,
                    seed=args.seed,
                    motion=args.motion,
                    sensor=args.sensor,
                )
                row = run_flight(photo, gsd, spec, methods, args.baseline_src)
                row["photo"] = Path(photo_path).name
                results.append(row)
                line = f"{Path(photo_path).stem[:13]:<14}{spec.name:<28}"
                line += "".join(f"{row[m]['mean_abs_deg']:>18.3f}" for m in methods)
                line += "".join(f"{row[m]['fps']:>17.0f}" for m in methods)
                lines.append(line)
                print(line, flush=True)
    summary = summarise(results, methods)
    lines.append("")
    for m, s in summary.items():
        lines.append(
            f"{m:<14} worst MAE {s['worst_mean_abs_deg']:.3f} deg, mean MAE {s['mean_mean_abs_deg']:.3f}, "
            f"median {s['median_fps']:.0f} frames/s ({s['median_fps_vs_affine']:.2f}x affine)"
        )
    if args.process:
        first = results[0]
        spec = UavSequenceSpec(
            first["scenario"], first["light"], args.seconds, args.fps, seed=args.seed, motion=args.motion, sensor=args.sensor
        )
        frames = [f.image for f in render_uav_sequence(cv2.imread(str(photos[0])), spec, gsds[0])]
        summary["process_fps"] = {m: process_speed(m, frames) for m in ("pl", "affine", "phase")}
        lines.append(
            "whole process (`viscompass track` on JPEG frames, "
            + first["sequence"]
            + "): "
            + ", ".join(f"{m} {v:.0f} frames/s" for m, v in summary["process_fps"].items())
        )
    print("\n".join(lines[-len(summary) - 1 :]))
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        setup = {
            "seconds": args.seconds,
            "fps": args.fps,
            "photos": [str(p) for p in photos],
            "gsd": gsds,
            "motion": args.motion,
            "sensor": args.sensor,
            "baseline_src": str(args.baseline_src) if args.baseline_src else None,
            "threads": 1,
        }
        args.output.write_text(json.dumps({"setup": setup, "sequences": results, "summary": summary}, indent=2) + "\n")
        args.output.with_suffix(".txt").write_text("\n".join(lines) + "\n")


def run_flight(photo: np.ndarray, gsd: float, spec: UavSequenceSpec, methods: list[str], baseline_src: Path | None) -> dict:
    """Render one flight and track it with every method; the per-method scores."""
    rendered = list(render_uav_sequence(photo, spec, gsd))
    frames = [to_sequence_gray(f.image) for f in rendered]
    truth = np.degrees([f.yaw_rad for f in rendered])
    times = np.array([f.t for f in rendered])
    row: dict = {"sequence": spec.name, "scenario": spec.scenario, "light": spec.light, "frames": len(frames)}
    row["turned_deg"] = float(np.ptp(truth))
    with tempfile.TemporaryDirectory() as tmp:
        frames_file = Path(tmp) / "frames.npy"
        if baseline_src is not None:
            np.save(frames_file, np.stack(frames))
        for method in methods:
            name, _, where = method.partition("@")
            if where:
                assert baseline_src is not None
                row[method] = score(*track_elsewhere(baseline_src, name, frames_file), truth, times)
            else:
                row[method] = score(*track_frames(name, frames), truth, times)
    if "affine" in methods:
        for method in methods:
            row[method]["fps_vs_affine"] = row[method]["fps"] / row["affine"]["fps"]
    return row


def summarise(results: list[dict], methods: list[str]) -> dict:
    return {
        m: {
            "worst_mean_abs_deg": max(r[m]["mean_abs_deg"] for r in results),
            "mean_mean_abs_deg": float(np.mean([r[m]["mean_abs_deg"] for r in results])),
            "median_fps": float(np.median([r[m]["fps"] for r in results])),
            "median_fps_vs_affine": float(np.median([r[m].get("fps_vs_affine", np.nan) for r in results])),
        }
        for m in methods
    }


if __name__ == "__main__":
    if sys.argv[1:2] == ["--worker"]:
        worker(Path(sys.argv[2]), sys.argv[3])
    else:
        main()
