"""``kill -9`` at random moments: is any output clobbered, any map unloadable, any temporary left?

For each of four writers it first completes one run (the "old" output), then starts the same
run again and again and kills it with SIGKILL at a moment drawn uniformly over a full run's
duration, and checks after each kill:

- **map build** ``DATASET -o OUT.vcmap``: ``OUT.vcmap`` loads (the old map or the new one);
- **bag run** ``BAG --map M -o OUT.csv`` and ``-o OUT_BAG``: the CSV is the old one or a whole
  new one; the output bag is absent or a bag that opens and holds every frame;
- **live --record** ``DIR`` (headings fed on stdin every 50 ms): ``DIR`` loads as a dataset and
  every image it lists reads;
- **ros-node --record** (the recording path ``record_map`` in its own process, fed by an
  in-process transport standing in for DDS): the map, where it exists, loads; the captures
  folder loads as a dataset; the next step the tool names (``map build CAPTURES -o OUT``) works.

After the trials one run of each completes, and then no ``.NAME.PID.*.tmp`` may be left beside
any output. Results go to ``benchmarks/results/kill_robustness.json``.

    python benchmarks/kill_robustness.py [--trials 10] [-o results/kill_robustness.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402

from benchmarks.common import courtyard  # noqa: E402
from tests.support.bags import Frame, write_bag  # noqa: E402
from tests.support.datasets import camera_yaml, write_dataset  # noqa: E402
from viscompass.absolute import load_map, save_map  # noqa: E402
from viscompass.errors import ViscompassError  # noqa: E402
from viscompass.images import read_image  # noqa: E402
from viscompass.io.dataset import load_dataset  # noqa: E402

CLI = [sys.executable, "-m", "viscompass.cli", "-q"]

RECORD_SCRIPT = """
import math, sys, threading, time
from pathlib import Path
import cv2
from tests.support.messages import image_message_of
from viscompass.camera import CameraModel
from viscompass.ros import NodeParams, record_map

views = [cv2.imread(str(p)) for p in sorted(Path(sys.argv[2]).glob("*.png"))]
camera = CameraModel.from_camera_info_yaml(Path(sys.argv[3]).read_bytes())

def transport(recorder, params, domain, stop, warn):
    for k, view in enumerate(views):
        recorder.offer(image_message_of(view, (10 + k, 0)))
        recorder.capture(math.radians(22.5 * k))
        time.sleep(0.05)
    stop.set()

record_map(Path(sys.argv[1]), NodeParams(), camera=camera, keys=[], transport=transport)
"""


def temporaries(folder: Path) -> list[str]:
    """Temporary files and folders of atomic writes anywhere under ``folder``."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*.tmp"))


def run_to_end(cmd: list[str], stdin: bytes | None = None) -> float:
    start = time.perf_counter()
    done = subprocess.run(cmd, input=stdin, capture_output=True, env=ENV, cwd=REPO)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[:6])} ... failed ({done.returncode}): {done.stderr.decode()[-2000:]}")
    return time.perf_counter() - start


def kill_at(cmd: list[str], moment: float, stdin_lines: list[bytes] | None = None) -> bool:
    """Run ``cmd`` and SIGKILL it ``moment`` seconds in; whether it was still running."""
    child = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV, cwd=REPO)
    deadline = time.perf_counter() + moment
    assert child.stdin is not None
    try:
        for line in stdin_lines or []:
            if time.perf_counter() >= deadline or child.poll() is not None:
                break
            child.stdin.write(line)
            child.stdin.flush()
            time.sleep(0.05)
    except BrokenPipeError:
        pass
    time.sleep(max(0.0, deadline - time.perf_counter()))
    running = child.poll() is None
    if running:
        os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    return running


def check_map(path: Path) -> str | None:
    try:
        load_map(path)
    except ViscompassError as exc:
        return f"map {path.name} does not load: {exc}"
    return None


def check_dataset(root: Path) -> str | None:
    if not (root / "index.csv").exists():
        return None  # killed before the first capture
    try:
        for entry in load_dataset(root).entries:
            read_image(entry.path)
    except ViscompassError as exc:
        return f"dataset {root.name}: {exc}"
    return None


def check_bag_outputs(csv_path: Path, old_csv: bytes, bag: Path, frames: int) -> str | None:
    data = csv_path.read_bytes()
    if data != old_csv and len(data.decode().strip().splitlines()) != frames + 1:
        return f"{csv_path.name} is neither the old CSV nor a whole new one"
    if bag.exists():
        from rosbags.highlevel import AnyReader

        with AnyReader([bag]) as reader:
            if reader.message_count < frames:
                return f"output bag holds {reader.message_count} messages, fewer than the {frames} frames"
        shutil.rmtree(bag)  # a completed run's bag; the next run needs the name free
    return None


def trials(name: str, n: int, full: float, once: Callable[[float], str | None], rng: random.Random) -> dict:
    """``n`` kills at uniform moments in ``[0, full]``, each followed by the invariant check."""
    problems, killed = [], 0
    for _ in range(n):
        problem = once(rng.uniform(0.0, full))
        killed += problem != "completed"
        if problem not in (None, "completed"):
            problems.append(problem)
    print(f"{name}: {n} trials over {full:.1f} s, {killed} killed mid-run, {len(problems)} problems", flush=True)
    return {"trials": n, "full_run_s": round(full, 2), "killed_mid_run": killed, "problems": problems}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10, help="kills per writer (default 10)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("-o", "--output", type=Path, default=REPO / "benchmarks" / "results" / "kill_robustness.json")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    work = Path(tempfile.mkdtemp(prefix="vc_kill_"))
    try:
        results = run_all(work, args.trials, rng)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    args.output.write_text(json.dumps(results, indent=2) + "\n")
    bad = sum(len(r["problems"]) + len(r["temporaries_after_next_run"]) for r in results.values())
    print(f"{sum(r['trials'] for r in results.values())} kills, {bad} problems; written {args.output}")
    return 1 if bad else 0


def run_all(work: Path, n: int, rng: random.Random) -> dict:
    camera, fmap, images, headings = courtyard(60)
    dataset = write_dataset(work / "views", images[:24], [float(h) for h in headings[:24]], camera_yaml(camera))
    map_path = work / "map.vcmap"
    save_map(fmap, map_path)
    bag = write_bag(
        work / "in_bag", [Frame(i / 30, img, math.radians(h)) for i, (img, h) in enumerate(zip(images, headings))], camera
    )
    video = work / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (camera.width, camera.height))
    for img in images:
        writer.write(img)
    writer.release()
    results = {}

    out_map = work / "out" / "built.vcmap"
    build = [*CLI, "map", "build", str(dataset), "-o", str(out_map)]
    out_map.parent.mkdir()
    full = run_to_end(build)

    def build_once(t: float) -> str | None:
        ran = kill_at(build, t)
        return check_map(out_map) or (None if ran else "completed")

    results["map build"] = trials("map build", n, full, build_once, rng)
    run_to_end(build)
    results["map build"]["temporaries_after_next_run"] = temporaries(out_map.parent)

    out_csv, out_bag = work / "bag_out" / "h.csv", work / "bag_out" / "h_bag"
    out_csv.parent.mkdir()
    csv_run = [*CLI, "bag", "run", str(bag), "--image-topic", "/camera/image_raw", "--map", str(map_path), "-o", str(out_csv)]
    bag_run = [*CLI, "bag", "run", str(bag), "--image-topic", "/camera/image_raw", "--map", str(map_path), "-o", str(out_bag)]
    full = run_to_end(csv_run)
    old_csv = out_csv.read_bytes()

    def bag_once(t: float) -> str | None:
        ran = kill_at(csv_run, t / 2) | kill_at(bag_run, t)
        problem = check_bag_outputs(out_csv, old_csv, out_bag, len(images))
        return problem if problem or ran else "completed"

    results["bag run"] = trials("bag run", n, 2 * full, bag_once, rng)
    run_to_end(csv_run)
    run_to_end(bag_run)
    results["bag run"]["temporaries_after_next_run"] = temporaries(out_csv.parent)

    record_dir = work / "rec"
    lines = [f"{22.5 * k:.1f}\n".encode() for k in range(40)] + [b"q\n"]
    live = [*CLI, "live", "--source", str(video), "--record", str(record_dir), "--camera", str(dataset / "camera.yaml")]
    full = run_to_end(live, b"".join(lines))

    def live_once(t: float) -> str | None:
        ran = kill_at(live, t, lines)
        return check_dataset(record_dir) or (None if ran else "completed")

    results["live --record"] = trials("live --record", n, full, live_once, rng)
    run_to_end(live, b"".join(lines))
    results["live --record"]["temporaries_after_next_run"] = temporaries(record_dir)

    rec_map = work / "node" / "rec.vcmap"
    rec_map.parent.mkdir()
    node = [sys.executable, "-c", RECORD_SCRIPT, str(rec_map), str(dataset), str(dataset / "camera.yaml")]
    full = run_to_end(node)

    def node_once(t: float) -> str | None:
        captures = rec_map.with_name("rec.captures")
        shutil.rmtree(captures, ignore_errors=True)
        rec_map.unlink(missing_ok=True)
        ran = kill_at(node, t)
        problem = (check_map(rec_map) if rec_map.exists() else None) or check_dataset(captures)
        if problem is None and (captures / "index.csv").exists() and not rec_map.exists():
            run_to_end([*CLI, "map", "build", str(captures), "-o", str(rec_map)])  # the step the tool names
            problem = check_map(rec_map)
        return problem or (None if ran else "completed")

    results["ros-node --record"] = trials("ros-node --record", n, full, node_once, rng)
    shutil.rmtree(rec_map.with_name("rec.captures"), ignore_errors=True)
    run_to_end(node)
    results["ros-node --record"]["temporaries_after_next_run"] = temporaries(rec_map.parent)
    return results


ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO / "src"), str(REPO)])}

if __name__ == "__main__":
    sys.exit(main())
