"""``viscompass sweep``: a grid of settings over datasets and UAV sequences, on Dask; resumable."""

from __future__ import annotations

import argparse
from pathlib import Path

from .builders import require_eval_extras
from .common import CliContext, WarningLimiter
from .options import add_cluster_options, workers_arg


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("sweep", help="evaluate a grid of settings over datasets and sequences (Dask, resumable)")
    parser.add_argument("spec", type=Path, metavar="SPEC.yaml", help="the sweep: datasets, sequences, grid (docs/sweeps.md)")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="results folder (reused cells are kept)")
    add_cluster_options(parser, "default: one per core")
    parser.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace, ctx: CliContext) -> int:
    require_eval_extras()
    from ..evaluation.sweep import run_sweep

    warn = WarningLimiter(ctx, limit=20)
    result = run_sweep(
        args.spec, args.output, workers=workers_arg(args.workers), scheduler=args.scheduler, progress=ctx.progress_fn, warn=warn
    )
    ctx.info(
        f"{len(result.rows)} cells: {len(result.computed)} computed, {len(result.reused)} reused, {len(result.failed)} failed; "
        f"wrote {args.output / 'results.csv'} and {args.output / 'report.html'}"
    )
    return 2 if result.failed or warn.count else 0
