"""The node against real ROS 2 (rclpy over Fast DDS, the Kilted wheels): answers and latency
at 30 Hz, for both transports and raw and compressed images, optionally with fusion.

For each of dds/rclpy x raw bgr8/JPEG: ``viscompass ros-node`` in a subprocess, and the rclpy
peer (``python -m viscompass.ros.rclpy_camera``) publishing 640x480 frames at ``--rate`` as a
camera driver does (sensor-data QoS, camera_info with every frame) and listening to the poses,
all on loopback-only configurations for both vendors. Reported per run:

- **answered**: the share of the frames ``predict`` answers that got a pose, and the largest
  difference between the two headings (rad);
- **node latency**: image received -> pose published, measured inside the node;
- **end to end**: the peer's header stamp -> pose received by the peer (same clock);
- **compass alone** (the baseline, in the same run): ``AbsoluteCompass.predict`` on the same
  decoded frames; the ratio node latency / compass alone is the transport's cost;
- a run named ``..._fusion`` (e.g. ``--runs rclpy_raw,rclpy_raw_fusion``): the node fuses a
  ``sensor_msgs/Imu`` the rclpy peer publishes at ``--imu-rate`` (200 Hz) beside the camera;
  reported are also its fused poses, the worker's CPU per stage and the frames dropped for
  processing time.

    python benchmarks/ros2_interop.py [--seconds 10] [--rate 30] [--runs ...] [-o results/ros2_interop.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import courtyard, report_json  # noqa: E402
from viscompass.absolute import AbsoluteCompass, load_map, save_map  # noqa: E402
from viscompass.ros.dds_camera import loopback_config  # noqa: E402
from viscompass.ros.rclpy_camera import PeerSpec, fastdds_loopback_profile  # noqa: E402

TOPICS = ("image_topic", "camera_info_topic", "pose_topic", "confidence_topic", "field_side_topic", "second_half_topic")


def _ms(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=np.float64) * 1e3
    if not a.size:
        return {"n": 0}
    return {
        "median_ms": round(float(np.median(a)), 2),
        "p90_ms": round(float(np.percentile(a, 90)), 2),
        "p99_ms": round(float(np.percentile(a, 99)), 2),
        "max_ms": round(float(a.max()), 2),
        "n": int(a.size),
    }


def _env(work: Path, domain: int) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_LOCALHOST_ONLY", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    profile = str(fastdds_loopback_profile(work / "fastdds.xml"))
    env.update(
        CYCLONEDDS_URI=loopback_config(work / "cyclonedds.xml").as_uri(),
        FASTDDS_DEFAULT_PROFILES_FILE=profile,
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
        ROS_DOMAIN_ID=str(domain),
    )
    return env


def _run(  # type: ignore[no-untyped-def]
    work: Path, map_path: Path, files: list[str], expected: list, transport: str, compressed: bool, args, fusing: bool = False
) -> dict:
    tag = f"{transport}_{'jpeg' if compressed else 'raw'}" + ("_fusion" if fusing else "")
    run_dir = work / tag
    run_dir.mkdir()
    domain = 1 + (os.getpid() * 13 + len(tag) + int(time.time())) % 200
    topics = {k: f"/bench{os.getpid()}/{tag}/{k.removesuffix('_topic')}" for k in TOPICS}
    (run_dir / "params.yaml").write_text(
        "visual_compass:\n  ros__parameters:\n"
        + "".join(f"    {k}: {v}\n" for k, v in topics.items())
        + ("    compressed: true\n" if compressed else "")
        + (f"    imu_topic: {topics['image_topic']}_imu\n" if fusing else "")
    )
    camera = load_map(map_path).cameras[0]
    n = int(args.seconds * args.rate)
    spec = PeerSpec(
        frames=[files[i % len(files)] for i in range(n)],
        out=str(run_dir / "peer.json"),
        compressed=compressed,
        camera_info={"width": camera.width, "height": camera.height, "k": [float(v) for v in camera.matrix]},
        rate_hz=args.rate,
        startup_s=60.0,
        total_s=60.0 + args.seconds + 30.0,
        imu_topic=f"{topics['image_topic']}_imu" if fusing else "",
        imu_rate_hz=args.imu_rate,
        **topics,
    )
    env = _env(run_dir, domain)
    command = [sys.executable, "-m", "viscompass.cli", "ros-node", "--map", str(map_path), "--params-file"]
    command += [str(run_dir / "params.yaml"), "--transport", transport, "--stats", str(run_dir / "stats.json")]
    with (run_dir / "node.log").open("w") as log:
        node = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT)
    peer = subprocess.run(
        [sys.executable, "-m", "viscompass.ros.rclpy_camera", str(spec.save(run_dir / "spec.json"))],
        env=env,
        timeout=spec.total_s + 30,
        capture_output=True,
        text=True,
    )
    node.send_signal(signal.SIGTERM)
    node_code = node.wait(30)
    if peer.returncode != 0 or node_code != 0:
        raise SystemExit(f"{tag}: peer {peer.returncode}, node {node_code}\n{peer.stderr}\n{(run_dir / 'node.log').read_text()}")
    result = json.loads(Path(spec.out).read_text())
    stats = json.loads((run_dir / "stats.json").read_text())
    index = {s["stamp_ns"]: s["index"] % len(files) for s in result["sent"]}
    poses = [p for p in result["poses"] if p["stamp_ns"] in index]
    answered_sent = [s for s in result["sent"] if expected[s["index"] % len(files)].heading is not None]
    errors = [abs(math.remainder(p["yaw"] - expected[index[p["stamp_ns"]]].heading, 2 * math.pi)) for p in poses]
    return {
        "frames_sent": len(result["sent"]),
        "predict_answers": len(answered_sent),
        "poses": len(poses),
        "answered_share": round(len(poses) / max(1, len(answered_sent)), 4),
        "max_heading_difference_rad": max(errors) if errors else None,
        "node": {k: stats[k] for k in ("received", "processed", "published", "dropped", "stale", "bad")},
        "node_latency": {"median_ms": stats.get("latency_ms_median"), "p99_ms": stats.get("latency_ms_p99")},
        "end_to_end": _ms([(p["received_ns"] - p["stamp_ns"]) * 1e-9 for p in poses]),
        "dropped_for_processing": stats["dropped"] + stats["stale"],
        "fused_poses": len(result.get("fused", [])),
        "node_cpu_ms": {k: stats.get(k) for k in ("compass_cpu_ms_median", "fusion_cpu_ms_median", "publish_cpu_ms_median")},
        # wall time per stage (the wait for the worker, compass + fusion, publishing) beside the worker's CPU above
        "node_stages_ms": {k: stats.get(f"{k}_ms_median") for k in ("wait", "compass", "publish")},
        "node_thread_cpu_s": stats.get("thread_cpu_s"),
        "node_process_cpu_s": stats.get("process_cpu_s"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=30.0, help="camera frame rate (Hz)")
    parser.add_argument(
        "--runs", default="dds_raw,dds_jpeg,rclpy_raw,rclpy_jpeg", help="TRANSPORT_raw|jpeg[_fusion], comma-separated"
    )
    parser.add_argument("--imu-rate", type=float, default=200.0, help="IMU rate (Hz) of the _fusion runs")
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    camera, fmap, images, _ = courtyard(60)
    work = Path(tempfile.mkdtemp(prefix="vc_interop_bench_"))
    map_path = work / "map.vcmap"
    save_map(fmap, map_path)
    compass = AbsoluteCompass(load_map(map_path))
    files: dict[bool, list[str]] = {False: [], True: []}
    expected: dict[bool, list] = {False: [], True: []}
    alone: list[float] = []
    for i, img in enumerate(images):
        for compressed, ext in ((False, ".png"), (True, ".jpg")):
            path = work / f"f{i:03d}{ext}"
            path.write_bytes(cv2.imencode(ext, img)[1].tobytes())
            files[compressed].append(str(path))
            decoded = cv2.imdecode(np.frombuffer(path.read_bytes(), np.uint8), cv2.IMREAD_COLOR)
            t0 = time.perf_counter()
            expected[compressed].append(compass.predict(decoded).estimate)
            alone.append(time.perf_counter() - t0)
    out: dict = {
        "camera_hz": args.rate,
        "size": "640x480",
        "load_average_1_5_15_before": [round(v, 2) for v in os.getloadavg()],
        "runs": {},
    }
    for tag in args.runs.split(","):
        transport, kind, *fusion = tag.split("_")
        out["runs"][tag] = run = _run(
            work, map_path, files[kind == "jpeg"], expected[kind == "jpeg"], transport, kind == "jpeg", args, fusion == ["fusion"]
        )
        print(tag, json.dumps(run), flush=True)
    for name in files[False]:  # the baseline again, after the runs
        decoded = cv2.imdecode(np.frombuffer(Path(name).read_bytes(), np.uint8), cv2.IMREAD_COLOR)
        t0 = time.perf_counter()
        compass.predict(decoded)
        alone.append(time.perf_counter() - t0)
    out["compass_alone"] = _ms(alone)
    out["load_average_1_5_15_after"] = [round(v, 2) for v in os.getloadavg()]
    for run in out["runs"].values():
        if run["node_latency"]["median_ms"]:
            run["node_latency_over_compass_median"] = round(
                run["node_latency"]["median_ms"] / out["compass_alone"]["median_ms"], 2
            )
    report_json(out, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
