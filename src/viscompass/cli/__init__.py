"""The ``viscompass`` command: parser, error handling, subcommand dispatch."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import ViscompassError
from . import (
    bag_cmd,
    bench_cmd,
    dataset_cmd,
    demo_cmd,
    eval_cmd,
    fuse_cmd,
    live_cmd,
    map_cmd,
    predict_cmd,
    ros_cmd,
    sweep_cmd,
    track_cmd,
)
from .common import CliContext
from .options import attach_negative_values

EXIT_USER_ERROR = 2


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2 and a one-line message (its default, made explicit)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="viscompass", description="Which way the robot faces, from camera images alone.")
    parser.add_argument("--version", action="version", version=f"viscompass {__version__}")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars or info messages")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    map_cmd.register(sub)
    predict_cmd.register(sub)
    live_cmd.register(sub)
    eval_cmd.register(sub)
    demo_cmd.register(sub)
    dataset_cmd.register(sub)
    bench_cmd.register(sub)
    track_cmd.register(sub)
    fuse_cmd.register(sub)
    bag_cmd.register(sub)
    ros_cmd.register(sub)
    sweep_cmd.register(sub)
    return parser


#: OpenCV's and FFmpeg's own log lines (``cap_v4l.cpp: can't open camera``, ``moov atom not found``) would
#: come before the command's one clear error line; the environment can still turn them back on.
QUIET_OPENCV = {"OPENCV_LOG_LEVEL": "ERROR", "OPENCV_FFMPEG_LOGLEVEL": "-8"}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    for name, value in QUIET_OPENCV.items():  # before cv2 is imported (the commands import it)
        os.environ.setdefault(name, value)
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    # -q/--quiet is accepted anywhere, not only before the subcommand
    cut = argv.index("--") if "--" in argv else len(argv)
    quiet = any(a in ("-q", "--quiet") for a in argv[:cut])
    argv = attach_negative_values([a for i, a in enumerate(argv) if i >= cut or a not in ("-q", "--quiet")])
    args = parser.parse_args(argv)
    ctx = CliContext(quiet=quiet)
    try:
        return int(args.func(args, ctx) or 0)
    except ViscompassError as exc:
        print(f"viscompass: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:  # e.g. `viscompass predict ... | head`
        return 0
    except OSError as exc:  # a file system problem: unwritable output, full disk, a folder as file
        where = f" {exc.filename}" if exc.filename else ""
        print(f"viscompass: error: cannot access{where}: {exc.strerror or exc}; check the path and permissions", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("viscompass: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
