"""Latency of the live node over DDS, against the compass alone in the same run.

Starts ``viscompass ros-node`` in a subprocess (loopback-only Cyclone DDS, a domain id of its
own), publishes 640x480 bgr8 frames at 30 Hz as a camera driver would (sensor-data QoS, with
camera_info), and receives the poses. Reported:

- **node latency**: image received -> heading published, measured inside the node;
- **end to end**: the driver's header stamp -> pose received here (same clock);
- **compass alone**: ``AbsoluteCompass.predict`` on the same frames, before and after.

    python benchmarks/node_latency.py [--seconds 20] [--rate 30] [-o results/node_latency.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import courtyard  # noqa: E402
from viscompass.absolute import AbsoluteCompass, save_map  # noqa: E402
from viscompass.ros import NodeParams  # noqa: E402
from viscompass.ros.dds_camera import CameraDriver, CompassListener, loopback_config  # noqa: E402


def _ms(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=np.float64) * 1e3
    return {
        "median_ms": round(float(np.median(a)), 2),
        "p90_ms": round(float(np.percentile(a, 90)), 2),
        "p99_ms": round(float(np.percentile(a, 99)), 2),
        "max_ms": round(float(a.max()), 2),
        "over_100ms": int(np.sum(a > 100)),
        "n": int(a.size),
    }


def _alone(compass: AbsoluteCompass, images: list[np.ndarray]) -> list[float]:
    out = []
    for img in images:
        t0 = time.perf_counter()
        compass.predict(img)
        out.append(time.perf_counter() - t0)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--rate", type=float, default=30.0, help="camera frame rate (Hz)")
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    camera, fmap, images, headings = courtyard(60)
    work = Path(tempfile.mkdtemp(prefix="vc_node_bench_"))
    os.environ["CYCLONEDDS_URI"] = loopback_config(work / "cyclonedds.xml").as_uri()
    domain = 1 + (os.getpid() * 13 + int(time.time())) % 200
    map_path = work / "map.vcmap"
    save_map(fmap, map_path)
    prefix = f"/bench{os.getpid()}"
    params = NodeParams(
        image_topic=f"{prefix}/image_raw",
        camera_info_topic=f"{prefix}/camera_info",
        pose_topic=f"{prefix}/pose",
        confidence_topic=f"{prefix}/confidence",
        field_side_topic=f"{prefix}/field_side",
    )
    (work / "params.yaml").write_text(
        "visual_compass:\n  ros__parameters:\n"
        + "".join(
            f"    {k}: {getattr(params, k)}\n"
            for k in ("image_topic", "camera_info_topic", "pose_topic", "confidence_topic", "field_side_topic")
        )
    )
    compass = AbsoluteCompass(fmap)
    compass.predict(images[0])
    alone = _alone(compass, images)
    from viscompass.ros.dds import DdsTransport

    log = (work / "node.log").open("w")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "viscompass.cli",
            "ros-node",
            "--map",
            str(map_path),
            "--params-file",
            str(work / "params.yaml"),
            "--domain-id",
            str(domain),
            "--stats",
            str(work / "stats.json"),
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    dds = DdsTransport(domain, print)
    driver, listener = CameraDriver(dds, params), CompassListener(dds, params)
    deadline = time.monotonic() + 60
    while not driver.matched():
        if time.monotonic() > deadline or proc.poll() is not None:
            print((work / "node.log").read_text())
            return 1
        time.sleep(0.05)
    for img in images[:10]:  # warm up the node
        driver.publish(img, camera)
        time.sleep(1 / args.rate)
    time.sleep(1.0)
    first = len(listener.poses)
    sent: list[int] = []
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < args.seconds:
        sent.append(driver.publish(images[k % len(images)], camera))
        k += 1
        time.sleep(max(0.0, start + k / args.rate - time.monotonic()))
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    proc.wait(30)
    alone += _alone(compass, images)
    stats = json.loads((work / "stats.json").read_text())
    sent_set = set(sent)
    poses = [p for p in listener.poses[first:] if p.stamp_ns in sent_set]
    e2e = [(p.received_ns - p.stamp_ns) * 1e-9 for p in poses]
    if os.environ.get("VC_BENCH_TRACE"):
        print("e2e ms in order:", [round(v * 1e3) for v in e2e])
    result = {
        "frames_sent": len(sent),
        "camera_hz": args.rate,
        "size": "640x480 bgr8",
        "load_average_1_5_15": [round(v, 2) for v in os.getloadavg()],  # other jobs on this 2-core machine
        "answered": len(poses),
        "answered_hz": round(len(poses) / args.seconds, 1),
        "node": {k: stats[k] for k in ("received", "processed", "published", "dropped", "stale", "bad")},
        "node_latency": {"median_ms": stats.get("latency_ms_median"), "p99_ms": stats.get("latency_ms_p99")},
        "node_stages": {k: v for k, v in stats.items() if k.split("_")[0] in ("wait", "compass", "publish")},
        "end_to_end": _ms(e2e),
        "compass_alone": _ms(alone),
    }
    result["node_latency_over_compass_median"] = round(
        result["node_latency"]["median_ms"] / result["compass_alone"]["median_ms"], 2
    )
    print(json.dumps(result, indent=2))
    if args.output:
        args.output.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
