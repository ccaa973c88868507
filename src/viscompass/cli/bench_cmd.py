"""``viscompass bench``: frames per second and accuracy vs the seed's loop, in one run."""

from __future__ import annotations

import argparse
import json
from functools import partial
from pathlib import Path

from ..errors import ViscompassError
from .common import CliContext
from .options import DETECTOR_NAMES, MATCHER_METHODS


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("bench", help="speed (detect/match/estimate) and accuracy vs the seed's loop")
    parser.add_argument(
        "--panorama", type=Path, metavar="IMG", help="equirectangular 360-degree photo (default: shipped CC0 courtyard)"
    )
    parser.add_argument("--detectors", nargs="+", choices=DETECTOR_NAMES, default=list(DETECTOR_NAMES))
    parser.add_argument("--features", type=int, default=1000, metavar="N")
    parser.add_argument("--frames", type=int, default=30, metavar="N", help="query frames per detector (default 30)")
    parser.add_argument("--repeats", type=int, default=3, metavar="N", help="timed repeats per frame (default 3)")
    parser.add_argument("--hfov", type=float, default=70.0, metavar="DEG", help="camera field of view (default 70)")
    parser.add_argument("--matcher", choices=MATCHER_METHODS, default="auto")
    parser.add_argument("--seed", type=int, default=7, help="random seed of the query views")
    parser.add_argument("-o", "--output", type=Path, metavar="JSON", help="also write the results as JSON")
    parser.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace, ctx: CliContext) -> int:
    if args.frames < 1 or args.repeats < 1 or args.features < 1:
        raise ViscompassError("--frames, --repeats and --features must be at least 1")
    from ..atomic import write_bytes_atomic
    from ..camera import CameraModel
    from ..data import DEFAULT_PANORAMA, data_path
    from ..evaluation.benchmark import bench_detector, format_table, render_set, results_dict
    from ..images import read_image

    panorama_path = args.panorama or data_path(DEFAULT_PANORAMA)
    panorama = read_image(panorama_path)
    camera = CameraModel.from_fov(640, 480, args.hfov)
    ctx.info(f"rendering 16 map views and {args.frames} query views from {panorama_path}")
    views, frames = render_set(panorama, camera, args.frames, args.seed)
    results = []
    for name in args.detectors:
        bar = ctx.progress(range(args.frames), desc=f"bench {name}", total=args.frames)
        results.append(
            bench_detector(
                name,
                views,
                frames,
                camera,
                features=args.features,
                matcher=args.matcher,
                repeats=args.repeats,
                on_step=partial(next, bar, None),
            )
        )
    print(format_table(results))
    if args.output:
        setup = {
            "panorama": str(panorama_path),
            "frames": args.frames,
            "features": args.features,
            "hfov_deg": args.hfov,
            "size": [640, 480],
            "map_images": 16,
        }
        write_bytes_atomic(args.output, json.dumps(results_dict(results, setup), indent=2).encode())
    return 0
