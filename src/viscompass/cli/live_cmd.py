"""``viscompass live``: the seed's dummy handler for a webcam or a video, headless.

With ``--map`` it prints one line per frame (frame, heading, confidence, field side, matches).
With ``--record DIR`` it builds a dataset folder: type a heading in degrees (optionally
followed by the position ``x y`` in metres) and Enter to save the current frame; ``q`` quits.
``index.csv`` is rewritten atomically after every saved frame, so nothing is lost on a crash.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ViscompassError
from .builders import compass_from_args
from .common import CliContext
from .options import add_camera_options, add_compass_options, add_web_option, positive_int

if TYPE_CHECKING:
    from ..io.sources import FrameSource


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("live", help="run the compass on a webcam or video, or record a map dataset")
    parser.add_argument("--source", required=True, metavar="CAMERA_INDEX|VIDEO", help="camera index (0, 1, ...) or video file")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--map", type=Path, metavar="MAP", help="print heading and confidence per frame")
    mode.add_argument("--record", type=Path, metavar="DIR", help="save frames at headings typed on the keyboard")
    add_web_option(parser, "with --map: ")
    parser.add_argument(
        "--max-frames", type=positive_int, metavar="N", help="stop after N frames (recording: after saving N in this session)"
    )
    add_compass_options(parser)
    add_camera_options(parser)
    parser.set_defaults(func=cmd_live)


def cmd_live(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..io.sources import FrameSource

    if args.web is not None and args.map is None:
        raise ViscompassError("--web shows the compass: give it with --map MAP")
    if args.web is not None and not 0 <= args.web <= 65535:
        raise ViscompassError(f"--web {args.web} is not a port: give 1..65535 (or 0 for a free one)")
    with FrameSource(args.source) as source:
        if args.map is not None:
            return _run_compass(args, ctx, source)
        return _record(args, ctx, source)


def _run_compass(args: argparse.Namespace, ctx: CliContext, source: FrameSource) -> int:
    from ..io.live import LIVE_HEADER, format_live_row, live_predictions

    compass = compass_from_args(args)
    view = None
    if args.web is not None:
        from ..io.live_web import LiveView

        view = LiveView(args.web).start()
        ctx.info(f"live view: {view.url} (this computer only; Ctrl-C stops)")
    try:
        print(LIVE_HEADER, flush=True)
        for row in live_predictions(compass, source, max_frames=args.max_frames, warn=ctx.warn):
            print(format_live_row(row), flush=True)
            if view is not None:
                view.update(row)
    finally:
        if view is not None:
            view.close()
    return 0


def _prompted_stdin() -> Iterator[str]:
    """The lines of stdin, the prompt printed when the first one is asked for."""
    print("type a heading in degrees [x y] and Enter to save the current frame; q to quit", file=sys.stderr, flush=True)
    yield from sys.stdin


def _record(args: argparse.Namespace, ctx: CliContext, source: FrameSource) -> int:
    from ..io.dataset import INDEX_NAME
    from ..io.live import record_dataset

    def saved(name: str, heading: float) -> None:
        print(f"saved {name} at {heading:.1f} deg", file=sys.stderr, flush=True)

    if args.camera is not None and args.hfov is not None:
        raise ViscompassError("give --camera YAML or --hfov DEG, not both")
    run = record_dataset(
        source,
        args.record,
        _prompted_stdin(),
        camera_file=args.camera,
        hfov_deg=args.hfov,
        max_frames=args.max_frames,
        on_saved=saved,
        warn=ctx.warn,
    )
    ctx.info(f"{run.root}: {run.total} frames in {INDEX_NAME}")
    return 0
