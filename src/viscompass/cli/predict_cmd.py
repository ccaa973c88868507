"""``viscompass predict``: headings of images against a map, as the predictions CSV."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .builders import compass_from_args
from .common import CliContext
from .options import add_camera_options, add_cluster_options, add_compass_options, parse_attitude, parse_position, workers_arg

if TYPE_CHECKING:
    from ..io.predictions import PredictionRow


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("predict", help="heading + confidence of images against a map")
    parser.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="image files or dataset folders (index.csv order; their camera.yaml is used unless --camera/--hfov)",
    )
    parser.add_argument("--map", type=Path, required=True, metavar="MAP", help="feature map file")
    parser.add_argument("-o", "--output", type=Path, metavar="CSV", help="write the predictions CSV here (default: stdout)")
    add_compass_options(parser)
    parser.add_argument("--details", action="store_true", help="add heading_std_deg, p_opponent_half, estimator columns")
    parser.add_argument(
        "--position",
        type=parse_position,
        metavar="X,Y[,SIGMA]",
        help="position prior (m, field frame; sigma default 1 m) for maps with landmarks",
    )
    parser.add_argument(
        "--attitude",
        type=parse_attitude,
        metavar="PITCH,ROLL",
        help="the camera's attitude for the image files, degrees (pitch > 0 looks down, roll > 0 right side down; "
        "replaces the mount's; a folder's pitch_deg,roll_deg columns give its rows' own)",
    )
    parser.add_argument("--debug-dir", type=Path, metavar="DIR", help="write images with the matched features drawn")
    add_camera_options(parser)
    add_cluster_options(parser, "default: 0")
    parser.set_defaults(func=cmd_predict)


def cmd_predict(args: argparse.Namespace, ctx: CliContext) -> int:
    import math

    from ..evaluation.predict_run import PredictInterrupted, collect_inputs, predict_inputs

    attitude = None if args.attitude is None else (math.radians(args.attitude[0]), math.radians(args.attitude[1]))
    inputs = collect_inputs(args.inputs, attitude)
    compass = compass_from_args(args)
    try:
        run = predict_inputs(
            compass,
            inputs,
            position=args.position,
            folder_cameras=args.camera is None and args.hfov is None,
            debug_dir=args.debug_dir,
            progress=ctx.progress_fn,
            warn=ctx.warn,
            workers=workers_arg(args.workers),
            scheduler=args.scheduler,
        )
    except PredictInterrupted as stop:  # keep the finished rows; main() still says "interrupted", exit 130
        _write(args, stop.run.rows)
        where = args.output or "stdout"
        ctx.warn(
            f"interrupted: wrote the {len(stop.run.rows)} finished rows of {len(inputs)} inputs to {where}; "
            "to continue, predict the inputs without a row there"
        )
        raise
    rows = run.rows
    _write(args, rows)
    if args.output:
        ctx.info(f"wrote {args.output}: {len(rows)} rows, {sum(r.heading_deg is not None for r in rows)} with a heading")
    if run.failed:
        ctx.warn(f"{run.failed} of {len(inputs)} inputs could not be used (empty rows)")
    if run.debug_failed:
        ctx.warn(f"{run.debug_failed} debug images could not be written to {args.debug_dir}")
    return 2 if run.failed or run.debug_failed else 0


def _write(args: argparse.Namespace, rows: list[PredictionRow]) -> None:
    """The predictions CSV to ``-o`` (atomically) or stdout."""
    from ..io.predictions import format_rows, save_rows

    if args.output:
        save_rows(args.output, rows, args.details)
    else:
        sys.stdout.write(format_rows(rows, args.details))
