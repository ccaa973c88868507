"""``viscompass track`` and ``viscompass eval-track``: the relative compass on a sequence, and its accuracy."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from .common import CliContext
from .options import RELATIVE_METHODS, SPARSE_MODES, add_cluster_options, workers_arg


def register(sub: argparse._SubParsersAction) -> None:
    track = sub.add_parser("track", help="relative yaw of a downward-looking camera over a video or a folder of frames")
    track.add_argument(
        "inputs",
        type=Path,
        nargs="+",
        metavar="INPUT",
        help="video files or folders of frames (sorted by name); several are one task each",
    )
    track.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="CSV",
        help="write frame,t,yaw_deg,confidence here (default: stdout); {name} in it is each INPUT's name (out/{name}.csv)",
    )
    track.add_argument(
        "--method", choices=RELATIVE_METHODS, default="pl", help="pl: points + lines (the paper's, default); affine; phase"
    )
    track.add_argument(
        "--sparse",
        choices=SPARSE_MODES,
        default="auto",
        help="descriptor matching for frames far apart (survey photos): auto (where the flow fails, default), on (only), off",
    )
    track.add_argument("--fps", type=float, metavar="F", help="frame rate (default: the video's, or 30 for a folder)")
    heading = track.add_mutually_exclusive_group()
    heading.add_argument(
        "--initial-heading",
        type=float,
        metavar="DEG",
        help="absolute heading of the first frame, counter-clockwise from east: adds heading_deg",
    )
    heading.add_argument(
        "--initial-heading-from-metadata",
        action="store_true",
        help="take the first photo's heading from its XMP/EXIF (DJI, Parrot, senseFly): adds heading_deg",
    )
    track.add_argument(
        "--debug-video", type=Path, metavar="OUT", help="write a video (.avi/.mp4) with tracked points, lines and yaw"
    )
    add_cluster_options(track, "default: 0")
    track.set_defaults(func=cmd_track)
    ev = sub.add_parser("eval-track", help="yaw error of a track against ground truth: statistics and a plot")
    ev.add_argument("prediction", type=Path, metavar="PRED.csv", help="output of viscompass track")
    truth = ev.add_mutually_exclusive_group(required=True)
    truth.add_argument("--truth", type=Path, metavar="GT.csv", help="ground truth: frame,t,yaw_deg")
    truth.add_argument(
        "--truth-from-metadata",
        type=Path,
        metavar="FOLDER",
        help="ground truth from the attitude in the photos' XMP/EXIF (the folder that was tracked)",
    )
    ev.add_argument("-o", "--output", type=Path, metavar="DIR", help="write metrics.json and yaw_error.png here")
    ev.set_defaults(func=cmd_eval_track)


def cmd_track(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..io.track_run import track_sequence
    from ..io.yaw_csv import format_track, save_track

    options = dict(
        method=args.method,
        sparse=args.sparse,
        fps=args.fps,
        initial_heading=None if args.initial_heading is None else math.radians(args.initial_heading),
        initial_heading_from_metadata=args.initial_heading_from_metadata,
        debug_video=args.debug_video,
    )
    if len(args.inputs) > 1 or args.workers or args.scheduler is not None:
        return _track_batch(args, ctx, options)
    run = track_sequence(args.inputs[0], progress=ctx.progress_fn, **options)
    if args.output is None:
        sys.stdout.write(format_track(run.rows))
    else:
        save_track(args.output, run.rows)
    return _report_track(ctx, run, args.output, "")


def _track_batch(args: argparse.Namespace, ctx: CliContext, options: dict[str, Any]) -> int:
    """Several sequences (or ``--workers``/``--scheduler``): one task each; a bad one fails alone."""
    from ..evaluation.batch_runs import track_sequences

    batch = track_sequences(
        args.inputs,
        args.output,
        workers=workers_arg(args.workers),
        scheduler=args.scheduler,
        progress=ctx.progress_fn,
        **options,
    )
    problems = [_report_track(ctx, run, batch.outputs[source], f"{source}: ") for source, run in batch.results.items()]
    for source, reason in batch.failed.items():
        ctx.warn(f"{source} failed: {reason}")
    if batch.failed:
        ctx.warn(f"{len(batch.failed)} of {len(args.inputs)} sequences failed; the others were written")
    return 2 if batch.failed or any(problems) else 0


def _report_track(ctx: CliContext, run: Any, output: Path | None, prefix: str) -> int:
    """The summary line and bad frames of one track; 2 when a frame could not be used."""
    ctx.info(
        f"{prefix}{len(run.rows)} frames, {run.keyframes} keyframes, {run.lost} without an increment"
        + (f" ({run.no_overlap} sharing nothing with the frames before: re-anchored)" if run.no_overlap else "")
        + ", "
        f"{len(run.rows) / max(run.elapsed_s, 1e-9):.0f} frames/s" + (f"; wrote {output}" if output else "")
    )
    for problem in run.bad:
        ctx.warn(f"{prefix}frame {problem}; it was given no increment and confidence 0")
    return 2 if run.bad else 0


def cmd_eval_track(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..atomic import write_bytes_atomic
    from ..evaluation.track_metrics import compare, metrics_table, track_metrics
    from ..io.photo_metadata import metadata_yaw_series
    from ..io.yaw_csv import read_yaw_csv

    prediction = read_yaw_csv(args.prediction, "prediction")
    truth = read_yaw_csv(args.truth, "truth") if args.truth is not None else metadata_yaw_series(args.truth_from_metadata)
    comparison = compare(prediction, truth)
    metrics = track_metrics(comparison)
    print(metrics_table(metrics))
    if args.output is not None:
        args.output.mkdir(parents=True, exist_ok=True)
        payload = {"prediction": str(args.prediction), "truth": str(args.truth or args.truth_from_metadata), **metrics.as_dict()}
        write_bytes_atomic(args.output / "metrics.json", (json.dumps(payload, indent=2) + "\n").encode())
        try:
            import matplotlib  # noqa: F401
        except ImportError:  # matplotlib is an extra: the metrics need no plot
            ctx.warn("no yaw_error.png: the plot needs matplotlib: pip install 'viscompass[eval]'")
            ctx.info(f"wrote {args.output / 'metrics.json'}")
            return 0
        from ..evaluation.plots import plot_track

        plot_track(comparison, args.output / "yaw_error.png", title=f"yaw of {args.prediction.name} against {args.truth.name}")
        ctx.info(f"wrote {args.output / 'metrics.json'} and {args.output / 'yaw_error.png'}")
    return 0
