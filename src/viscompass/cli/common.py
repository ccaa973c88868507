"""Helpers shared by the subcommands: output, progress bars, camera and option parsing."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from tqdm import tqdm

from ..camera import CameraModel, CameraMount
from ..errors import ViscompassError
from ..images import read_image
from ..io.dataset import Dataset

T = TypeVar("T")


@dataclass
class CliContext:
    quiet: bool = False

    def info(self, message: str) -> None:
        if not self.quiet:
            print(message, file=sys.stderr)

    def warn(self, message: str) -> None:
        print(f"viscompass: warning: {message}", file=sys.stderr)

    def progress(self, items: Iterable[T], desc: str, total: int | None = None) -> Iterator[T]:
        return iter(tqdm(items, desc=desc, total=total, unit="img", disable=self.quiet, file=sys.stderr, leave=False))

    def progress_fn(self, items: Iterable[T], desc: str, total: int) -> Iterator[T]:
        """:meth:`progress` with positional arguments, for library callbacks."""
        return self.progress(items, desc, total)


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


def parse_triple(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not three numbers YAW,PITCH,ROLL") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not three numbers YAW,PITCH,ROLL")
    return values  # type: ignore[return-value]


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


def parse_key_values(items: list[str] | None) -> dict[str, Any]:
    """``KEY=VALUE`` options into a dict with numbers converted."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ViscompassError(f"detector parameter {item!r} is not KEY=VALUE")
        try:
            out[key] = int(value)
        except ValueError:
            try:
                out[key] = float(value)
            except ValueError:
                raise ViscompassError(f"detector parameter {key} needs a number, got {value!r}") from None
    return out


def mount_from_args(args: argparse.Namespace) -> CameraMount | None:
    """The ``--mount`` option as a :class:`CameraMount`, ``None`` when not given."""
    if not getattr(args, "mount", None):
        return None
    yaw, pitch, roll = (math.radians(v) for v in args.mount)
    return CameraMount(yaw=yaw, pitch=pitch, roll=roll)


def with_mount_option(camera: CameraModel, args: argparse.Namespace) -> CameraModel:
    """``camera`` with the ``--mount`` option applied when one was given."""
    mount = mount_from_args(args)
    return camera if mount is None else camera.with_mount(mount)


def first_image_size(dataset: Dataset) -> tuple[int, int]:
    """(width, height) of the first readable image of a dataset (for ``--hfov``)."""
    for entry in dataset.entries:
        try:
            image = read_image(entry.path)
        except ViscompassError:
            continue
        return image.shape[1], image.shape[0]
    raise ViscompassError(f"no image in {dataset.root} can be read; check index.csv")


def camera_from_args(
    args: argparse.Namespace, fallback_yaml: Path | None = None, image_size: tuple[int, int] | None = None
) -> CameraModel | None:
    """The camera the options describe: ``--camera`` first, then ``--hfov``, then ``fallback_yaml``
    (a dataset's own ``camera.yaml``).

    ``--hfov`` needs the image size (see :func:`first_image_size`). Returns ``None`` when
    nothing describes a camera.
    """
    mount = mount_from_args(args) or CameraMount()
    if args.camera is not None:
        return CameraModel.from_camera_info(args.camera, mount)
    if args.hfov is not None:
        if image_size is None:
            raise ViscompassError("--hfov needs the image size; give images or use --camera")
        return CameraModel.from_fov(image_size[0], image_size[1], args.hfov, mount)
    if fallback_yaml is not None:
        return CameraModel.from_camera_info(fallback_yaml, mount)
    return None
