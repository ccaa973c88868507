"""Objects the options describe (camera, detector, compass, heading source), for several commands.

Light at import: the library modules are imported inside the functions.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ViscompassError

if TYPE_CHECKING:
    from ..absolute.compass import AbsoluteCompass
    from ..camera import CameraModel, CameraMount
    from ..features import FeatureDetector
    from ..ros.heading_sources import HeadingSource


def require_eval_extras() -> None:
    """Refuse (``ViscompassError``) when the ``eval`` extra (matplotlib; scikit-learn is a core dependency) is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ViscompassError("the evaluation's plots need matplotlib: pip install 'viscompass[eval]'") from None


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
    from ..camera import CameraMount

    if not getattr(args, "mount", None):
        return None
    yaw, pitch, roll = (math.radians(v) for v in args.mount)
    return CameraMount(yaw=yaw, pitch=pitch, roll=roll)


def with_mount_option(camera: CameraModel, args: argparse.Namespace) -> CameraModel:
    """``camera`` with the ``--mount`` option applied when one was given."""
    mount = mount_from_args(args)
    return camera if mount is None else camera.with_mount(mount)


def camera_from_args(
    args: argparse.Namespace, fallback_yaml: Path | None = None, image_size: tuple[int, int] | None = None
) -> CameraModel | None:
    """The camera the options describe: ``--camera`` first, then ``--hfov``, then ``fallback_yaml``
    (a dataset's own ``camera.yaml``).

    ``--hfov`` needs the image size (see :func:`viscompass.io.dataset.first_image_size`). Returns ``None`` when
    nothing describes a camera.
    """
    from ..camera import camera_from_options

    return camera_from_options(args.camera, args.hfov, mount_from_args(args), fallback_yaml=fallback_yaml, image_size=image_size)


def detector_from_args(args: argparse.Namespace) -> FeatureDetector:
    """The detector of ``--detector``, ``--features`` and ``--param``."""
    from ..features import create_detector

    params = parse_key_values(args.param)
    reserved = {"name": "--detector", "max_features": "--features"}
    for key, option in reserved.items():
        if key in params:
            raise ViscompassError(f"--param {key}=... is not a detector parameter; use {option}")
    return create_detector(args.detector, args.features, **params)


def compass_from_args(args: argparse.Namespace, image_size: tuple[int, int] | None = None) -> AbsoluteCompass:
    """The absolute compass of ``--map`` with the compass and camera options."""
    from ..absolute.compass import AbsoluteCompass, CompassSettings
    from ..absolute.mapfile import load_map
    from ..images import read_mask

    fmap = load_map(args.map, detector=args.detector)
    settings = CompassSettings(
        estimator=args.estimator,
        ratio=args.ratio,
        min_elevation=None if args.horizon is None else math.radians(args.horizon),
        matcher=args.matcher,
        max_features=args.features,
    )
    if args.hfov is not None and image_size is None and fmap.cameras:
        image_size = (fmap.cameras[0].width, fmap.cameras[0].height)
    camera = camera_from_args(args, None, image_size)
    if camera is None and fmap.cameras:
        camera = with_mount_option(fmap.cameras[0], args)  # --mount alone changes the map camera's mount
    mask = read_mask(args.mask) if args.mask else None
    return AbsoluteCompass(fmap, settings, camera=camera, mask=mask)


def heading_source_from_args(args: argparse.Namespace) -> HeadingSource:
    """The absolute compass of ``--map`` or the relative tracker of ``--relative``."""
    from ..ros.heading_sources import MapHeadingSource, relative_source

    if args.relative:
        return relative_source(getattr(args, "relative_method", "pl"))
    return MapHeadingSource(compass_from_args(args))
