"""Latency of the live node over DDS, against the compass alone in the same run.

Starts ``viscompass ros-node`` in a subprocess (loopback-only Cyclone DDS, a domain id of its
own), publishes 640x480 bgr8 frames at 30 Hz as a camera driver would (sensor-data QoS, with
camera_info), and receives the poses. Reported:

- **node latency**: image received -> heading published, measured inside the node;
- **end to end**: the driver's header stamp -> pose received here (same clock);
- **compass alone**: ``AbsoluteCompass.predict`` on the same frames, before and after: wall
  time, and CPU time per frame (``time.process_time``, all threads), which a loaded machine
  does not inflate;
- **CPU in the node**: per published frame the worker thread's CPU time in decode + compass,
  fusion and publishing, and per thread name the node process's CPU over the run (the DDS
  receive threads run the message callbacks, e.g. the 200 Hz IMU);
- **dropped for processing time**: frames replaced by a newer one while the worker was busy,
  or too old when their turn came (the node's ``dropped`` + ``stale``).

Node runs in one benchmark: without fusion, with fusion and a 200 Hz IMU (``sensor_msgs/Imu``
published beside the camera), and with ``--baseline-src`` both again with another tree's node
(e.g. the base commit's ``src``), whose compass alone is timed too (in a subprocess), and with
``--image-scale`` this tree's node with fusion at that ``image_scale``.

    python benchmarks/node_latency.py [--seconds 20] [--rate 30] [--baseline-src ../base/src] [--image-scale 0.5]
        [-o results/node_latency.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import bench_node_params, courtyard, report_json, start_node, wait_until_matched  # noqa: E402
from viscompass.absolute import AbsoluteCompass, load_map, save_map  # noqa: E402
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


def _alone(compass: AbsoluteCompass, images: list[np.ndarray], cpu: list[float] | None = None) -> list[float]:
    """Wall time per ``predict`` (s); ``cpu`` collects the process's CPU time per frame."""
    out = []
    for img in images:
        t0, c0 = time.perf_counter(), time.process_time()
        compass.predict(img)
        out.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
    return out


def _thread_cpu(pid: int) -> dict[str, float]:
    """CPU time (s) so far of process ``pid``'s threads, summed by thread name, and ``total``."""
    tick = os.sysconf("SC_CLK_TCK")
    out: dict[str, float] = {"total": 0.0}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = (task / "stat").read_text()
        except OSError:  # the thread ended meanwhile
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2 :].split()
        seconds = (int(fields[11]) + int(fields[12])) / tick
        out[name] = out.get(name, 0.0) + seconds
        out["total"] += seconds
    return out


def _alone_cpu(src: Path, map_path: Path, images_path: Path) -> list[float]:
    """CPU time per frame (s) of another tree's compass on the saved map and frames (a subprocess)."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    command = [sys.executable, str(Path(__file__).resolve()), "--alone", str(map_path), str(images_path)]
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    return [float(v) for v in json.loads(done.stdout.strip().splitlines()[-1])]


def alone_main(map_path: Path, images_path: Path) -> int:
    """``--alone``: CPU time per frame of this interpreter's compass (its ``PYTHONPATH``), as JSON."""
    compass = AbsoluteCompass(load_map(map_path))
    images = list(np.load(images_path))
    compass.predict(images[0])
    cpu: list[float] = []
    for _ in range(2):
        _alone(compass, images, cpu)
    print(json.dumps(cpu))
    return 0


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


def run_node(src: Path, fusing: bool, args: argparse.Namespace, work: Path, map_path: Path, camera, images, extra=None) -> dict:  # type: ignore[no-untyped-def]
    """One node run (tree ``src``, with or without fusion, ``extra`` node parameters): its stats
    and the end-to-end latency."""
    from viscompass.ros.dds import DdsTransport

    domain = 1 + (os.getpid() * 13 + int(time.time() * 10)) % 200
    params = bench_node_params(f"/bench{os.getpid()}", imu=fusing)
    stats_path = work / f"stats_{domain}.json"
    proc = start_node(work, map_path, params, domain, stats_path, src, extra)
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
    cpu_start = _thread_cpu(proc.pid)
    sent: list[int] = []
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < args.seconds:
        sent.append(driver.publish(images[k % len(images)], camera))
        k += 1
        time.sleep(max(0.0, start + k / args.rate - time.monotonic()))
    time.sleep(1.0)
    cpu_end = _thread_cpu(proc.pid)
    if imu is not None:
        imu.stop()
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(30)
    except subprocess.TimeoutExpired:  # on a loaded machine a node may hang in DDS shutdown after writing its stats
        proc.kill()
        proc.wait(10)
    stats = json.loads(stats_path.read_text())
    processed = stats.get("processed") or 0
    sent_set = set(sent)
    poses = [p for p in listener.poses[first:] if p.stamp_ns in sent_set]
    e2e = [(p.received_ns - p.stamp_ns) * 1e-9 for p in poses]
    return {
        "frames_sent": len(sent),
        "answered": len(poses),
        "imu_sent": 0 if imu is None else imu.sent,
        "fused_published": len(listener.fused) if fusing else 0,
        "node": {k: stats.get(k) for k in ("received", "processed", "published", "dropped", "stale", "bad", "imu_late")},
        "dropped_for_processing": (stats.get("dropped") or 0) + (stats.get("stale") or 0),
        "node_latency": {"median_ms": stats.get("latency_ms_median"), "p99_ms": stats.get("latency_ms_p99")},
        "node_stages": {k: v for k, v in stats.items() if k.split("_")[0] in ("wait", "compass", "fusion", "publish")},
        # the whole node process (start-up and map loading included) per processed frame
        "node_process_cpu_ms_per_frame": round(stats["process_cpu_s"] * 1e3 / processed, 2)
        if processed and "process_cpu_s" in stats
        else None,
        "node_thread_cpu_s": stats.get("thread_cpu_s"),
        # measured from outside over the timed window (any tree): the node's CPU per answered frame
        # and per thread name ("recv" runs the DDS callbacks: images and IMU; "python" the worker)
        "window_cpu_ms_per_answered": round((cpu_end["total"] - cpu_start["total"]) * 1e3 / max(1, len(poses)), 2),
        "window_thread_cpu_s": {k: round(v - cpu_start.get(k, 0.0), 2) for k, v in cpu_end.items()},
        "end_to_end": _ms(e2e),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--rate", type=float, default=30.0, help="camera frame rate (Hz)")
    parser.add_argument("--imu-rate", type=float, default=200.0, help="IMU rate (Hz) of the runs with fusion")
    parser.add_argument("--baseline-src", type=Path, help="also run this tree's node with fusion (e.g. the base commit's src)")
    parser.add_argument("--image-scale", type=float, help="also run this tree's node with fusion at this image_scale")
    parser.add_argument("-o", "--output", type=Path)
    parser.add_argument("--alone", nargs=2, type=Path, metavar=("MAP", "IMAGES_NPY"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.alone:
        return alone_main(*args.alone)
    camera, fmap, images, headings = courtyard(60)
    work = Path(tempfile.mkdtemp(prefix="vc_node_bench_"))
    os.environ["CYCLONEDDS_URI"] = loopback_config(work / "cyclonedds.xml").as_uri()
    map_path = work / "map.vcmap"
    save_map(fmap, map_path)
    compass = AbsoluteCompass(fmap)
    compass.predict(images[0])
    alone_cpu: list[float] = []
    alone = _alone(compass, images, alone_cpu)
    base = None if args.baseline_src is None else args.baseline_src.resolve()
    runs: dict[str, dict] = {}
    for fusing, name in ((False, "no_fusion"), (True, "fusion")):  # each tree's run next to the other's
        runs[name] = run_node(REPO / "src", fusing, args, work, map_path, camera, images)
        if base is not None:
            runs[f"baseline_{name}"] = run_node(base, fusing, args, work, map_path, camera, images)
            ours, theirs = runs[name]["window_cpu_ms_per_answered"], runs[f"baseline_{name}"]["window_cpu_ms_per_answered"]
            runs[name]["window_cpu_per_answered_over_baseline"] = round(ours / theirs, 3) if theirs else None
    if args.image_scale is not None:
        extra = {"image_scale": args.image_scale}
        runs["fusion_scaled"] = run_node(REPO / "src", True, args, work, map_path, camera, images, extra)
    baseline_cpu: list[float] = []
    alone += _alone(compass, images, alone_cpu)
    this_cpu: list[float] = []
    if base is not None:  # both trees' compass in fresh processes, alternating: the same load for each
        np.save(work / "images.npy", np.stack(images))
        for _ in range(3):
            this_cpu += _alone_cpu(REPO / "src", map_path, work / "images.npy")
            baseline_cpu += _alone_cpu(base, map_path, work / "images.npy")
    result: dict = {
        "camera_hz": args.rate,
        "imu_hz": args.imu_rate,
        "seconds": args.seconds,
        "size": "640x480 bgr8",
        "load_average_1_5_15": [round(v, 2) for v in os.getloadavg()],  # other jobs on this 2-core machine
        **runs,
        "compass_alone": _ms(alone),
        "compass_alone_cpu": _ms(alone_cpu),
    }
    if baseline_cpu:
        result["this_compass_alone_cpu_alternating"] = _ms(this_cpu)
        result["baseline_compass_alone_cpu_alternating"] = _ms(baseline_cpu)
        result["compass_cpu_median_over_baseline"] = round(float(np.median(this_cpu) / np.median(baseline_cpu)), 3)
        for name in ("no_fusion", "fusion"):
            ours, theirs = runs[name]["node_latency"]["median_ms"], runs[f"baseline_{name}"]["node_latency"]["median_ms"]
            result[f"{name}_latency_median_over_baseline"] = round(ours / theirs, 3) if ours and theirs else None
    plain = runs["no_fusion"]["node_latency"]["median_ms"]
    for name in runs:
        median = runs[name]["node_latency"]["median_ms"]
        result[f"{name}_latency_median_over_no_fusion"] = round(median / plain, 2) if median and plain else None
    report_json(result, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
