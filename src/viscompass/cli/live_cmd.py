"""``viscompass live``: the seed's dummy handler for a webcam or a video, headless.

With ``--map`` it prints one line per frame (frame, heading, confidence, field side, matches).
With ``--record DIR`` it builds a dataset folder: type a heading in degrees (optionally
followed by the position ``x y`` in metres) and Enter to save the current frame; ``q`` quits.
``index.csv`` is rewritten atomically after every saved frame, so nothing is lost on a crash.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ViscompassError
from .builders import compass_from_args
from .common import CliContext
from .options import add_camera_options, add_compass_options, positive_int

if TYPE_CHECKING:
    from ..io.sources import FrameSource


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("live", help="run the compass on a webcam or video, or record a map dataset")
    parser.add_argument("--source", required=True, metavar="CAMERA_INDEX|VIDEO", help="camera index (0, 1, ...) or video file")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--map", type=Path, metavar="MAP", help="print heading and confidence per frame")
    mode.add_argument("--record", type=Path, metavar="DIR", help="save frames at headings typed on the keyboard")
    parser.add_argument(
        "--max-frames", type=positive_int, metavar="N", help="stop after N frames (recording: after saving N in this session)"
    )
    add_compass_options(parser)
    add_camera_options(parser)
    parser.set_defaults(func=cmd_live)


def cmd_live(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..io.sources import FrameSource

    with FrameSource(args.source) as source:
        if args.map is not None:
            return _run_compass(args, ctx, source)
        return _record(args, ctx, source)


def _run_compass(args: argparse.Namespace, ctx: CliContext, source: FrameSource) -> int:
    from ..io.predictions import heading_cell

    compass = compass_from_args(args)
    print("frame,t,heading_deg,confidence,p_opponent_half,matches", flush=True)
    frame_no = 0
    start = time.monotonic()
    for frame in source.frames():
        # a video's time is its frame clock; a camera's is the wall clock (frames are dropped)
        t = time.monotonic() - start if source.newest_only or not source.fps else frame_no / source.fps
        try:
            p = compass.predict(frame)
            heading = heading_cell(p.heading_deg, 2)
            print(
                f"{frame_no},{t:.3f},{heading},{p.confidence:.3f},{p.estimate.p_opponent_half:.3f},{p.estimate.matches}",
                flush=True,
            )
        except ViscompassError as exc:
            ctx.warn(f"frame {frame_no}: {exc}")
            print(f"{frame_no},{t:.3f},,0.000,0.500,0", flush=True)
        frame_no += 1
        if args.max_frames is not None and frame_no >= args.max_frames:
            break
    return 0


def _parse_record_line(line: str) -> tuple[float, float | None, float | None]:
    parts = line.replace(",", " ").split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"{line.strip()!r} is not 'HEADING_DEG [X Y]'") from None
    if len(values) == 1 and math.isfinite(values[0]):
        return values[0] % 360.0, None, None
    if len(values) == 3 and all(math.isfinite(v) for v in values):
        return values[0] % 360.0, values[1], values[2]
    raise ValueError(f"{line.strip()!r} is not 'HEADING_DEG [X Y]'")


def _record(args: argparse.Namespace, ctx: CliContext, source: FrameSource) -> int:
    import cv2

    from ..atomic import write_bytes_atomic
    from ..io.dataset import CAMERA_NAME, INDEX_NAME, DatasetEntry, load_dataset, write_index

    root: Path = args.record
    root.mkdir(parents=True, exist_ok=True)
    entries: list[DatasetEntry] = list(load_dataset(root).entries) if (root / INDEX_NAME).is_file() else []
    if args.camera is not None:
        if not args.camera.is_file():
            raise ViscompassError(f"camera file {args.camera} does not exist; check the path")
        shutil.copyfile(args.camera, root / CAMERA_NAME)
    taken = {e.file for e in entries}
    counter = len(entries)
    saved = 0
    print("type a heading in degrees [x y] and Enter to save the current frame; q to quit", file=sys.stderr, flush=True)
    for line in sys.stdin:
        if line.strip().lower() in ("q", "quit", "exit"):
            break
        if not line.strip():
            continue
        try:
            heading, x, y = _parse_record_line(line)
        except ValueError as exc:
            ctx.warn(str(exc))
            continue
        frame = source.read()
        if frame is None:
            ctx.warn("the source has no more frames")
            break
        while f"{counter:04d}.png" in taken:
            counter += 1
        name = f"{counter:04d}.png"
        ok, png = cv2.imencode(".png", frame)
        if not ok:
            ctx.warn(f"could not encode frame {counter}; not saved")
            continue
        write_bytes_atomic(root / name, png.tobytes())
        taken.add(name)
        saved += 1
        entries.append(DatasetEntry(name, root / name, heading, x, y))
        write_index(root, entries)
        print(f"saved {name} at {heading:.1f} deg", file=sys.stderr, flush=True)
        if args.max_frames is not None and saved >= args.max_frames:
            break
    ctx.info(f"{root}: {len(entries)} frames in {INDEX_NAME}")
    return 0
