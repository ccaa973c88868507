"""``viscompass fuse``: one heading over time from compass fixes, relative yaw and a gyro."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..errors import ViscompassError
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
    for name in ("gyro_noise", "gyro_bias_walk", "relative_drift", "relative_scale", "kidnap_rate"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0):
            raise ViscompassError(f"--{name.replace('_', '-')} {value} must be a non-negative number")
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        raise ViscompassError(f"--rate {args.rate} must be a positive frequency in Hz")
    from ..fusion.heading_filter import FilterSettings
    from ..fusion.streams import output_grid, run_fusion
    from ..io.fusion_csv import format_fused, read_fixes, read_gyro, read_relative, save_fused

    fixes = read_fixes(args.absolute)
    if not fixes:
        raise ViscompassError(f"{args.absolute} has no fix with a heading; nothing to fuse")
    relative = read_relative(args.relative) if args.relative else []
    gyro = read_gyro(args.gyro) if args.gyro else []
    first, last = fixes[0].t, fixes[-1].t
    for name, stream in (("relative", relative), ("gyro", gyro)):
        if stream and (stream[-1].t < first or stream[0].t > last):
            raise ViscompassError(
                f"the {name} times ({stream[0].t:g}..{stream[-1].t:g} s) do not overlap the fixes' ({first:g}..{last:g} s); "
                "give all files on one clock"
            )
    settings = FilterSettings(
        gyro_noise_density=math.radians(args.gyro_noise),
        bias_walk=math.radians(args.gyro_bias_walk),
        relative_drift=math.radians(args.relative_drift),
        relative_scale_error=args.relative_scale,
        kidnap_rate=args.kidnap_rate / 60.0,
    )
    times = None
    if args.rate is not None:
        stamps = [f.t for f in fixes] + [r.t for r in relative] + [g.t for g in gyro]
        if (max(stamps) - min(stamps)) * args.rate > 10_000_000:
            raise ViscompassError(
                f"--rate {args.rate} over {max(stamps) - min(stamps):g} s is more than 10 million rows; lower it"
            )
        times = output_grid(min(stamps), max(stamps), args.rate)
    beliefs = run_fusion(fixes, relative, gyro, args.falls, output_times=times, settings=settings)
    if args.output is None:
        sys.stdout.write(format_fused(beliefs))
    else:
        save_fused(args.output, beliefs)
        ctx.info(
            f"fused {len(fixes)} fixes, {len(relative)} relative and {len(gyro)} gyro samples; "
            f"wrote {len(beliefs)} rows to {args.output}"
        )
    return 0
