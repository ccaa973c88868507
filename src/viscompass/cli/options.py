"""Options shared by the subcommands and argparse types; light to import (no numpy, no cv2).

The ``choices`` that mirror library constants are literals here (so that building the parser
imports nothing heavy); ``tests/cli/test_options.py`` checks that they equal the library's.
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

from ..errors import ViscompassError

#: :data:`viscompass.features.DETECTOR_NAMES`
DETECTOR_NAMES = ("orb", "akaze", "sift")
#: :data:`viscompass.features.DEFAULT_MAX_FEATURES`
DEFAULT_MAX_FEATURES = 1000
#: :data:`viscompass.absolute.compass.ESTIMATORS`
ESTIMATORS = ("default", "seed")
#: :data:`viscompass.matching.MATCHER_METHODS`
MATCHER_METHODS = ("auto", "approx", "exact", "opencv")
#: :data:`viscompass.matching.DEFAULT_RATIO`
DEFAULT_RATIO = 0.8
#: :data:`viscompass.relative.tracker.METHODS`
RELATIVE_METHODS = ("pl", "affine", "phase")
#: :data:`viscompass.relative.tracker.SPARSE_MODES`
SPARSE_MODES = ("auto", "on", "off")
#: :data:`viscompass.synthetic.hall.scene.TEST_HEADINGS`
TEST_HEADINGS = ("fixed", "random")
#: the keys of :data:`viscompass.synthetic.uav.flight.SCENARIOS`
UAV_SCENARIOS = ("ScSe", "ScDe", "RcSe", "RcDe")
#: :data:`viscompass.synthetic.uav.flight.LIGHT_NAMES`
UAV_LIGHTS = ("bright", "medium", "dark")
#: the keys of :data:`viscompass.synthetic.uav.motion.MOTIONS`
UAV_MOTIONS = ("calm", "agile")
#: the keys of :data:`viscompass.synthetic.uav.sensor.SENSORS`
UAV_SENSORS = ("clean", "consumer")
#: :data:`viscompass.ros.params.NODE_NAME`
NODE_NAME = "visual_compass"
#: ``live --web`` without a port (viscompass.io.live_web.DEFAULT_WEB_PORT).
DEFAULT_WEB_PORT = 8765


# ------------------------------------------------------------------ argparse types
#: Options whose value is a comma list that may start with a minus (``--position -1,2``): argparse would
#: take ``-1,2`` for an option, so :func:`attach_negative_values` writes them as ``--position=-1,2``.
COMMA_VALUE_OPTIONS = ("--position", "--mount", "--falls")
_NEGATIVE = re.compile(r"^-\.?\d")


def attach_negative_values(argv: list[str]) -> list[str]:
    """``argv`` with ``OPTION -1,2`` joined into ``OPTION=-1,2`` for the options of :data:`COMMA_VALUE_OPTIONS`."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] == "--":
            return out + argv[i:]
        if argv[i] in COMMA_VALUE_OPTIONS and i + 1 < len(argv) and _NEGATIVE.match(argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def parse_triple(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not three numbers YAW,PITCH,ROLL") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not three numbers YAW,PITCH,ROLL")
    return values[0], values[1], values[2]


def parse_attitude(text: str) -> tuple[float, float]:
    """An argparse type: ``PITCH,ROLL`` in degrees (pitch > 0 looks down, in [-90, 90]; roll > 0
    puts the right side down, in [-180, 180]), returned as degrees."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not two numbers PITCH,ROLL (degrees)") from None
    if len(values) != 2 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not two numbers PITCH,ROLL (degrees)")
    if not (-90.0 <= values[0] <= 90.0 and -180.0 <= values[1] <= 180.0):
        raise argparse.ArgumentTypeError(f"attitude {text!r} is out of range; give pitch in [-90, 90] and roll in [-180, 180]")
    return values[0], values[1]


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def positive_int(text: str) -> int:
    """An argparse type: an integer > 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be an integer > 0")
    return value


def parse_position(text: str) -> tuple[float, float, float]:
    """An argparse type: ``X,Y[,SIGMA]`` in metres (sigma default 1 m)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not X,Y[,SIGMA] in metres") from None
    if len(values) == 2:
        values.append(1.0)
    if len(values) != 3 or not all(math.isfinite(v) for v in values) or values[2] <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not X,Y[,SIGMA] with SIGMA > 0")
    return values[0], values[1], values[2]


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


# ------------------------------------------------------------------ option groups
def add_camera_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("camera (a ROS camera_info YAML, or a field of view as fallback)")
    group.add_argument("--camera", metavar="YAML", type=Path, help="ROS camera_info YAML (intrinsics + distortion)")
    group.add_argument("--hfov", metavar="DEG", type=float, help="horizontal field of view when there is no calibration")
    group.add_argument(
        "--mount",
        metavar="YAW,PITCH,ROLL",
        type=parse_triple,
        help="camera mount in the robot base frame, degrees (pitch > 0 looks down); default 0,0,0",
    )


def add_detector_options(parser: argparse.ArgumentParser) -> None:
    """``--detector``, ``--features``, ``--param`` and ``--mask`` of map building."""
    parser.add_argument("--detector", choices=DETECTOR_NAMES, default="orb", help="feature detector (default orb)")
    parser.add_argument(
        "--features", type=int, default=DEFAULT_MAX_FEATURES, metavar="N", help="features per image (default 1000)"
    )
    parser.add_argument("--param", action="append", metavar="KEY=VALUE", help="detector parameter, e.g. fast_threshold=10")
    parser.add_argument("--mask", type=Path, metavar="IMG", help="mask image: features only where it is non-zero")


def add_keep_duplicates(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--keep-duplicates",
        action="store_true",
        help="keep every copy of a landmark seen in overlapping views (default: one copy, faster matching)",
    )


def add_compass_options(parser: argparse.ArgumentParser) -> None:
    """Options of the compass shared by ``predict``, ``live``, ``bag run`` and ``ros-node``."""
    parser.add_argument("--estimator", choices=ESTIMATORS, default="default", help="default (vote) or seed (the paper's)")
    parser.add_argument("--detector", choices=DETECTOR_NAMES, help="require a map built with this detector")
    parser.add_argument("--ratio", type=float, default=DEFAULT_RATIO, help=f"Lowe ratio threshold (default {DEFAULT_RATIO})")
    parser.add_argument("--features", type=int, metavar="N", help="features per image (default: the map's)")
    parser.add_argument(
        "--horizon",
        type=float,
        nargs="?",
        const=0.0,
        metavar="DEG",
        help="keep only features at least DEG above the horizon (default when given: 0)",
    )
    parser.add_argument("--mask", type=Path, metavar="IMG", help="mask image: features only where it is non-zero")
    parser.add_argument("--matcher", choices=MATCHER_METHODS, default="auto", help="nearest-neighbour search")


def add_source_options(parser: argparse.ArgumentParser) -> None:
    """``--map MAP`` (absolute compass) or ``--relative`` (relative tracker)."""
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--map", type=Path, metavar="MAP", help="feature map: the absolute compass")
    mode.add_argument("--relative", action="store_true", help="the relative compass (yaw since the first frame)")
    parser.add_argument(
        "--relative-method",
        choices=RELATIVE_METHODS,
        default="pl",
        help="method of the relative compass (default pl, the paper's)",
    )


def add_camera_info_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--camera-info-topic", metavar="T", help="CameraInfo topic (default: beside the image topic, else the only one)"
    )


def add_head_tf_options(parser: argparse.ArgumentParser) -> None:
    """A camera on a moving head: the mount per frame from the bag's /tf (``bag map``, ``bag run``)."""
    group = parser.add_argument_group("a camera on a moving head (pan and tilt in /tf)")
    group.add_argument(
        "--mount-from-tf",
        action="store_true",
        help="each frame's camera mount from /tf and /tf_static: BASE <- the image's frame_id at its stamp (replaces --mount)",
    )
    group.add_argument(
        "--base-frame", metavar="FRAME", help="the robot's base frame of the mount (default base_footprint, else base_link)"
    )
    group.add_argument(
        "--tf-max-gap",
        type=positive_float,
        default=0.1,
        metavar="S",
        help="skip a frame further than S seconds from every sample of a moving tf edge (default 0.1)",
    )


def add_web_option(parser: argparse.ArgumentParser, prefix: str) -> None:
    """``--web [PORT]``: the live page on 127.0.0.1 (``prefix`` starts the help: when it applies)."""
    parser.add_argument(
        "--web",
        nargs="?",
        const=DEFAULT_WEB_PORT,
        type=int,
        metavar="PORT",
        help=f"{prefix}serve a live page on http://127.0.0.1:PORT/ (default {DEFAULT_WEB_PORT}; 0 picks a free port)",
    )


def add_cluster_options(parser: argparse.ArgumentParser, default_workers: str) -> None:
    """``--workers N`` (a local Dask cluster; 0: in this process) and ``--scheduler ADDRESS``."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help=f"local Dask worker processes; 0 runs in this process ({default_workers})",
    )
    group.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="run on the Dask cluster at ADDRESS (tcp://host:8786)"
    )


def workers_arg(value: int | None) -> int | None:
    """Check ``--workers``: ``None`` (the command's default) or an integer >= 0."""
    if value is not None and value < 0:
        raise ViscompassError(f"--workers {value}: give 0 (run in this process) or a number of worker processes")
    return value
