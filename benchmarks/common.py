"""What the ROS benchmarks share: a 640x480 ORB map of the shipped CC0 panorama and a stream
of game-like frames (random headings, tilt, light, blur, noise) rendered from it."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from viscompass.absolute import FeatureMap, MapView, build_feature_map, compact_map
from viscompass.atomic import write_bytes_atomic
from viscompass.camera import CameraModel
from viscompass.data import DEFAULT_PANORAMA, data_path
from viscompass.features import create_detector
from viscompass.ros import NodeParams
from viscompass.synthetic.panorama import random_jitter, render_view


def courtyard(frames: int, seed: int = 7) -> tuple[CameraModel, FeatureMap, list[np.ndarray], np.ndarray]:
    """Camera (640x480, 70 deg), a 16-view compacted ORB map, ``frames`` views and their headings (deg)."""
    pano = cv2.imread(str(data_path(DEFAULT_PANORAMA)))
    camera = CameraModel.from_fov(640, 480, 70.0)
    rng = np.random.default_rng(seed)
    views = [
        MapView(f"m{i}", math.radians(22.5 * i), (lambda i=i: render_view(pano, camera, math.radians(22.5 * i))))
        for i in range(16)
    ]
    fmap = compact_map(build_feature_map(views, create_detector("orb", 1000), camera))
    headings = rng.uniform(0, 360, frames)
    images = [render_view(pano, camera, math.radians(h), random_jitter(rng), rng) for h in headings]
    return camera, fmap, images, headings


#: The node parameters the ROS benchmarks set (their topics, under a prefix of their own).
NODE_TOPIC_KEYS = ("image_topic", "camera_info_topic", "pose_topic", "confidence_topic", "field_side_topic", "imu_topic")


def bench_node_params(prefix: str, imu: bool = False) -> NodeParams:
    """Node parameters on topics under ``prefix`` (an IMU topic with ``imu``: the node fuses)."""
    return NodeParams(
        image_topic=f"{prefix}/image_raw",
        camera_info_topic=f"{prefix}/camera_info",
        pose_topic=f"{prefix}/pose",
        confidence_topic=f"{prefix}/confidence",
        field_side_topic=f"{prefix}/field_side",
        imu_topic=f"{prefix}/imu" if imu else "",
    )


def start_node(
    work: Path,
    map_path: Path,
    params: NodeParams,
    domain: int,
    stats_path: Path,
    src: Path | None = None,
    extra: dict[str, float] | None = None,
) -> subprocess.Popen:
    """``viscompass ros-node`` on ``map_path`` with ``params`` (written to ``work/params.yaml``) in
    domain ``domain``, its output in ``work/node.log``; ``src``: the source tree to run (default: the
    interpreter's own); ``extra``: further numeric parameters (e.g. ``image_scale``)."""
    (work / "params.yaml").write_text(
        "visual_compass:\n  ros__parameters:\n"
        + "".join(f"    {k}: '{getattr(params, k)}'\n" for k in NODE_TOPIC_KEYS)
        + "".join(f"    {k}: {v}\n" for k, v in (extra or {}).items())
    )
    command = [sys.executable, "-m", "viscompass.cli", "ros-node", "--map", str(map_path)]
    command += ["--params-file", str(work / "params.yaml"), "--domain-id", str(domain), "--stats", str(stats_path)]
    env = {**os.environ, "PYTHONPATH": str(src)} if src is not None else None
    log = (work / "node.log").open("w")
    return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env)


def wait_until_matched(driver: Any, proc: subprocess.Popen, work: Path, timeout: float = 60.0) -> None:
    """Wait until the node subscribes to ``driver``'s images; exit with the node's log if it dies or never does."""
    deadline = time.monotonic() + timeout
    while not driver.matched():
        if time.monotonic() > deadline or proc.poll() is not None:
            raise SystemExit((work / "node.log").read_text())
        time.sleep(0.05)


def write_json(path: Path, result: Any) -> None:
    """A benchmark's result as indented JSON at ``path``, written atomically."""
    write_bytes_atomic(path, (json.dumps(result, indent=2) + "\n").encode())


def report_json(result: Any, output: Path | None) -> None:
    """Print a benchmark's result as JSON and, with ``output``, write it there (:func:`write_json`)."""
    print(json.dumps(result, indent=2))
    if output:
        write_json(output, result)
