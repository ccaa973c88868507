"""``viscompass eval``: the seed paper's evaluation (section 4) as one command."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ViscompassError
from .builders import mount_from_args, require_eval_extras
from .common import CliContext
from .options import DEFAULT_MAX_FEATURES, DETECTOR_NAMES, ESTIMATORS, add_camera_options, add_cluster_options, workers_arg

if TYPE_CHECKING:
    from ..evaluation.protocol import EvalOptions


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("eval", help="map from a map set, predict a test set, write metrics, plots and report.html")
    parser.add_argument("--map-set", type=Path, required=True, metavar="DIR", help="dataset folder the map is built from")
    parser.add_argument("--test-set", type=Path, required=True, metavar="DIR", help="dataset folder with true headings (and x,y)")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="REPORT_DIR")
    add_eval_options(parser)
    add_camera_options(parser)
    add_cluster_options(parser, "default: 0")
    parser.set_defaults(func=cmd_eval)


def add_eval_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--detector", nargs="+", choices=DETECTOR_NAMES, default=["orb", "sift"], help="detectors (default orb sift)"
    )
    parser.add_argument("--estimator", nargs="+", choices=ESTIMATORS, default=list(ESTIMATORS), help="estimators (default both)")
    parser.add_argument(
        "--features",
        type=int,
        default=DEFAULT_MAX_FEATURES,
        metavar="N",
        help=f"features per image (default {DEFAULT_MAX_FEATURES})",
    )
    parser.add_argument("--threshold", type=float, default=0.5, help="confidence threshold of TP/FP (default 0.5)")
    parser.add_argument(
        "--window", type=float, default=45.0, metavar="DEG", help="'correct' = within DEG of the truth (default 45)"
    )
    parser.add_argument("--calibrate", action="store_true", help="fit calibrated confidences and store them in the maps")
    parser.add_argument(
        "--negatives",
        type=Path,
        metavar="DIR",
        help="folder of images of other scenes (other fields, corridors): more negatives for --calibrate",
    )
    parser.add_argument(
        "--arrow-heading", type=float, default=0.0, metavar="DEG", help="test heading shown in the arrow field (default 0)"
    )
    parser.add_argument("--field", default="9x6", metavar="LxW", help="field size drawn in the arrow field, metres (default 9x6)")


def parse_field(text: str) -> tuple[float, float]:
    try:
        length, width = (float(v) for v in text.lower().split("x"))
    except ValueError:
        raise ViscompassError(f"field size {text!r} is not LENGTHxWIDTH in metres, e.g. 9x6") from None
    return length, width


def eval_options(args: argparse.Namespace) -> EvalOptions:
    from ..evaluation.protocol import EvalOptions

    if not 0.0 <= args.threshold <= 1.0:
        raise ViscompassError(f"threshold {args.threshold} is outside [0, 1]")
    if not 0.0 < args.window <= 180.0:
        raise ViscompassError(f"window {args.window} is outside (0, 180] degrees")
    return EvalOptions(
        detectors=tuple(dict.fromkeys(args.detector)),
        estimators=tuple(dict.fromkeys(args.estimator)),
        features=args.features,
        threshold=args.threshold,
        window_deg=args.window,
        calibrate=args.calibrate,
        negatives=args.negatives,
        arrow_heading_deg=args.arrow_heading,
        field_size=parse_field(args.field),
    )


def cmd_eval(args: argparse.Namespace, ctx: CliContext) -> int:
    require_eval_extras()
    from ..evaluation.protocol import evaluate_folders, summary_table

    result = evaluate_folders(
        args.map_set,
        args.test_set,
        args.output,
        options=eval_options(args),
        camera=args.camera,
        hfov_deg=args.hfov,
        mount=mount_from_args(args),
        progress=ctx.progress_fn,
        warn=ctx.warn,
        workers=workers_arg(args.workers),
        scheduler=args.scheduler,
    )
    print(summary_table(result.runs))
    ctx.info(f"wrote {args.output / 'report.html'} and {len(result.files) - 1} more files")
    return 2 if result.warnings else 0
