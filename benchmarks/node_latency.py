"""Latency of the live node over DDS, against the compass alone in the same run.

Starts ``viscompass ros-node`` in a subprocess (loopback-only Cyclone DDS, a domain id of its
own), publishes 640x480 bgr8 frames at 30 Hz as a camera driver would (sensor-data QoS, with
camera_info), and receives the poses. Reported:

- **node latency**: image received -> heading published, measured inside the node;
- **end to end**: the driver's header stamp -> pose received here (same clock);
- **compass alone**: ``AbsoluteCompass.predict`` on the same frames, before and after.

Three node runs in one benchmark: without fusion, with fusion and a 200 Hz IMU
(``sensor_msgs/Imu`` published beside the camera), and with ``--baseline-src`` the same with
another tree's node (e.g. the base commit's ``src``).

    python benchmarks/node_latency.py [--seconds 20] [--rate 30] [--baseline-src ../base/src] [-o results/node_latency.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import bench_node_params, courtyard, start_node, wait_until_matched  # noqa: E402
from viscompass.absolute import AbsoluteCompass, save_map  # noqa: E402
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


class ImuDriver:
    """Publishes ``sensor_msgs/Imu`` at ``rate`` Hz (stamped now, a constant small z rate) in a thread."""

    def __init__(self, dds, topic: str, rate: float) -> None:  # type: ignore[no-untyped-def]
        from viscompass.ros import messages as m
        from viscompass.ros.dds import SENSOR_DATA_QOS
        from viscompass.ros.rosmsg import ns_to_stamp

        self.writer = dds.writer(topic, m.Imu, SENSOR_DATA_QOS)
        self.rate, self.sent = rate, 0
        self._stop = threading.Event()

        def run() -> None:
            start = time.monotonic()
            while not self._stop.is_set():
                sec, nanosec = ns_to_stamp(time.time_ns())
                self.writer.write(m.Imu(m.Header(m.Time(sec, nanosec), "imu_link"), angular_velocity=m.Vector3(0.0, 0.0, 0.01)))
                self.sent += 1
                self._stop.wait(max(0.0, start + self.sent / self.rate - time.monotonic()))

        self.thread = threading.Thread(target=run, name="imu-driver", daemon=True)

    def start(self) -> None:
        self.thread.start()

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(5.0)


def run_node(src: Path, fusing: bool, args: argparse.Namespace, work: Path, map_path: Path, camera, images) -> dict:  # type: ignore[no-untyped-def]
    """One node run (tree ``src``, with or without fusion): its stats and the end-to-end latency."""
    from viscompass.ros.dds import DdsTransport

    domain = 1 + (os.getpid() * 13 + int(time.time() * 10)) % 200
    params = bench_node_params(f"/bench{os.getpid()}", imu=fusing)
    stats_path = work / f"stats_{domain}.json"
    proc = start_node(work, map_path, params, domain, stats_path, src)
    dds = DdsTransport(domain, print)
    driver, listener = CameraDriver(dds, params), CompassListener(dds, params)
    imu = ImuDriver(dds, params.imu_topic, args.imu_rate) if fusing else None
    wait_until_matched(driver, proc, work)
    if imu is not None:
        imu.start()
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
    if imu is not None:
        imu.stop()
    proc.send_signal(signal.SIGINT)
    proc.wait(30)
    stats = json.loads(stats_path.read_text())
    sent_set = set(sent)
    poses = [p for p in listener.poses[first:] if p.stamp_ns in sent_set]
    e2e = [(p.received_ns - p.stamp_ns) * 1e-9 for p in poses]
    return {
        "frames_sent": len(sent),
        "answered": len(poses),
        "imu_sent": 0 if imu is None else imu.sent,
        "fused_published": len(listener.fused) if fusing else 0,
        "node": {k: stats.get(k) for k in ("received", "processed", "published", "dropped", "stale", "bad", "imu_late")},
        "node_latency": {"median_ms": stats.get("latency_ms_median"), "p99_ms": stats.get("latency_ms_p99")},
        "node_stages": {k: v for k, v in stats.items() if k.split("_")[0] in ("wait", "compass", "publish")},
        "end_to_end": _ms(e2e),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--rate", type=float, default=30.0, help="camera frame rate (Hz)")
    parser.add_argument("--imu-rate", type=float, default=200.0, help="IMU rate (Hz) of the runs with fusion")
    parser.add_argument("--baseline-src", type=Path, help="also run this tree's node with fusion (e.g. the base commit's src)")
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    camera, fmap, images, headings = courtyard(60)
    work = Path(tempfile.mkdtemp(prefix="vc_node_bench_"))
    os.environ["CYCLONEDDS_URI"] = loopback_config(work / "cyclonedds.xml").as_uri()
    map_path = work / "map.vcmap"
    save_map(fmap, map_path)
    compass = AbsoluteCompass(fmap)
    compass.predict(images[0])
    alone = _alone(compass, images)
    runs = {
        "no_fusion": run_node(REPO / "src", False, args, work, map_path, camera, images),
        "fusion": run_node(REPO / "src", True, args, work, map_path, camera, images),
    }
    if args.baseline_src is not None:
        runs["baseline_fusion"] = run_node(args.baseline_src.resolve(), True, args, work, map_path, camera, images)
    alone += _alone(compass, images)
    result: dict = {
        "camera_hz": args.rate,
        "imu_hz": args.imu_rate,
        "seconds": args.seconds,
        "size": "640x480 bgr8",
        "load_average_1_5_15": [round(v, 2) for v in os.getloadavg()],  # other jobs on this 2-core machine
        **runs,
        "compass_alone": _ms(alone),
    }
    base = runs["no_fusion"]["node_latency"]["median_ms"]
    for name in runs:
        median = runs[name]["node_latency"]["median_ms"]
        result[f"{name}_latency_median_over_no_fusion"] = round(median / base, 2) if median and base else None
    print(json.dumps(result, indent=2))
    if args.output:
        args.output.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
