"""A fuzz corpus through every reader: tracebacks, hangs and peak memory per input.

Builds about 2,000 damaged inputs from small valid ones, seeded, over five families, and feeds
each to the reader the commands use, each in a child forked from a warmed-up parent (so one
input's memory and time are its own):

- **map**: bit flips, truncations, a forged header length, forged metadata and array
  declarations with a valid digest, random bytes (``load_map``);
- **image**: PNG and JPEG with bit flips, truncations and forged dimensions (``read_image``);
- **dataset**: ``index.csv`` with damaged lines, fields and numbers (``load_dataset``);
- **camera**: ``camera.yaml`` with damaged keys, values, aliases and sizes
  (``CameraModel.from_camera_info_yaml``);
- **bag**: ROS 1, sqlite3 and mcap bags with flips, forged lengths and truncations (the bag
  readers of ``bag info``/``map``/``run``: topics, camera, tf headings, every frame).

An outcome is *ok* (a valid result), *refused* (a one-line ``ViscompassError``), *traceback* (any
other exception, or a message over one line), *hang* (over ``--timeout`` seconds, killed) or
*memory* (the child's peak resident memory over 1 GB: what the reading touched, with the pages
it shares with the parent counted only where it touches them). Target: no traceback, no hang, no
memory.

    python benchmarks/fuzz_corpus.py [--per-family 400] [--timeout 60] [-o results/fuzz_corpus.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pickle
import random
import shutil
import signal
import struct
import sys
import tempfile
import time
import zlib
from collections import Counter
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.common import write_json  # noqa: E402
from tests.support.bags import mutate, write_small_bag  # noqa: E402
from tests.support.datasets import camera_yaml, write_dataset  # noqa: E402
from viscompass.absolute import mapfile  # noqa: E402
from viscompass.absolute.mapfile import load_map, map_to_bytes  # noqa: E402
from viscompass.camera import CameraModel  # noqa: E402
from viscompass.data import DEFAULT_PANORAMA, data_path  # noqa: E402
from viscompass.errors import ViscompassError  # noqa: E402
from viscompass.images import read_image  # noqa: E402
from viscompass.io.dataset import load_dataset  # noqa: E402
from viscompass.ros import bag_headings, bags  # noqa: E402
from viscompass.synthetic.panorama import render_view  # noqa: E402

PEAK_LIMIT_KB = 1 << 20  # 1 GB, in ru_maxrss units (kB on Linux)
Case = tuple[str, str, Callable[[], object]]  # family, description, the reading to do


def flips(data: bytes, rng: random.Random, region: int | None = None) -> tuple[bytes, str]:
    buf = bytearray(data)
    n = rng.randint(1, 8)
    for _ in range(n):
        pos = rng.randrange(region or len(buf))
        buf[pos] ^= 1 << rng.randrange(8)
    return bytes(buf), f"{n} bit flips" + (f" in the first {region} bytes" if region else "")


def truncate(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    cut = rng.randrange(len(data))
    return data[:cut], f"cut at {cut}"


# -- maps --------------------------------------------------------------------------------


def forged_map(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """Edit one metadata value or one array declaration, keep the digest valid."""
    from safetensors.numpy import load, save

    (length,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + length])
    block = header["__metadata__"]
    meta = json.loads(block["viscompass"])
    values = [None, -1, 0, 1e308, float("nan"), "x" * 1000, [], {}, [1, 2], 2**63, True]
    if rng.random() < 0.5:
        key = rng.choice(list(meta))
        target, what = meta, key
        if isinstance(meta[key], list) and meta[key] and isinstance(meta[key][0], dict):
            target, what = rng.choice(meta[key]), rng.choice(list(meta[key][0]))
        elif isinstance(meta[key], dict) and meta[key]:
            target, what = meta[key], rng.choice(list(meta[key]))
        target[what] = rng.choice(values)
        meta_json = json.dumps(meta)
        tensors = dict(load(data))
        return save(tensors, metadata=dict(block, viscompass=meta_json, sha256=mapfile._digest(meta_json, tensors))), (
            f"forged metadata {key}.{what}"
        )
    name = rng.choice([k for k in header if k != "__metadata__"])
    entry = header[name]
    entry["dtype"] = rng.choice(["U8", "I32", "F32", "F64", "BF16", "I64", "ZZ"])
    entry["shape"] = [rng.choice([-1, 0, 1, 7, 2**31, 2**62]) for _ in range(rng.randint(0, 3))]
    body = data[8 + length :]
    raw = json.dumps(header).encode()
    return struct.pack("<Q", len(raw)) + raw + body, f"forged declaration of {name}"


def map_cases(base: bytes, n: int, rng: random.Random, work: Path) -> list[Case]:
    cases: list[Case] = []
    for i in range(n):
        kind = i % 6
        if kind == 0:
            data, what = flips(base, rng)
        elif kind == 1:
            data, what = flips(base, rng, region=min(len(base), 4096))
        elif kind == 2:
            data, what = truncate(base, rng)
        elif kind == 3:
            value = rng.choice([0, 1, 2**31, 2**63 - 1, len(base) * 2])
            data, what = struct.pack("<Q", value) + base[8:], f"header length {value}"
        elif kind == 4:
            data, what = forged_map(base, rng)
        else:
            data, what = rng.randbytes(rng.randrange(1, 4096)), "random bytes"
        path = work / f"m{i}.vcmap"
        path.write_bytes(data)
        cases.append(("map", what, lambda p=path: load_map(p)))
    return cases


# -- images ------------------------------------------------------------------------------


def forged_dimensions(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    width, height = rng.choice([(30000, 30000), (65535, 65535), (1, 2**31 - 1), (0, 0)])
    buf = bytearray(data)
    if data[:4] == b"\x89PNG":  # IHDR at 16, its CRC after the 13 data bytes
        buf[16:24] = struct.pack(">II", width, height)
        buf[29:33] = struct.pack(">I", zlib.crc32(bytes(buf[12:29])) & 0xFFFFFFFF)
    else:  # JPEG: height, width of the first SOF marker
        sof = next(i for i in range(2, len(buf) - 9) if buf[i] == 0xFF and buf[i + 1] in (0xC0, 0xC1, 0xC2))
        buf[sof + 5 : sof + 9] = struct.pack(">HH", min(height, 65535), min(width, 65535))
    return bytes(buf), f"declares {width}x{height}"


def image_cases(view: np.ndarray, n: int, rng: random.Random, work: Path) -> list[Case]:
    bases = {".png": cv2.imencode(".png", view)[1].tobytes(), ".jpg": cv2.imencode(".jpg", view)[1].tobytes()}
    cases: list[Case] = []
    for i in range(n):
        suffix = ".png" if i % 2 else ".jpg"
        base = bases[suffix]
        kind = (i // 2) % 3
        data, what = (flips(base, rng), truncate(base, rng), forged_dimensions(base, rng))[kind]
        path = work / f"i{i}{suffix}"
        path.write_bytes(data)
        cases.append(("image", f"{suffix} {what}", lambda p=path: read_image(p)))
    return cases


# -- datasets and cameras --------------------------------------------------------------------


def text_damage(text: str, rng: random.Random, pool: list[str]) -> tuple[str, str]:
    lines = text.splitlines()
    kind = rng.randrange(5)
    at = rng.randrange(len(lines))
    if kind == 0:
        lines[at] = lines[at].replace(rng.choice(lines[at] or "x"), rng.choice(pool), 1)
        what = f"line {at + 1} edited"
    elif kind == 1:
        del lines[at]
        what = f"line {at + 1} removed"
    elif kind == 2:
        lines.insert(at, rng.choice(pool) * rng.choice([1, 10, 100000]))
        what = f"line inserted at {at + 1}"
    elif kind == 3:
        blob = "".join(lines)
        cut = rng.randrange(len(blob) + 1)
        return blob[:cut] + rng.choice(pool), "truncated and joined"
    else:
        raw, flipped = flips("\n".join(lines).encode(), rng)
        return raw.decode("latin-1"), flipped
    return "\n".join(lines) + "\n", what


DATASET_POOL = [",", '"', "nan", "inf", "-1e309", "1e308", "\x00", "..", "/etc/passwd", "../../x.png", "ÿ", " ", "0x10", ""]
CAMERA_POOL = ["&a", "*a", "[", "{", "nan", "-1", "1e400", "\x00", "!!python/object:os.system", ": :", "- - -", "0"]


def dataset_cases(root: Path, n: int, rng: random.Random, work: Path) -> list[Case]:
    index = (root / "index.csv").read_text()
    cases: list[Case] = []
    for i in range(n):
        copy = work / f"d{i}"
        shutil.copytree(root, copy)
        text, what = text_damage(index, rng, DATASET_POOL)
        (copy / "index.csv").write_bytes(text.encode("utf-8", "surrogateescape"))
        cases.append(("dataset", what, lambda p=copy: [read_image(e.path) for e in load_dataset(p).entries]))
    return cases


def camera_cases(yaml_text: str, n: int, rng: random.Random, work: Path) -> list[Case]:
    cases: list[Case] = []
    for i in range(n):
        text, what = text_damage(yaml_text, rng, CAMERA_POOL)
        if i % 10 == 9:
            text, what = (
                "a: &a [x, x]\n" + "".join(f"a{k}: &a{k} [*a{k - 1 if k else ''}, *a{k - 1 if k else ''}]\n" for k in range(30)),
                ("alias bomb"),
            )
        path = work / f"c{i}.yaml"
        path.write_bytes(text.encode("utf-8", "surrogateescape"))
        cases.append(("camera", what, lambda p=path: CameraModel.from_camera_info_yaml(p.read_bytes(), origin=str(p))))
    return cases


# -- bags --------------------------------------------------------------------------------


def read_bag(bag: Path) -> None:
    with bags.open_bag(bag) as reader:
        bags.topic_table(reader)
        bags.bag_camera(reader, "/camera/image_raw")
        bag_headings.heading_track(reader, "/odom")
        for _frame in bags.iter_frames(reader, "/camera/image_raw"):
            pass


def bag_cases(n: int, rng: random.Random, work: Path) -> list[Case]:
    (work / "bases").mkdir()
    sources = {kind: write_small_bag(work / "bases", kind) for kind in ("ros1", "sqlite3", "mcap")}
    cases: list[Case] = []
    for i in range(n):
        kind = ("ros1", "sqlite3", "mcap")[i % 3]
        ops = [
            (rng.choice(["flip", "flip", "forge", "truncate"]), rng.randrange(1 << 20), rng.randrange(1 << 16))
            for _ in range(rng.randint(1, 4))
        ]
        source = sources[kind]
        into = work / f"b{i}"
        into.mkdir()
        if source.is_file():
            copy = into / source.name
            copy.write_bytes(mutate(source.read_bytes(), ops))
        else:
            copy = into / source.name
            shutil.copytree(source, copy)
            storage = next(p for p in copy.iterdir() if p.suffix in (".db3", ".mcap"))
            storage.write_bytes(mutate(storage.read_bytes(), ops))
        cases.append(("bag", f"{kind} {ops}", lambda p=copy: read_bag(p)))
    return cases


# -- running ------------------------------------------------------------------------------


def run_case(read: Callable[[], object], timeout: float) -> tuple[str, str, float, int]:
    """Outcome, detail, seconds and the child's peak memory (kB) of one reading, in a forked child."""
    rfd, wfd = os.pipe()
    start = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # the child: read, report, leave without running the parent's exit handlers
        os.close(rfd)
        try:
            read()
            result = ("ok", "")
        except ViscompassError as exc:
            text = str(exc)
            result = ("refused", text) if "\n" not in text and len(text) < 400 else ("traceback", f"long message: {text[:300]}")
        except BaseException as exc:  # noqa: BLE001 - what the corpus looks for
            result = ("traceback", f"{type(exc).__name__}: {str(exc)[:300]}")
        os.write(wfd, pickle.dumps(result))
        os._exit(0)
    os.close(wfd)
    deadline = start + timeout
    while True:
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            break
        if time.perf_counter() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.wait4(pid, 0)
            os.close(rfd)
            return "hang", f"over {timeout} s", timeout, 0
        time.sleep(0.002)
    with os.fdopen(rfd, "rb") as pipe:
        raw = pipe.read()
    seconds = time.perf_counter() - start
    if not raw:
        return "traceback", f"the child died (status {status})", seconds, usage.ru_maxrss
    outcome, detail = pickle.loads(raw)
    if usage.ru_maxrss > PEAK_LIMIT_KB:
        outcome, detail = "memory", f"peak {usage.ru_maxrss / 1024:.0f} MB; {detail}"
    return outcome, detail, seconds, usage.ru_maxrss


def build_corpus(per_family: int, rng: random.Random, work: Path) -> list[Case]:
    panorama = cv2.imread(str(data_path(DEFAULT_PANORAMA)))
    camera = CameraModel.from_fov(160, 120, 70.0)
    views = [render_view(panorama, camera, math.radians(45.0 * k)) for k in range(4)]
    from viscompass.absolute import MapView, build_feature_map
    from viscompass.features import create_detector

    fmap = build_feature_map(
        [MapView(f"v{k}", math.radians(45.0 * k), lambda v=v: v) for k, v in enumerate(views)],
        create_detector("orb", 200),
        camera,
    )
    dataset = write_dataset(work / "dataset", views, [45.0 * k for k in range(4)], camera_yaml(camera))
    for family in ("maps", "images", "datasets", "cameras", "bags"):
        (work / family).mkdir()
    return [
        *map_cases(map_to_bytes(fmap), per_family, rng, work / "maps"),
        *image_cases(views[0], per_family, rng, work / "images"),
        *dataset_cases(dataset, per_family, rng, work / "datasets"),
        *camera_cases(camera_yaml(camera), per_family, rng, work / "cameras"),
        *bag_cases(per_family, rng, work / "bags"),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-family", type=int, default=400, help="inputs per family (default 400: 2,000 in all)")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds before an input counts as a hang")
    parser.add_argument("--seed", type=int, default=18)
    parser.add_argument("-o", "--output", type=Path, default=REPO / "benchmarks" / "results" / "fuzz_corpus.json")
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="vc_fuzz_"))
    try:
        cases = build_corpus(args.per_family, random.Random(args.seed), work)
        outcomes: Counter[tuple[str, str]] = Counter()
        worst: dict[str, dict] = {}
        failures = []
        for family, what, read in cases:
            outcome, detail, seconds, peak_kb = run_case(read, args.timeout)
            outcomes[(family, outcome)] += 1
            top = worst.setdefault(family, {"seconds": 0.0, "peak_mb": 0.0})
            top["seconds"] = round(max(top["seconds"], seconds), 3)
            top["peak_mb"] = round(max(top["peak_mb"], peak_kb / 1024), 1)
            if outcome in ("traceback", "hang", "memory"):
                failures.append({"family": family, "input": what, "outcome": outcome, "detail": detail})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    families = sorted({family for family, _ in outcomes})
    table = {
        f: {o: outcomes[(f, o)] for o in ("ok", "refused", "traceback", "hang", "memory") if outcomes[(f, o)]} for f in families
    }
    result = {"inputs": len(cases), "by_family": table, "worst": worst, "failures": failures}
    write_json(args.output, result)
    for family in families:
        print(f"{family:8s} {table[family]}  slowest {worst[family]['seconds']} s, peak {worst[family]['peak_mb']} MB")
    print(f"{len(cases)} inputs, {len(failures)} tracebacks/hangs/memory; written {args.output}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
