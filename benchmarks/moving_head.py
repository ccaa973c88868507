"""A camera on a moving head: the base heading from ``bag run --mount-from-tf`` vs a fixed head.

Rendered hall frames (320x240, 70 deg) of a robot standing at random places near the centre
and turning slowly, its head panning +-60 degrees (period 4 s) and tilting 0-30 degrees down
(period 3.1 s), at 5 Hz; the head's transforms are in the bag's ``/tf`` at 50 Hz
(``base_footprint -> head_pan -> head_tilt``, ``/tf_static`` ``head_tilt -> camera_optical_frame``).
The same robot poses are rendered with the head held still (pan 0; tilt 0, and tilt 15 as a
humanoid's resting head) and with the head only tilting (pan 0, the same tilts), each with the
same tf chain. Each bag goes through ``run_bag`` with the
five-position hall map (recorded with a level camera); reported per bag: the base heading's
error (median, p90, deg) over the answered frames and the share answered. Every bag also
carries the robot's base IMU (``sensor_msgs/Imu`` at 200 Hz on ``/imu/data``, its z gyro with
bias, bias walk and white noise, :mod:`viscompass.synthetic.imu`; the same samples in every
bag), and every run fuses it (``--imu-topic``): beside the per-frame figures, those of the fused
base heading published at every frame (``fused``: median, p90, max, the share within 2 of its
std), from the same run. The moving-head bag
is also run with the one static mount (no ``--mount-from-tf``), what the node did before, and
the moving and level bags with a map that also holds views tilted 20 degrees down (what a map
recorded while the head moves holds).

    python benchmarks/moving_head.py -o benchmarks/results/moving_head.json [--baseline SRC] [--work DIR]
    python benchmarks/moving_head.py --seeds 5 6 7 8 -o benchmarks/results/moving_head_seeds.json

Per bag also the honesty figures: the share of answered frames within 2 heading_std of the
truth, the number of confidently wrong frames (confidence >= 0.5, more than 10 degrees off),
the share answered with confidence >= 0.5 and their p90, and per band of the head's tilt
the frames, those answered and their median error. ``--baseline SRC`` first runs the
same frames with another checkout's package (a subprocess with ``SRC`` on ``PYTHONPATH``) and
puts its figures under ``baseline`` (SRC needs ``viscompass.synthetic.imu``). ``--work`` keeps
the bags and the runs' CSVs. ``--seeds`` runs the whole benchmark for each seed (other robot
poses, the same head motion) and adds a ``summary``: each "moving / fixed" ratio per seed, its
median and its worst.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
from functools import partial
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from viscompass.absolute import AbsoluteCompass, MapView, build_feature_map, finished_map
from viscompass.camera import CameraModel, CameraMount
from viscompass.evaluation.walk import hall_map
from viscompass.features import create_detector
from viscompass.ros import MapHeadingSource, RunOptions, run_bag
from viscompass.ros.rosmsg import image_fields
from viscompass.synthetic.hall.scene import FIVE_MAP_POSITIONS, HallScene
from viscompass.synthetic.imu import GyroSpec, gyro_rates

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import report_json  # noqa: E402
from tests.support.bags import imu_message  # noqa: E402

T0 = 1_700_000_000.0
TOPIC = "/camera/image_raw"
IMU_TOPIC = "/imu/data"
#: The base IMU's z gyro: 200 Hz, 0.2 deg/s of bias (12 degrees a minute), the white noise and
#: bias random walk the heading filter assumes (``FilterSettings``).
GYRO = GyroSpec(rate_hz=200.0, bias_deg_s=0.2, noise_density=0.02, bias_walk=0.002)
#: The robot's base turns at this rate (deg/s).
TURN_RATE = 20.0
#: Confidence from which an answer counts as confident in the honesty figures.
CONFIDENT = 0.5
#: Bands of the head's tilt (deg) for the per-band figures.
TILT_BANDS = ((0, 10), (10, 20), (20, 31))


def pan_at(t: float) -> float:
    return math.radians(60.0) * math.sin(2 * math.pi * t / 4.0)


def tilt_at(t: float) -> float:
    return math.radians(15.0) * (1.0 - math.cos(2 * math.pi * t / 3.1))  # 0 .. 30 degrees down


def write_bag(  # type: ignore[no-untyped-def]
    path: Path, camera: CameraModel, frames: list[tuple[float, np.ndarray]], head, imu: tuple[np.ndarray, np.ndarray]
) -> None:
    """Images, camera_info, the head's tf (``head(t) -> (pan, tilt)``) and the base IMU's
    ``(times, z rates)`` on ``IMU_TOPIC`` as a rosbag2 (mcap)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types

    def stamp(t: float):  # type: ignore[no-untyped-def]
        ns = int(round((T0 + t) * 1e9))
        return T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def transform(t: float, parent: str, child: str, q: tuple[float, float, float, float]):  # type: ignore[no-untyped-def]
        return T["geometry_msgs/msg/TransformStamped"](
            header=T["std_msgs/msg/Header"](stamp=stamp(t), frame_id=parent),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )

    messages: list[tuple[float, str, object, str]] = []
    k = camera.matrix
    for t, image in frames:
        f = image_fields(image)
        header = T["std_msgs/msg/Header"](stamp=stamp(t), frame_id="camera_optical_frame")
        msg = T["sensor_msgs/msg/Image"](
            header=header, height=f.height, width=f.width, encoding=f.encoding, is_bigendian=0, step=f.step, data=f.data
        )
        messages.append((t, TOPIC, msg, "sensor_msgs/msg/Image"))
        info = T["sensor_msgs/msg/CameraInfo"](
            header=header,
            height=camera.height,
            width=camera.width,
            distortion_model="plumb_bob",
            d=np.zeros(5),
            k=np.asarray(k, np.float64),
            r=np.eye(3).ravel(),
            p=np.array([k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0]),
            binning_x=0,
            binning_y=0,
            roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
        )
        messages.append((t, "/camera/camera_info", info, "sensor_msgs/msg/CameraInfo"))
    for t in np.arange(frames[0][0] - 0.1, frames[-1][0] + 0.1, 0.02):
        pan, tilt = head(float(t))
        trs = [
            transform(float(t), "base_footprint", "head_pan", (0.0, 0.0, math.sin(pan / 2), math.cos(pan / 2))),
            transform(float(t), "head_pan", "head_tilt", (0.0, math.sin(tilt / 2), 0.0, math.cos(tilt / 2))),
        ]
        messages.append((float(t), "/tf", T["tf2_msgs/msg/TFMessage"](transforms=trs), "tf2_msgs/msg/TFMessage"))
    for t, rate in zip(*(a.tolist() for a in imu)):
        msg = imu_message(T, T["std_msgs/msg/Header"](stamp=stamp(t), frame_id="imu_link"), rate)
        messages.append((t, IMU_TOPIC, msg, "sensor_msgs/msg/Imu"))
    static = transform(frames[0][0] - 0.1, "head_tilt", "camera_optical_frame", (-0.5, 0.5, -0.5, 0.5))
    messages.append(
        (frames[0][0] - 0.1, "/tf_static", T["tf2_msgs/msg/TFMessage"](transforms=[static]), "tf2_msgs/msg/TFMessage")
    )
    messages.sort(key=lambda m: m[0])
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns: dict[str, object] = {}
        for t, topic, msg, typ in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, typ, typestore=store)
            writer.write(conns[topic], int(round((T0 + t) * 1e9)), store.serialize_cdr(msg, typ))


def errors(csv_path: Path, truth: np.ndarray, tilts: np.ndarray) -> dict[str, object]:
    with csv_path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    answered = [(r, h) for r, h in zip(rows, truth) if r["heading_deg"]]
    tilt = np.array([a for r, a in zip(rows, tilts) if r["heading_deg"]])
    e = np.array([abs(math.degrees(math.remainder(math.radians(float(r["heading_deg"])) - h, 2 * math.pi))) for r, h in answered])
    std = np.array([float(r["heading_std_deg"]) for r, _ in answered])
    confidence = np.array([float(r["confidence"]) for r, _ in answered])
    confident = e[confidence >= CONFIDENT]
    # the fused base heading (compass fixes + the base IMU), published at every frame
    fused = [(r, h) for r, h in zip(rows, truth) if r.get("fused_heading_deg")]
    fe = np.array(
        [abs(math.degrees(math.remainder(math.radians(float(r["fused_heading_deg"])) - h, 2 * math.pi))) for r, h in fused]
    )
    fstd = np.array([float(r["fused_std_deg"]) for r, _ in fused])
    return {
        "answered": round(len(e) / len(truth), 3),
        "median_deg": round(float(np.median(e)), 3) if e.size else math.nan,
        "p90_deg": round(float(np.percentile(e, 90)), 3) if e.size else math.nan,
        "within_10_deg": round(float(np.mean(e <= 10.0)) * len(e) / len(truth), 3) if e.size else 0.0,
        # honesty: answered frames whose error is within 2 heading_std, and those off by > 10 deg
        # that still claimed a confidence of CONFIDENT or more (confidently wrong)
        "within_2_std": round(float(np.mean(e <= 2.0 * std)), 3) if e.size else math.nan,
        "confidently_wrong": int(np.sum(confident > 10.0)),
        f"confidence_{CONFIDENT}_answered": round(confident.size / len(truth), 3),
        f"confidence_{CONFIDENT}_p90_deg": round(float(np.percentile(confident, 90)), 2) if confident.size else math.nan,
        "fused": {
            "published": round(len(fe) / len(truth), 3),
            "median_deg": round(float(np.median(fe)), 3) if fe.size else math.nan,
            "p90_deg": round(float(np.percentile(fe, 90)), 3) if fe.size else math.nan,
            "max_deg": round(float(np.max(fe)), 2) if fe.size else math.nan,
            "within_2_std": round(float(np.mean(fe <= 2.0 * fstd)), 3) if fe.size else math.nan,
            "median_std_deg": round(float(np.median(fstd)), 2) if fe.size else math.nan,
            "max_flip_probability": round(max(float(r["flip_probability"]) for r, _ in fused), 4) if fused else math.nan,
            # the same after the first 2 s (10 frames), once the filter has found the heading
            "median_deg_after_2s": round(float(np.median(fe[10:])), 3) if fe.size > 10 else math.nan,
            "p90_deg_after_2s": round(float(np.percentile(fe[10:], 90)), 3) if fe.size > 10 else math.nan,
            "by_tilt_deg": {
                f"{lo}-{hi}": round(float(np.median(fe[(tilts >= lo) & (tilts < hi)])), 2)
                if fe.size == len(truth) and np.any((tilts >= lo) & (tilts < hi))
                else math.nan
                for lo, hi in TILT_BANDS
            },
        },
        # per band of the head's tilt (deg): frames, answered, median error of the answered
        "by_tilt_deg": {
            f"{lo}-{hi}": [
                int(np.sum((tilts >= lo) & (tilts < hi))),
                int(np.sum((tilt >= lo) & (tilt < hi))),
                round(float(np.median(e[(tilt >= lo) & (tilt < hi)])), 2) if np.any((tilt >= lo) & (tilt < hi)) else math.nan,
            ]
            for lo, hi in TILT_BANDS
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument(
        "--seeds", type=int, nargs="+", metavar="SEED", help="run these seeds instead of --seed; summarise the ratios"
    )
    parser.add_argument("-o", "--output", type=Path)
    parser.add_argument(
        "--baseline", type=Path, metavar="SRC", help="also run another checkout's package (its src) first, in a subprocess"
    )
    parser.add_argument("--work", type=Path, help="keep the bags and the runs' CSVs in this folder (default: a temporary one)")
    args = parser.parse_args(argv)
    if args.seeds:
        if args.baseline is not None:
            parser.error("--baseline runs one --seed; leave out --seeds")
        runs = {str(seed): measure(args.frames, seed, args.work / str(seed) if args.work else None) for seed in args.seeds}
        report_json({"frames": args.frames, "seeds": runs, "summary": summary(runs)}, args.output)
        return 0
    baseline = None
    if args.baseline is not None:
        env = {**os.environ, "PYTHONPATH": str(args.baseline)}
        command = [sys.executable, __file__, "--frames", str(args.frames), "--seed", str(args.seed)]
        baseline = json.loads(subprocess.run(command, env=env, check=True, capture_output=True, text=True).stdout)
    result = measure(args.frames, args.seed, args.work)
    if baseline is not None:
        result["baseline"] = {"src": str(args.baseline), **baseline}
    report_json(result, args.output)
    return 0


def summary(runs: dict[str, dict[str, object]]) -> dict[str, object]:
    """Per seed and over the seeds (median, worst): each ratio "moving / fixed" of the runs."""
    ratios = sorted({k for run in runs.values() for k in run if k.startswith(("median moving", "fused median moving"))})
    out: dict[str, object] = {}
    for key in ratios:
        values = [float(run[key]) for run in runs.values()]  # type: ignore[arg-type]
        out[key] = {"per_seed": values, "median": round(float(np.median(values)), 2), "max": max(values)}
    return out


def measure(frames: int, seed: int, work: Path | None) -> dict[str, object]:
    """Every bag of one seed's robot poses, run and scored (see the module's docstring)."""
    scene = HallScene()
    camera = CameraModel.from_fov(320, 240, 70.0)
    fmap = hall_map(scene, camera, FIVE_MAP_POSITIONS)
    source = MapHeadingSource(AbsoluteCompass(fmap, camera=camera))
    rng = np.random.default_rng(seed)
    times = np.arange(frames) * 0.2
    base = (rng.uniform(0, 2 * math.pi) + np.radians(TURN_RATE) * times) % (2 * math.pi)
    xy = rng.uniform([-2.0, -1.5], [2.0, 1.5], (frames, 2))
    imu_t = np.arange(times[0] - 0.1, times[-1] + 0.1, 1.0 / GYRO.rate_hz)
    imu = (imu_t, gyro_rates(np.full(imu_t.size, math.radians(TURN_RATE)), GYRO, np.random.default_rng(seed)))
    heads = {
        "moving head (pan +-60, tilt 0-30), mount from tf": lambda t: (pan_at(t), tilt_at(t)),
        "fixed head, tilt 0, mount from tf": lambda t: (0.0, 0.0),
        "fixed head, tilt 15, mount from tf": lambda t: (0.0, math.radians(15.0)),
        "tilting head (pan 0, tilt 0-30), mount from tf": lambda t: (0.0, tilt_at(t)),
    }
    work = work or Path(tempfile.mkdtemp(prefix="vc_head_"))
    work.mkdir(parents=True, exist_ok=True)
    result: dict[str, object] = {"frames": frames, "seed": seed, "size": "320x240, 70 deg"}
    result["map"] = "hall, five positions, level camera"
    bags, tilts = {}, {}
    for name, head in heads.items():
        tilts[name] = np.array([math.degrees(head(float(t))[1]) for t in times])
        frames = []
        for t, h, (x, y) in zip(times, base, xy):
            pan, tilt = head(float(t))
            frames.append((float(t), scene.render(camera.with_mount(CameraMount(pan, tilt)), float(x), float(y), float(h))))
        bags[name] = work / f"bag{len(bags)}"
        write_bag(bags[name], camera, frames, head, imu)
        out = work / f"run{len(bags)}.csv"
        run_bag(bags[name], out, source, options=RunOptions(TOPIC, imu_topic=IMU_TOPIC, mount_from_tf=True))
        result[name] = errors(out, base, tilts[name])
    moving = next(iter(bags.values()))
    out = work / "static.csv"
    run_bag(moving, out, source, options=RunOptions(TOPIC, imu_topic=IMU_TOPIC))  # the one static mount
    result["moving head, one static mount (no tf)"] = errors(out, base, next(iter(tilts.values())))
    # a map that also holds tilted views (as one recorded while the head moves): level and 20 deg down
    tilted = [
        MapView(
            f"t{p}_{k}",
            2 * math.pi * k / 16,
            partial(scene.render, camera.with_mount(CameraMount(0.0, tilt)), x, y, 2 * math.pi * k / 16),
            x,
            y,
            (tilt, 0.0),
        )
        for p, (x, y) in enumerate(FIVE_MAP_POSITIONS)
        for k in range(16)
        for tilt in (0.0, math.radians(20.0))
    ]
    tilted_map = finished_map(build_feature_map(tilted, create_detector("orb"), camera, source="hall, two tilts"))
    tilted_source = MapHeadingSource(AbsoluteCompass(tilted_map, camera=camera))
    for name in list(heads)[:2]:
        out = work / f"tilted{len(result)}.csv"
        run_bag(bags[name], out, tilted_source, options=RunOptions(TOPIC, imu_topic=IMU_TOPIC, mount_from_tf=True))
        result[f"{name}; map with level and 20-deg-down views"] = errors(out, base, tilts[name])
    mv = result["moving head (pan +-60, tilt 0-30), mount from tf"]
    assert isinstance(mv, dict)
    for name in ("fixed head, tilt 0", "fixed head, tilt 15", "tilting head (pan 0, tilt 0-30)"):
        fixed = next(v for k, v in result.items() if k.startswith(name))
        assert isinstance(fixed, dict)
        result[f"median moving / {name}"] = round(mv["median_deg"] / fixed["median_deg"], 2)
        result[f"fused median moving / {name}"] = round(mv["fused"]["median_deg"] / fixed["fused"]["median_deg"], 2)
    # the gyro alone, integrated from the true heading at the first frame: what the compass corrects
    held = np.concatenate([[0.0], np.cumsum(imu[1][:-1] * np.diff(imu[0]))])
    drift = np.interp(times, imu[0], held) - np.interp(times[0], imu[0], held)
    gyro_e = np.degrees(np.abs(drift - np.radians(TURN_RATE) * (times - times[0])))
    result["gyro alone from the true start"] = {
        "median_deg": round(float(np.median(gyro_e)), 2),
        "p90_deg": round(float(np.percentile(gyro_e, 90)), 2),
        "max_deg": round(float(np.max(gyro_e)), 2),
    }
    result["gyro"] = {**vars(GYRO), "base_turn_rate_deg_s": TURN_RATE}
    result["load_average_1_5_15"] = [round(v, 2) for v in os.getloadavg()]
    return result


if __name__ == "__main__":
    sys.exit(main())
