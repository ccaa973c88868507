"""Soak the live node: does its memory stay flat over a long run with malformed messages mixed in?

Starts ``viscompass ros-node`` in a subprocess (loopback-only Cyclone DDS, a domain id of its
own) and publishes 640x480 bgr8 frames at ``--rate`` Hz for ``--minutes``, a share
``--malformed`` of them damaged in turn: data cut short, an unknown encoding, a row step that
disagrees with the width, a header declaring 30000x30000 pixels, and zero size. Every
``--sample`` seconds it reads the node's resident memory (``VmRSS``). Reported: the memory after
the first minute and at the end (the growth is the target: under 5 MB), the node's own counts
(frames received, published, bad, dropped) and the poses received here.

    python benchmarks/node_soak.py [--minutes 30] [--rate 30] [--malformed 0.02] [-o results/node_soak.json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.common import bench_node_params, courtyard, start_node, wait_until_matched, write_json  # noqa: E402
from viscompass.absolute import save_map  # noqa: E402
from viscompass.ros.dds_camera import CameraDriver, CompassListener, image_message, loopback_config  # noqa: E402

DAMAGE = ("truncated data", "unknown encoding", "wrong step", "declares 30000x30000", "zero size")


def damaged(image, stamp: int, kind: str):
    """An image message of ``image`` with one kind of damage."""
    msg = image_message(image, stamp, None)
    if kind == "truncated data":
        msg.data = msg.data[: len(msg.data) // 3]
    elif kind == "unknown encoding":
        msg.encoding = "bayer_weird42"
    elif kind == "wrong step":
        msg.step = msg.step + 7
    elif kind == "declares 30000x30000":
        msg.height = msg.width = 30000
        msg.step = 30000 * 3
    else:
        msg.height = msg.width = msg.step = 0
        msg.data = []
    return msg


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for process {pid}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--rate", type=float, default=30.0, help="camera frame rate (Hz)")
    parser.add_argument("--malformed", type=float, default=0.02, help="share of damaged messages")
    parser.add_argument("--sample", type=float, default=10.0, help="seconds between memory samples")
    parser.add_argument("-o", "--output", type=Path, default=REPO / "benchmarks" / "results" / "node_soak.json")
    args = parser.parse_args(argv)
    camera, fmap, images, _ = courtyard(60)
    work = Path(tempfile.mkdtemp(prefix="vc_node_soak_"))
    os.environ["CYCLONEDDS_URI"] = loopback_config(work / "cyclonedds.xml").as_uri()
    domain = 1 + (os.getpid() * 17 + int(time.time())) % 200
    map_path = work / "map.vcmap"
    save_map(fmap, map_path)
    params = bench_node_params(f"/soak{os.getpid()}")
    from viscompass.ros.dds import DdsTransport

    proc = start_node(work, map_path, params, domain, work / "stats.json")
    dds = DdsTransport(domain, print)
    driver, listener = CameraDriver(dds, params), CompassListener(dds, params)
    wait_until_matched(driver, proc, work)
    rng = random.Random(5)
    samples: list[tuple[float, float]] = []
    sent = bad_sent = 0
    start = next_sample = time.monotonic()
    while (now := time.monotonic()) - start < args.minutes * 60:
        if now >= next_sample:
            samples.append((round(now - start, 1), round(rss_mb(proc.pid), 2)))
            next_sample += args.sample
        stamp = time.time_ns()
        if rng.random() < args.malformed:
            driver.image.write(damaged(images[sent % len(images)], stamp, DAMAGE[bad_sent % len(DAMAGE)]))
            bad_sent += 1
        else:
            driver.publish(images[sent % len(images)], camera)
        sent += 1
        time.sleep(max(0.0, start + sent / args.rate - time.monotonic()))
    samples.append((round(time.monotonic() - start, 1), round(rss_mb(proc.pid), 2)))
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    proc.wait(60)
    stats = json.loads((work / "stats.json").read_text())
    after_first_minute = next(rss for t, rss in samples if t >= 60.0) if args.minutes > 1 else samples[0][1]
    result = {
        "minutes": args.minutes,
        "rate_hz": args.rate,
        "messages_sent": sent,
        "malformed_sent": bad_sent,
        "poses_received": len(listener.poses),
        "node": {k: stats[k] for k in ("received", "published", "bad", "dropped", "stale") if k in stats},
        "rss_mb_after_first_minute": after_first_minute,
        "rss_mb_end": samples[-1][1],
        "rss_growth_mb": round(samples[-1][1] - after_first_minute, 2),
        "rss_mb_max": max(rss for _, rss in samples),
        "samples": samples,
        "load_average": os.getloadavg(),
    }
    write_json(args.output, result)
    print(json.dumps({k: v for k, v in result.items() if k != "samples"}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
