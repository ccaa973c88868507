"""The heading filter's cost per camera frame and its accuracy, against a baseline tree in the same run.

A minute of a robot turning (a sinusoid of 40 deg/s), a 200 Hz z gyro (bias 0.1 deg/s, noise
0.2 deg/s per sample) and 30 Hz compass fixes (2 deg std; 10 % mirrored with confidence 0.6,
5 % without an answer), fed as the node feeds them: per frame the IMU samples buffered since
the last one, then the fix and the belief. Reported per tree (this one and ``--baseline-src``,
e.g. the base commit checked out elsewhere, each run in its own process, alternating
``--repeats`` times): the per-frame CPU time (``time.thread_time``, median, p99, ms; a loaded
machine does not inflate it as it does wall time), the fused heading's error (median, p90, max,
deg), the mass on the wrong half, the final bias error, and the largest difference between the
two trees' fused headings frame by frame (0 when a change is a pure speed-up).

    python benchmarks/fusion_speed.py --baseline-src ../roshead-base/src -o benchmarks/results/fusion_speed.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import report_json  # noqa: E402


def stream(seconds: float, seed: int = 0) -> dict[str, np.ndarray]:
    """The walk's truth, gyro samples and fixes (rad, rad/s, s)."""
    rng = np.random.default_rng(seed)
    t_imu = np.arange(1, int(seconds * 200) + 1) / 200.0
    rate = math.radians(40.0) * np.sin(2 * math.pi * t_imu / 7.0)
    truth = 1.0 + np.cumsum(rate) / 200.0
    gyro = rate + math.radians(0.1) + rng.normal(0, math.radians(0.2), t_imu.size)
    t_fix = np.arange(1, int(seconds * 30) + 1) / 30.0
    h_fix = np.interp(t_fix, t_imu, truth) + rng.normal(0, math.radians(2.0), t_fix.size)
    conf = np.full(t_fix.size, 0.85)
    mirrored = rng.random(t_fix.size) < 0.10
    h_fix[mirrored] += math.pi
    conf[mirrored] = 0.6
    missing = rng.random(t_fix.size) < 0.05
    return {"t_imu": t_imu, "gyro": gyro, "truth": truth, "t_fix": t_fix, "h_fix": h_fix, "conf": conf, "missing": missing}


def run_tree(seconds: float) -> dict[str, float]:
    """Feed the stream to the installed ``viscompass`` as the node does; timings and errors."""
    from viscompass.fusion.online import OnlineFusion

    s = stream(seconds)
    fusion = OnlineFusion()
    batched = hasattr(fusion, "gyro_samples")
    per_frame, errors, wrong_half, headings = [], [], [], []
    j = 0
    belief = None
    for k, t in enumerate(s["t_fix"]):
        start = time.thread_time()
        stop = int(np.searchsorted(s["t_imu"], t, side="right"))
        if batched:
            fusion.gyro_samples(s["t_imu"][j:stop], s["gyro"][j:stop])
        else:  # the base tree: one call per sample, as its node did
            for i in range(j, stop):
                fusion.gyro(float(s["t_imu"][i]), float(s["gyro"][i]))
        j = stop
        if s["missing"][k]:
            belief = fusion.fix(float(t), None, 0.0, None)
        else:
            belief = fusion.fix(float(t), float(s["h_fix"][k]), float(s["conf"][k]), math.radians(2.0))
        per_frame.append(time.thread_time() - start)
        headings.append(math.nan if belief is None else belief.heading)
        if belief is not None and t > 2.0:  # after the bias has settled a little
            truth = float(np.interp(t, s["t_imu"], s["truth"]))
            err = abs(math.degrees(math.remainder(belief.heading - truth, 2 * math.pi)))
            errors.append(err)
            wrong_half.append(belief.flip_probability if err < 90 else 1.0 - belief.flip_probability)
    ms = np.asarray(per_frame[30:]) * 1e3  # the first second warms up
    e = np.asarray(errors)
    assert belief is not None
    return {
        "frame_ms_median": round(float(np.median(ms)), 3),
        "frame_ms_p99": round(float(np.percentile(ms, 99)), 3),
        "error_deg_median": round(float(np.median(e)), 4),
        "error_deg_p90": round(float(np.percentile(e, 90)), 4),
        "error_deg_max": round(float(e.max()), 4),
        "wrong_half_mass_mean": float(f"{float(np.mean(wrong_half)):.3g}"),
        "bias_error_deg_s": round(abs(math.degrees(belief.bias) - 0.1), 4),
        "headings": headings,  # per frame (rad): compared between the trees, then dropped
    }


def _child(src: Path, seconds: float) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": f"{src}{os.pathsep}{REPO}"}
    code = f"import json; from benchmarks.fusion_speed import run_tree; print(json.dumps(run_tree({seconds})))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, cwd=REPO)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--baseline-src", type=Path, required=True, help="src folder of the baseline tree")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    trees = {"this": REPO / "src", "baseline": args.baseline_src.resolve()}
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    for _ in range(args.repeats):
        for name, src in trees.items():
            runs[name].append(_child(src, args.seconds))
    result: dict[str, object] = {
        "seconds": args.seconds,
        "imu_hz": 200,
        "camera_hz": 30,
        "load_average_1_5_15": [round(v, 2) for v in os.getloadavg()],
    }
    headings = {name: np.asarray(items[0].pop("headings")) for name, items in runs.items()}
    for items in runs.values():
        for r in items[1:]:
            r.pop("headings")
    for name, items in runs.items():  # timing: the median over repeats; accuracy: identical in every repeat
        merged = dict(items[0])
        for key in ("frame_ms_median", "frame_ms_p99"):
            merged[key] = round(float(np.median([r[key] for r in items])), 3)
        result[name] = merged
    this, base = result["this"], result["baseline"]
    assert isinstance(this, dict) and isinstance(base, dict)
    result["frame_ms_median_this_over_baseline"] = round(this["frame_ms_median"] / base["frame_ms_median"], 3)
    result["frame_ms_p99_this_over_baseline"] = round(this["frame_ms_p99"] / base["frame_ms_p99"], 3)
    a, b = headings["this"], headings["baseline"]
    same = a.size == b.size and bool(np.array_equal(np.isnan(a), np.isnan(b)))
    diff = np.abs(np.angle(np.exp(1j * (a - b)))) if same else np.array([math.inf])
    result["fused_heading_max_diff_deg"] = float(np.degrees(np.nanmax(diff))) if diff.size else 0.0
    report_json(result, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
