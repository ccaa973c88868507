"""``viscompass track`` and ``viscompass eval-track``: the relative compass on a sequence, and its accuracy."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from ..errors import ViscompassError
from .common import CliContext
from .options import RELATIVE_METHODS


def register(sub: argparse._SubParsersAction) -> None:
    track = sub.add_parser("track", help="relative yaw of a downward-looking camera over a video or a folder of frames")
    track.add_argument("input", type=Path, metavar="INPUT", help="video file or folder of frames (sorted by name)")
    track.add_argument("-o", "--output", type=Path, metavar="CSV", help="write frame,t,yaw_deg,confidence here (default: stdout)")
    track.add_argument(
        "--method", choices=RELATIVE_METHODS, default="pl", help="pl: points + lines (the paper's, default); affine; phase"
    )
    track.add_argument("--fps", type=float, metavar="F", help="frame rate (default: the video's, or 30 for a folder)")
    track.add_argument(
        "--initial-heading",
        type=float,
        metavar="DEG",
        help="absolute heading of the first frame (e.g. GPS course): adds heading_deg",
    )
    track.add_argument(
        "--debug-video", type=Path, metavar="OUT", help="write a video (.avi/.mp4) with tracked points, lines and yaw"
    )
    track.set_defaults(func=cmd_track)
    ev = sub.add_parser("eval-track", help="yaw error of a track against ground truth: statistics and a plot")
    ev.add_argument("prediction", type=Path, metavar="PRED.csv", help="output of viscompass track")
    ev.add_argument("--truth", type=Path, required=True, metavar="GT.csv", help="ground truth: frame,t,yaw_deg")
    ev.add_argument("-o", "--output", type=Path, metavar="DIR", help="write metrics.json and yaw_error.png here")
    ev.set_defaults(func=cmd_eval_track)


def cmd_track(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..io.sequences import BadFrame, FrameSequence, to_sequence_gray
    from ..io.yaw_csv import YawRow, format_track, save_track
    from ..relative.debug_video import CODECS, DebugVideo, draw_overlay
    from ..relative.tracker import RelativeTracker, TrackerSettings

    if args.initial_heading is not None and not math.isfinite(args.initial_heading):
        raise ViscompassError("--initial-heading must be a finite number of degrees")
    if args.debug_video is not None and args.debug_video.suffix.lower() not in CODECS:
        raise ViscompassError(f"debug video {args.debug_video} has an unknown extension; use one of {', '.join(CODECS)}")
    initial = None if args.initial_heading is None else math.radians(args.initial_heading)
    tracker = RelativeTracker(TrackerSettings(method=args.method, initial_heading=initial))
    rows: list[YawRow] = []
    bad: list[str] = []
    lost = 0
    video = None
    started = time.perf_counter()
    with FrameSequence(args.input, args.fps) as sequence:
        try:
            for item in ctx.progress(sequence, desc=f"track ({args.method})", total=sequence.count):
                if not isinstance(item, BadFrame):
                    gray = to_sequence_gray(item.image)
                    problem = tracker.size_problem(gray)
                    if problem is not None:
                        item = BadFrame(item.index, item.t, item.name, problem)
                if isinstance(item, BadFrame):
                    bad.append(f"{item.name}: {item.reason}")
                    estimate = tracker.no_frame()
                else:
                    estimate = tracker.update(gray)
                    if args.debug_video is not None:
                        if video is None:
                            video = DebugVideo(args.debug_video, sequence.fps, (gray.shape[1], gray.shape[0]))
                        video.write(draw_overlay(item.image if item.image.ndim == 3 else gray, estimate))
                lost += estimate.status in ("lost", "reanchored")
                heading = None if estimate.heading is None else math.degrees(estimate.heading)
                rows.append(YawRow(item.index, item.t, math.degrees(estimate.yaw), estimate.confidence, heading))
        except BaseException:
            if video is not None:
                video.close(keep=False)
            raise
    if video is not None:
        video.close()
    elapsed = time.perf_counter() - started
    if args.output is None:
        sys.stdout.write(format_track(rows))
    else:
        save_track(args.output, rows)
    ctx.info(
        f"{len(rows)} frames, {tracker.keyframe_count} keyframes, {lost} without an increment, "
        f"{len(rows) / max(elapsed, 1e-9):.0f} frames/s" + (f"; wrote {args.output}" if args.output else "")
    )
    for problem in bad:
        ctx.warn(f"frame {problem}; it was given no increment and confidence 0")
    return 2 if bad else 0


def cmd_eval_track(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..atomic import write_bytes_atomic
    from ..evaluation.track_metrics import compare, metrics_table, track_metrics
    from ..io.yaw_csv import read_yaw_csv

    prediction = read_yaw_csv(args.prediction, "prediction")
    truth = read_yaw_csv(args.truth, "truth")
    comparison = compare(prediction, truth)
    metrics = track_metrics(comparison)
    print(metrics_table(metrics))
    if args.output is not None:
        try:
            import matplotlib  # noqa: F401
        except ImportError:  # pragma: no cover - matplotlib is an extra
            raise ViscompassError("the plot needs matplotlib: pip install 'viscompass[eval]'") from None
        from ..evaluation.plots import plot_track

        args.output.mkdir(parents=True, exist_ok=True)
        payload = {"prediction": str(args.prediction), "truth": str(args.truth), **metrics.as_dict()}
        write_bytes_atomic(args.output / "metrics.json", (json.dumps(payload, indent=2) + "\n").encode())
        plot_track(comparison, args.output / "yaw_error.png", title=args.prediction.stem)
        ctx.info(f"wrote {args.output / 'metrics.json'} and {args.output / 'yaw_error.png'}")
    return 0
