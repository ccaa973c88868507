"""``viscompass fuse``: one heading over time from compass fixes, relative yaw and a gyro."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .common import CliContext


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("fuse", help="fuse compass fixes, relative yaw and gyro into one heading over time")
    parser.add_argument(
        "--absolute", type=Path, required=True, metavar="CSV", help="fixes: t,heading_deg,confidence[,heading_std_deg]"
    )
    parser.add_argument(
        "--relative", type=Path, metavar="CSV", help="relative yaw: t,yaw_deg[,confidence] (viscompass track, odometry)"
    )
    parser.add_argument("--gyro", type=Path, metavar="CSV", help="gyro z rate: t,wz_deg_s or t,wz_rad_s")
    parser.add_argument(
        "--falls", type=_times, default=[], metavar="T[,T...]", help="times (s) of falls/kidnaps: heading unknown after"
    )
    parser.add_argument("--rate", type=float, metavar="HZ", help="output at this rate (default: at every fix)")
    parser.add_argument("-o", "--output", type=Path, metavar="CSV", help="write the fused CSV here (default: stdout)")
    noise = parser.add_argument_group("noise models (defaults suit a MEMS gyro and the map compass)")
    noise.add_argument(
        "--gyro-noise", type=float, default=0.02, metavar="DEG_S_RTHZ", help="gyro angle random walk (default 0.02)"
    )
    noise.add_argument(
        "--gyro-bias-walk", type=float, default=0.002, metavar="DEG_S_RTS", help="gyro bias random walk (default 0.002)"
    )
    noise.add_argument("--relative-drift", type=float, default=0.05, metavar="DEG_RTS", help="relative yaw drift (default 0.05)")
    noise.add_argument(
        "--relative-scale", type=float, default=0.005, metavar="FRACTION", help="relative scale error (default 0.005)"
    )
    noise.add_argument(
        "--kidnap-rate", type=float, default=0.1, metavar="PER_MIN", help="unsignalled heading jumps per minute (default 0.1)"
    )
    parser.set_defaults(func=cmd_fuse)


def _times(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of times in seconds") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} holds a non-finite time")
    return values


def cmd_fuse(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..io.fusion_csv import format_fused, save_fused
    from ..io.fusion_run import fuse_files

    run = fuse_files(
        args.absolute,
        relative=args.relative,
        gyro=args.gyro,
        falls=args.falls,
        rate=args.rate,
        gyro_noise=args.gyro_noise,
        gyro_bias_walk=args.gyro_bias_walk,
        relative_drift=args.relative_drift,
        relative_scale=args.relative_scale,
        kidnap_rate=args.kidnap_rate,
    )
    if args.output is None:
        sys.stdout.write(format_fused(run.beliefs))
    else:
        save_fused(args.output, run.beliefs)
        ctx.info(
            f"fused {run.fixes} fixes, {run.relative} relative and {run.gyro} gyro samples; "
            f"wrote {len(run.beliefs)} rows to {args.output}"
        )
    return 0
