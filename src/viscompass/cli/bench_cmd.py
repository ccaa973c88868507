"""``viscompass bench``: frames per second and accuracy vs the seed's loop, in one run."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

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
    from ..atomic import write_bytes_atomic
    from ..evaluation.benchmark import format_table, results_dict, run_bench

    results, setup = run_bench(
        args.panorama,
        detectors=args.detectors,
        features=args.features,
        frames=args.frames,
        repeats=args.repeats,
        hfov_deg=args.hfov,
        matcher=args.matcher,
        seed=args.seed,
        progress=ctx.progress_fn,
        info=ctx.info,
    )
    print(format_table(results))
    if args.output:
        write_bytes_atomic(args.output, json.dumps(results_dict(results, setup), indent=2).encode())
    return 0
