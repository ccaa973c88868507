"""``viscompass demo``: the seed paper's evaluation on the built-in RoboCup hall, end to end.

Renders the hall (map from the centre of the field, test views over the field grid with game
conditions), builds an ORB map (SIFT too with ``--detector orb sift``), evaluates both estimators
with calibrated confidence, writes the report and prints the table. Needs no data of the user's.
The rendered images are removed afterwards unless ``--keep-images`` is given.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import ViscompassError
from .builders import require_eval_extras
from .common import CliContext
from .options import parse_grid, parse_size


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("demo", help="render the built-in RoboCup hall, evaluate the compass on it, write a report")
    parser.add_argument(
        "-o", "--output", type=Path, default=Path("viscompass-demo"), metavar="DIR", help="(default ./viscompass-demo)"
    )
    parser.add_argument(
        "--grid", default="5x4", metavar="NXxNY", help="test positions over the field (default 5x4; the paper's scale: 10x7)"
    )
    parser.add_argument("--headings", type=int, default=8, metavar="N", help="map headings, test views per position (default 8)")
    parser.add_argument("--size", default="640x480", metavar="WxH", help="image size (default 640x480)")
    parser.add_argument("--hfov", type=float, default=70.0, metavar="DEG", help="horizontal field of view (default 70)")
    parser.add_argument("--pitch", type=float, default=0.0, metavar="DEG", help="camera pitch, > 0 looks down (default 0)")
    parser.add_argument(
        "--detector",
        nargs="+",
        default=["orb"],
        choices=("orb", "akaze", "sift"),
        help="feature detectors to evaluate (default orb; orb sift as in the paper, about 3x longer)",
    )
    parser.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the rendered scene and conditions (default 0)")
    parser.add_argument("--keep-images", action="store_true", help="keep the rendered images in DIR/data (a rerun reuses them)")
    parser.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace, ctx: CliContext) -> int:
    grid = parse_grid(args.grid)  # the options first: a typo is reported at once
    if args.headings < 2:
        raise ViscompassError("give at least 2 headings")
    width, height = parse_size(args.size)
    require_eval_extras()
    from ..evaluation.demo import run_demo
    from ..evaluation.report import summary_table

    demo = run_demo(
        args.output,
        grid=grid,
        headings=args.headings,
        size=(width, height),
        hfov_deg=args.hfov,
        pitch_deg=args.pitch,
        detectors=args.detector,
        seed=args.seed,
        keep_images=args.keep_images,
        progress=ctx.progress_fn,
        warn=ctx.warn,
        info=ctx.info,
    )
    print(summary_table(demo.runs))
    ctx.info(f"report: {demo.report / 'report.html'}")
    return 0
