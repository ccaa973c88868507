"""``viscompass dataset``: make dataset folders from real photographs."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import ViscompassError
from .common import CliContext
from .options import TEST_HEADINGS, UAV_LIGHTS, UAV_MOTIONS, UAV_SCENARIOS, UAV_SENSORS, parse_grid, parse_size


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
    _register_uav(dsub)


def _register_uav(dsub: argparse._SubParsersAction) -> None:
    uav = dsub.add_parser(
        "render-uav",
        help="downward-looking UAV sequences (hover/turn, static/dynamic scene, three light levels) from an aerial photo",
    )
    uav.add_argument("output", type=Path, metavar="DIR", help="writes DIR/<scenario>-<light>/ (frames or video, truth.csv)")
    uav.add_argument("--scenario", choices=(*UAV_SCENARIOS, "all"), default="all", help="the paper's scenario (default all)")
    uav.add_argument("--light", choices=(*UAV_LIGHTS, "all"), default="all", help="light level (default all)")
    uav.add_argument("--seconds", type=float, default=20.0, metavar="S", help="duration (default 20)")
    uav.add_argument("--fps", type=float, default=30.0, metavar="F", help="frame rate (default 30)")
    uav.add_argument("--size", default="640x480", metavar="WxH", help="image size (default 640x480)")
    uav.add_argument("--hfov", type=float, default=50.0, metavar="DEG", help="horizontal field of view (default 50)")
    uav.add_argument(
        "--altitude", type=float, metavar="M", help="flight altitude (default: image pixel ~ photo pixel, within the photo)"
    )
    uav.add_argument("--photo", type=Path, metavar="IMG", help="nadir aerial photo (default: the shipped CC0 one); needs --gsd")
    uav.add_argument("--gsd", type=float, metavar="M_PER_PX", help="ground sample distance of --photo, metres per pixel")
    out = uav.add_mutually_exclusive_group()
    out.add_argument("--video", action="store_true", help="one lossless FFV1 sequence.mkv per sequence instead of PNG frames")
    out.add_argument("--jpg", action="store_true", help="JPEG frames (quality 95) instead of PNG: about 7x smaller")
    uav.add_argument("--no-blur", action="store_true", help="no motion blur while turning")
    uav.add_argument(
        "--motion",
        choices=UAV_MOTIONS,
        default="calm",
        help="calm air (default) or agile: faster turns, 1.5-3 deg shake, more drift",
    )
    uav.add_argument(
        "--sensor",
        choices=UAV_SENSORS,
        default="clean",
        help="clean (default) or consumer: vignetting, soft lens, exposure wander, JPEG",
    )
    uav.add_argument("--seed", type=int, default=0)
    uav.set_defaults(func=cmd_render_uav)


def cmd_render_panorama(args: argparse.Namespace, ctx: CliContext) -> int:
    if args.headings < 2 or args.test < 0:
        raise ViscompassError("give at least 2 map headings and a non-negative number of test views")
    from ..synthetic.panorama.dataset import render_panorama_sets

    sets = render_panorama_sets(
        args.output,
        panorama=args.panorama,
        map_headings=args.headings,
        test_views=args.test,
        size=parse_size(args.size),
        hfov_deg=args.hfov,
        seed=args.seed,
        progress=ctx.progress_fn,
    )
    ctx.info(f"wrote {sets.map_dir} ({sets.map_views} views) and {sets.test_dir} ({sets.test_views} views)")
    return 0


def cmd_render_hall(args: argparse.Namespace, ctx: CliContext) -> int:
    if args.headings < 2:
        raise ViscompassError("give at least 2 headings")
    if not -89.0 <= args.pitch <= 89.0:
        raise ViscompassError(f"pitch {args.pitch} deg is out of range; give -89 to 89 degrees")
    grid = parse_grid(args.grid)
    size = parse_size(args.size)
    from ..synthetic.hall.scene import render_hall_sets

    sets = render_hall_sets(
        args.output,
        grid=grid,
        headings=args.headings,
        size=size,
        hfov_deg=args.hfov,
        pitch_deg=args.pitch,
        seed=args.seed,
        map_positions=args.map_positions,
        test_headings=args.test_headings,
        progress=ctx.progress_fn,
    )
    ctx.info(
        f"wrote {sets.map_dir} ({sets.headings} views at {sets.map_positions} position(s)) and {sets.test_dir} "
        f"({sets.test_views} views at {sets.test_positions} positions, {args.test_headings} headings)"
    )
    return 0


def cmd_render_uav(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..synthetic.uav.dataset import render_uav_sequences

    size = parse_size(args.size)
    specs = render_uav_sequences(
        args.output,
        scenarios=None if args.scenario == "all" else [args.scenario],
        lights=None if args.light == "all" else [args.light],
        seconds=args.seconds,
        fps=args.fps,
        size=size,
        hfov_deg=args.hfov,
        altitude=args.altitude,
        seed=args.seed,
        motion_blur=not args.no_blur,
        motion=args.motion,
        sensor=args.sensor,
        photo=args.photo,
        gsd=args.gsd,
        video=args.video,
        image_format="jpg" if args.jpg else "png",
        progress=ctx.progress_fn,
    )
    ctx.info(f"wrote {len(specs)} sequence(s) of {specs[0].frame_count} frames to {args.output}")
    return 0
