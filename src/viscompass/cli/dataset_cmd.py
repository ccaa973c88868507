"""``viscompass dataset``: make dataset folders from real photographs."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..camera import CameraModel, CameraMount
from ..data import DEFAULT_PANORAMA, data_path
from ..errors import ViscompassError
from ..io.images import read_image
from ..synthetic.hall import FIVE_MAP_POSITIONS, TEST_HEADINGS, field_grid, render_hall_dataset
from ..synthetic.panorama_dataset import render_panorama_dataset
from .common import CliContext


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("dataset", help="render dataset folders from real photographs")
    dsub = parser.add_subparsers(dest="dataset_command", metavar="ACTION", parser_class=type(parser))
    dsub.required = True
    pano = dsub.add_parser("render-panorama", help="map and test sets rendered from a 360-degree photograph")
    pano.add_argument("output", type=Path, metavar="DIR", help="writes DIR/map and DIR/test")
    pano.add_argument("--panorama", type=Path, metavar="IMG", help="equirectangular photo (default: shipped CC0 courtyard)")
    pano.add_argument("--headings", type=int, default=16, metavar="N", help="map views, evenly spaced (default 16)")
    pano.add_argument("--test", type=int, default=24, metavar="N", help="test views at random headings (default 24)")
    pano.add_argument("--size", default="640x480", metavar="WxH", help="image size (default 640x480)")
    pano.add_argument("--hfov", type=float, default=70.0, metavar="DEG", help="horizontal field of view (default 70)")
    pano.add_argument("--seed", type=int, default=0)
    pano.set_defaults(func=cmd_render_panorama)
    hall = dsub.add_parser("render-hall", help="map and test sets rendered in a synthetic RoboCup hall (ray casting)")
    hall.add_argument("output", type=Path, metavar="DIR", help="writes DIR/map and DIR/test")
    hall.add_argument("--grid", default="10x7", metavar="NXxNY", help="test positions over the field (default 10x7: 1 m apart)")
    hall.add_argument(
        "--headings", type=int, default=16, metavar="N", help="map headings (evenly spaced), test views per position (default 16)"
    )
    hall.add_argument("--size", default="640x480", metavar="WxH", help="image size (default 640x480)")
    hall.add_argument("--hfov", type=float, default=70.0, metavar="DEG", help="horizontal field of view (default 70)")
    hall.add_argument("--pitch", type=float, default=0.0, metavar="DEG", help="camera mount pitch, > 0 looks down (default 0)")
    hall.add_argument("--seed", type=int, default=0)
    hall.add_argument(
        "--map-positions",
        choices=("centre", "five"),
        default="centre",
        help="map recorded at the centre (the seed paper's protocol) or at five positions (centre + halfway to the corners)",
    )
    hall.add_argument(
        "--test-headings",
        choices=TEST_HEADINGS,
        default="random",
        help="test views at uniformly random headings (default), or at the map's headings +-5 degrees "
        "(fixed: the seed paper's protocol, as in the demo)",
    )
    hall.set_defaults(func=cmd_render_hall)


def parse_grid(text: str) -> tuple[int, int]:
    try:
        nx, ny = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ViscompassError(f"grid {text!r} is not NXxNY, e.g. 10x7") from None
    if nx < 1 or ny < 1 or nx * ny > 10_000:
        raise ViscompassError(f"grid {text} is out of range; give 1x1 to 100x100")
    return nx, ny


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ViscompassError(f"size {text!r} is not WIDTHxHEIGHT, e.g. 640x480") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ViscompassError(f"size {text} is out of range; give 16x16 to 8192x8192")
    return w, h


def cmd_render_panorama(args: argparse.Namespace, ctx: CliContext) -> int:
    if args.headings < 2 or args.test < 0:
        raise ViscompassError("give at least 2 map headings and a non-negative number of test views")
    panorama = read_image(args.panorama or data_path(DEFAULT_PANORAMA))
    width, height = parse_size(args.size)
    camera = CameraModel.from_fov(width, height, args.hfov)
    total = args.headings + args.test
    bar = ctx.progress(range(total), desc="render", total=total)
    map_dir, test_dir = render_panorama_dataset(
        panorama, args.output, camera, args.headings, args.test, args.seed, on_image=lambda: next(bar, None)
    )
    ctx.info(f"wrote {map_dir} ({args.headings} views) and {test_dir} ({args.test} views)")
    return 0


def cmd_render_hall(args: argparse.Namespace, ctx: CliContext) -> int:
    if args.headings < 2:
        raise ViscompassError("give at least 2 headings")
    if not -89.0 <= args.pitch <= 89.0:
        raise ViscompassError(f"pitch {args.pitch} deg is out of range; give -89 to 89 degrees")
    grid = parse_grid(args.grid)
    width, height = parse_size(args.size)
    camera = CameraModel.from_fov(width, height, args.hfov, CameraMount(pitch=math.radians(args.pitch)))
    positions = len(field_grid(grid))
    map_positions = FIVE_MAP_POSITIONS if args.map_positions == "five" else [(0.0, 0.0)]
    total = args.headings * (len(map_positions) + positions)
    bar = ctx.progress(range(total), desc="render", total=total)
    map_dir, test_dir = render_hall_dataset(
        args.output,
        camera,
        grid,
        args.headings,
        args.seed,
        map_position=map_positions,
        on_image=lambda: next(bar, None),
        test_headings=args.test_headings,
    )
    ctx.info(
        f"wrote {map_dir} ({args.headings} views at {len(map_positions)} position(s)) and {test_dir} "
        f"({positions * args.headings} views at {positions} positions, {args.test_headings} headings)"
    )
    return 0
